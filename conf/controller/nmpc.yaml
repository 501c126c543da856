# Nominal NMPC: the SNMPC's problem without samples (same cost, constraints and RTI solver).
name: nmpc
sigma_assumption: fixed
mpc:
  kappa: 0.0
  n_u: 0
