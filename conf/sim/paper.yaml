# The authors' closed loop (the default): Ts_sim 0.02 s, 110 s per run, 4 RK4 substeps in the plant.
# - the plant is commanded the plan's acceleration one T_s ahead (actuation: planned_acceleration);
# - each measured state is a moving average of its last n noisy measurements (estimate_window);
# - the reference window starts at the race-line point nearest to the true position and spans T_p
#   at v_ref, with its points evenly spaced by arc length (reference: arc_length).
# The noise reaches the controller's measurement only, never the plant.
name: paper
dt: 0.02
substeps: 4
duration_s: 110.0
off_track_margin_m: 1.0
h_tolerance: 0.02
start_s: 0.0
stop_at_lap: false
actuation: planned_acceleration
estimate_window: {x_pos: 1, y_pos: 1, psi: 4, v_lon: 2, v_lat: 2, psi_dot: 3, delta_f: 4, a: 2}
reference: arc_length
reference_from: "true"
plant: {}   # e.g. +sim.plant.m=2700 for model mismatch
