# The agent adapts: uph (paper Sec. IV-A). Fixed values for what it does not adapt.
mode: uph
kappa_default: 0.42
n_u_default: 25
