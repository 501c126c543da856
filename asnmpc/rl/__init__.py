"""RL layer: the Gymnasium environment that adapts kappa and T_u, its spaces, and PPO training.

The environment is registered as ``asnmpc/ASNMPC-v0`` by ``asnmpc.experiments.env_factory``, which builds it
from a config; nothing here imports a later layer.
"""
