# Analytic test layout: two 300 m straights joined by two half circles of 50 m radius.
format: asnmpc-track/1
name: oval
description: "Analytic test track: two 300 m straights and two half circles of radius 50 m (length 600 + 100 pi m), 10 m wide."
v_top_mps: 30.0
layout:
  ds_m: 1.0
  smoothing_m: 0.0
  width_m: [5.0, 5.0]
  segments:
    - {straight: 300}
    - {arc: 50, angle: 180}
    - {straight: 300}
    - {arc: 50, angle: 180}
