# Project track format: straights (m) and arcs (radius m, angle deg, positive turns left),
# widths [left, right] in m; corners are smoothed into clothoid-like transitions over smoothing_m.
format: asnmpc-track/1
name: monteblanco
description: "Modelled on the 2.38 km variant of Circuito Monteblanco (Spain), the paper's training track: one straight of about 800 m where the reference reaches 37.5 m/s, hairpins down to 17 m radius (about 10 m/s), and a lap of about 108 s at the reference speed with the real race line. Not survey data: a layout of straights and arcs with similar figures."
v_top_mps: 37.5
layout:
  ds_m: 1.0
  smoothing_m: 20.0
  segments:
    - {straight: 845.108, width: [6.0, 6.0]}
    - {arc: 17, angle: 180, width: [7.5, 7.5]}
    - {straight: 124.17, width: [5.0, 5.0]}
    - {arc: 30, angle: -90, width: [6.5, 6.5]}
    - {straight: 190.129, width: [4.5, 4.5]}
    - {arc: 25, angle: 90, width: [6.0, 6.0]}
    - {straight: 137.919, width: [6.0, 6.0]}
    - {arc: 80, angle: 30, width: [7.5, 7.5]}
    - {arc: 80, angle: -30, width: [5.0, 5.0]}
    - {straight: 182.787, width: [6.5, 6.5]}
    - {arc: 40, angle: 45, width: [4.5, 4.5]}
    - {arc: 40, angle: -45, width: [6.0, 6.0]}
    - {straight: 206.665, width: [6.0, 6.0]}
    - {arc: 20, angle: 90, width: [7.5, 7.5]}
    - {straight: 196.262, width: [5.0, 5.0]}
    - {arc: 18, angle: 90, width: [6.5, 6.5]}
