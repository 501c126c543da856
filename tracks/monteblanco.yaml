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
    - {straight: 823.98, width: [6.0, 6.0]}
    - {arc: 16.575, angle: 180, width: [7.5, 7.5]}
    - {straight: 121.066, width: [5.0, 5.0]}
    - {arc: 29.25, angle: -90, width: [6.5, 6.5]}
    - {straight: 185.376, width: [4.5, 4.5]}
    - {arc: 24.375, angle: 90, width: [6.0, 6.0]}
    - {straight: 134.471, width: [6.0, 6.0]}
    - {arc: 78.0, angle: 30, width: [7.5, 7.5]}
    - {arc: 78.0, angle: -30, width: [5.0, 5.0]}
    - {straight: 178.217, width: [6.5, 6.5]}
    - {arc: 39.0, angle: 45, width: [4.5, 4.5]}
    - {arc: 39.0, angle: -45, width: [6.0, 6.0]}
    - {straight: 201.498, width: [6.0, 6.0]}
    - {arc: 19.5, angle: 90, width: [7.5, 7.5]}
    - {straight: 191.355, width: [5.0, 5.0]}
    - {arc: 17.55, angle: 90, width: [6.5, 6.5]}
