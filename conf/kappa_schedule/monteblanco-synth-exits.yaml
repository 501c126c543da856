# @package rl.kappa_schedule
# The synthetic Monteblanco's (monteblanco-synth) four corner exits where, under `inaccurate`, the `both` agent violates the constraint (56 % of its
# violation steps) but only 2 of 20 runs have their lap max |e_lat| (in them or up to 60 m after; asnmpc hotspots on its
# judge folder, seeds 0-19): tightened to kappa 0.6.
track: monteblanco-synth
spans: [[0.0, 20.0], [800.0, 840.0], [1600.0, 1620.0], [1820.0, 1840.0]]
kappa: 0.6
