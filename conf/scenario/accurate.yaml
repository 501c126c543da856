# @package _global_
# The paper noise, re-drawn every 30 s; the SNMPC assumes the simulated sigmas.
defaults:
  - override /disturbance: paper

scenario: accurate
controller:
  sigma_assumption: accurate
