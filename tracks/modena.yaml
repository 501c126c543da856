# Project track format: straights (m) and arcs (radius m, angle deg, positive turns left),
# widths [left, right] in m; corners are smoothed into clothoid-like transitions over smoothing_m.
format: asnmpc-track/1
name: modena
description: "Modelled on the Autodromo di Modena (Italy): real length 2.0 km, one long straight at 37.5 m/s, tight S-bends and hairpins of about 17 m radius, width 11 to 13 m, lap about 124 s. Not survey data: a layout of straights and arcs with similar features."
v_top_mps: 37.5
layout:
  ds_m: 1.0
  smoothing_m: 20.0
  segments:
    - {straight: 679.886, width: [6.0, 6.0]}
    - {arc: 16.660, angle: 180, width: [6.5, 6.5]}
    - {straight: 157.106, width: [5.5, 5.5]}
    - {arc: 16.660, angle: -90, width: [6.0, 6.0]}
    - {straight: 144.899, width: [6.5, 6.5]}
    - {arc: 16.660, angle: 90, width: [5.5, 5.5]}
    - {straight: 137.629, width: [6.0, 6.0]}
    - {arc: 19.600, angle: 60, width: [6.5, 6.5]}
    - {arc: 19.600, angle: -60, width: [5.5, 5.5]}
    - {straight: 145.204, width: [6.0, 6.0]}
    - {arc: 17.640, angle: 90, width: [6.5, 6.5]}
    - {arc: 17.640, angle: -90, width: [5.5, 5.5]}
    - {straight: 137.400, width: [6.0, 6.0]}
    - {arc: 16.660, angle: 90, width: [6.5, 6.5]}
    - {straight: 123.339, width: [5.5, 5.5]}
    - {arc: 16.660, angle: 90, width: [6.0, 6.0]}
