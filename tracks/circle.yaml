# Analytic test layout: a circle of 100 m radius (length 2 pi 100 m), 10 m wide.
format: asnmpc-track/1
name: circle
description: "Analytic test track: circle of radius 100 m, counter-clockwise, 10 m wide."
v_top_mps: 20.0
layout:
  ds_m: 1.0
  smoothing_m: 0.0
  width_m: [5.0, 5.0]
  segments:
    - {arc: 100, angle: 180}
    - {arc: 100, angle: 180}
