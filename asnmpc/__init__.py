"""asnmpc: adaptive stochastic nonlinear MPC experiment runner."""

__version__ = "0.1.0"
