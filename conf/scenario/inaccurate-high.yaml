# @package _global_
# The paper noise; the SNMPC assumes 1.5 x each range's upper bound (it overestimates every sigma).
defaults:
  - override /disturbance: paper

scenario: inaccurate-high
controller:
  sigma_assumption: fixed
  mpc:
    sigma_w: [1.5, 1.5, 0.12]
