# The paper's feasibility study: larger v_lon, v_lat and psi_dot ranges, the rest as in `paper`.
name: feasibility
period_s: 30.0
sigma:
  xy: [0.1, 0.3]
  psi: [0.008, 0.017]
  v_lon: [0.8, 1.5]
  v_lat: [0.7, 1.2]
  psi_dot: [0.05, 0.08]
  delta_f: [0.001, 0.0017]
