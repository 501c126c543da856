# PCE-SNMPC (paper Problem 1): n_s = 10 Hammersley samples, Hermite degree 2, T_p = 3.04 s.
# kappa, n_u and sigma_w are run-time parameters; these are the static defaults (T_u = 2 s).
name: snmpc
sigma_assumption: accurate   # or fixed: use mpc.sigma_w
mpc:
  kappa: 0.42
  n_u: 25
  sigma_w: [0.8, 0.35, 0.035]   # the authors' fixed assumption (v_lon, v_lat m/s, psi_dot rad/s)
