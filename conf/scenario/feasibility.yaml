# @package _global_
# The larger ranges of the paper's feasibility study, with the accurate assumption.
defaults:
  - override /disturbance: feasibility

scenario: feasibility
controller:
  sigma_assumption: accurate
