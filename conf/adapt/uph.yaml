# The agent adapts the UPH (n_u nodes); kappa stays at controller.mpc.kappa (paper Sec. IV-A).
mode: uph
