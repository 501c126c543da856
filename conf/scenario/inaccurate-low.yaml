# @package _global_
# The paper noise; the SNMPC assumes half of each range's lower bound (it underestimates every sigma).
defaults:
  - override /disturbance: paper

scenario: inaccurate-low
controller:
  sigma_assumption: fixed
  mpc:
    sigma_w: [0.25, 0.25, 0.02]
