# Fixed sigmas (lo = hi) of the SNMPC closed-loop quality check (issue: SNMPC, "Closed-loop quality").
name: quality
period_s: 30.0
sigma:
  xy: [0.15, 0.15]
  psi: [0.01, 0.01]
  v_lon: [0.8, 0.8]
  v_lat: [0.35, 0.35]
  psi_dot: [0.05, 0.05]
  delta_f: [0.005, 0.005]
