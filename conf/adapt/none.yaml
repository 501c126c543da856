# The agent adapts nothing: the static SNMPC at controller.mpc.kappa and controller.mpc.n_u (paper Sec. IV-A).
mode: none
