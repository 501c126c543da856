# The agent adapts kappa and the UPH (n_u nodes; T_u = n_u T_s) (paper Sec. IV-A).
mode: both
