# The agent adapts: kappa (paper Sec. IV-A). Fixed values for what it does not adapt.
mode: kappa
kappa_default: 0.42
n_u_default: 25
