# Project track format: straights (m) and arcs (radius m, angle deg, positive turns left),
# widths [left, right] in m; corners are smoothed into clothoid-like transitions over smoothing_m.
format: asnmpc-track/1
name: lvms
description: "Modelled on the infield road course of the Las Vegas Motor Speedway (USA): real length 1.84 km, medium corners of about 23 m radius, top speed about 28 m/s, width 7 to 14 m, lap about 105 s. Not survey data: a layout of straights and arcs with similar figures."
v_top_mps: 28.0
layout:
  ds_m: 1.0
  smoothing_m: 20.0
  segments:
    - {straight: 437.737, width: [5.0, 5.0]}
    - {arc: 23, angle: 90, width: [7.0, 7.0]}
    - {straight: 126.717, width: [3.5, 3.5]}
    - {arc: 23, angle: 90, width: [6.0, 6.0]}
    - {straight: 69.082, width: [5.0, 5.0]}
    - {arc: 23, angle: -90, width: [7.0, 7.0]}
    - {straight: 103.039, width: [3.5, 3.5]}
    - {arc: 23, angle: 90, width: [6.0, 6.0]}
    - {straight: 89.104, width: [5.0, 5.0]}
    - {arc: 23, angle: -90, width: [7.0, 7.0]}
    - {straight: 116.246, width: [3.5, 3.5]}
    - {arc: 23, angle: 90, width: [6.0, 6.0]}
    - {straight: 72.753, width: [5.0, 5.0]}
    - {arc: 25, angle: 60, width: [7.0, 7.0]}
    - {arc: 25, angle: -60, width: [3.5, 3.5]}
    - {straight: 71.498, width: [6.0, 6.0]}
    - {arc: 23, angle: 90, width: [5.0, 5.0]}
    - {straight: 413.002, width: [7.0, 7.0]}
    - {arc: 23, angle: 90, width: [3.5, 3.5]}
