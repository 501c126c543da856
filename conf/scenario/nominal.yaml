# @package _global_
# No noise. The SNMPC still assumes its default sigma_w (the authors' fixed [0.8, 0.35, 0.035]), as
# the authors ran it: nominal is not the NMPC.
defaults:
  - override /disturbance: none

scenario: nominal
controller:
  sigma_assumption: fixed
  mpc:
    sigma_w: [0.8, 0.35, 0.035]
