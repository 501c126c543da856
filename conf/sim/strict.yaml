# The loop of the first studies (2026-12-13/14): the plant integrates the MPC's jerk, the controller gets the raw noisy
# measurement, and the reference window is re-timed from the measured position and speed.
name: strict
dt: 0.02
substeps: 2
duration_s: 110.0
off_track_margin_m: 1.0
h_tolerance: 0.02
start_s: 0.0
stop_at_lap: false
actuation: jerk
estimate_window: {x_pos: 1, y_pos: 1, psi: 1, v_lon: 1, v_lat: 1, psi_dot: 1, delta_f: 1, a: 1}
reference: retimed
reference_from: measured
plant: {}   # e.g. +sim.plant.m=2700 for model mismatch
