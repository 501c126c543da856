# Project track format: straights (m) and arcs (radius m, angle deg, positive turns left),
# widths [left, right] in m; corners are smoothed into clothoid-like transitions over smoothing_m.
format: asnmpc-track/1
name: monteblanco-synth
description: "Modelled on the 2.38 km variant of Circuito Monteblanco (Spain), the paper's training track: one straight of about 800 m where the reference reaches 37.5 m/s, hairpins down to 15.4 m radius (about 9 m/s), and a lap of about 108 s at the reference speed with the real race line. Not survey data: a layout of straights and arcs with similar figures."
v_top_mps: 37.5
layout:
  ds_m: 1.0
  smoothing_m: 20.0
  segments:
    - {straight: 766.301, width: [6.0, 6.0]}
    - {arc: 15.415, angle: 180, width: [7.5, 7.5]}
    - {straight: 112.591, width: [5.0, 5.0]}
    - {arc: 27.203, angle: -90, width: [6.5, 6.5]}
    - {straight: 172.400, width: [4.5, 4.5]}
    - {arc: 22.669, angle: 90, width: [6.0, 6.0]}
    - {straight: 125.058, width: [6.0, 6.0]}
    - {arc: 72.540, angle: 30, width: [7.5, 7.5]}
    - {arc: 72.540, angle: -30, width: [5.0, 5.0]}
    - {straight: 165.742, width: [6.5, 6.5]}
    - {arc: 36.270, angle: 45, width: [4.5, 4.5]}
    - {arc: 36.270, angle: -45, width: [6.0, 6.0]}
    - {straight: 187.393, width: [6.0, 6.0]}
    - {arc: 18.135, angle: 90, width: [7.5, 7.5]}
    - {straight: 177.960, width: [5.0, 5.0]}
    - {arc: 16.322, angle: 90, width: [6.5, 6.5]}
