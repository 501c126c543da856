# @package rl.kappa_schedule
# All six of the synthetic Monteblanco's (monteblanco-synth) corner exits that hold, under `inaccurate`, 95 % of the `both` agent's violation steps
# (asnmpc hotspots on its judge folder, seeds 0-19): tightened to kappa 1.2.
track: monteblanco-synth
spans: [[0.0, 20.0], [800.0, 840.0], [940.0, 1000.0], [1160.0, 1200.0], [1600.0, 1620.0], [1820.0, 1840.0]]
kappa: 1.2
