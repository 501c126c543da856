# The agent adapts kappa; the UPH stays at controller.mpc.n_u (paper Sec. IV-A).
mode: kappa
