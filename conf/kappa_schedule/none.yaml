# @package rl.kappa_schedule
# No hand placement: the agent (or the static SNMPC) sets kappa everywhere.
track: ""
spans: []
kappa: 0.0
