# @package _global_
# The paper noise, re-drawn every 30 s; the SNMPC keeps the authors' fixed default sigma_w
# [0.8, 0.35, 0.035] (v_lon, v_lat m/s, psi_dot rad/s): v_lon within its range [0.5, 1.0], v_lat and
# psi_dot below theirs ([0.5, 1.0], [0.04, 0.08]). The headline inaccurate scenario.
defaults:
  - override /disturbance: paper

scenario: inaccurate
controller:
  sigma_assumption: fixed
  mpc:
    sigma_w: [0.8, 0.35, 0.035]
