# Closed loop at Ts_sim = 0.02 s; 110 s per run as in the paper.
dt: 0.02
substeps: 2
duration_s: 110.0
off_track_margin_m: 1.0
h_tolerance: 0.02
start_s: 0.0
stop_at_lap: false
retime_reference: true   # the planner re-times the race line from the measured speed (Planner)
plant: {}   # e.g. +sim.plant.m=2700 for model mismatch
