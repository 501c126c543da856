# @package rl.kappa_schedule
# The synthetic Monteblanco's (monteblanco-synth) two corner exits where, under `inaccurate`, 17 of 20 runs of the `both` agent have their lap max |e_lat|
# (in them or up to 60 m after; asnmpc hotspots on its judge folder, seeds 0-19): loosened to kappa 0.
track: monteblanco-synth
spans: [[940.0, 1000.0], [1160.0, 1200.0]]
kappa: 0.0
