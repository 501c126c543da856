# Project track format: straights (m) and arcs (radius m, angle deg, positive turns left),
# widths [left, right] in m; corners are smoothed into clothoid-like transitions over smoothing_m.
format: asnmpc-track/1
name: lvms
description: "Modelled on the infield road course of the Las Vegas Motor Speedway (USA): real length 1.84 km, medium corners of about 22 m radius, top speed about 28 m/s, width 7 to 14 m, lap about 105 s. Not survey data: a layout of straights and arcs with similar figures."
v_top_mps: 28.0
layout:
  ds_m: 1.0
  smoothing_m: 20.0
  segments:
    - {straight: 411.473, width: [5.0, 5.0]}
    - {arc: 21.620, angle: 90, width: [7.0, 7.0]}
    - {straight: 119.114, width: [3.5, 3.5]}
    - {arc: 21.620, angle: 90, width: [6.0, 6.0]}
    - {straight: 64.937, width: [5.0, 5.0]}
    - {arc: 21.620, angle: -90, width: [7.0, 7.0]}
    - {straight: 96.857, width: [3.5, 3.5]}
    - {arc: 21.620, angle: 90, width: [6.0, 6.0]}
    - {straight: 83.758, width: [5.0, 5.0]}
    - {arc: 21.620, angle: -90, width: [7.0, 7.0]}
    - {straight: 109.271, width: [3.5, 3.5]}
    - {arc: 21.620, angle: 90, width: [6.0, 6.0]}
    - {straight: 68.388, width: [5.0, 5.0]}
    - {arc: 23.500, angle: 60, width: [7.0, 7.0]}
    - {arc: 23.500, angle: -60, width: [3.5, 3.5]}
    - {straight: 67.208, width: [6.0, 6.0]}
    - {arc: 21.620, angle: 90, width: [5.0, 5.0]}
    - {straight: 388.222, width: [7.0, 7.0]}
    - {arc: 21.620, angle: 90, width: [3.5, 3.5]}
