# Table II of the paper: sigma ranges [lo, hi], re-drawn every 30 s.
name: paper
period_s: 30.0
sigma:
  xy: [0.1, 0.3]          # m
  psi: [0.008, 0.017]     # rad
  v_lon: [0.5, 1.0]       # m/s
  v_lat: [0.5, 1.0]       # m/s
  psi_dot: [0.04, 0.08]   # rad/s
  delta_f: [0.001, 0.0017]  # rad
