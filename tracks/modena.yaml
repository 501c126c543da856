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
    - {straight: 693.761, width: [6.0, 6.0]}
    - {arc: 17, angle: 180, width: [6.5, 6.5]}
    - {straight: 160.312, width: [5.5, 5.5]}
    - {arc: 17, angle: -90, width: [6.0, 6.0]}
    - {straight: 147.856, width: [6.5, 6.5]}
    - {arc: 17, angle: 90, width: [5.5, 5.5]}
    - {straight: 140.438, width: [6.0, 6.0]}
    - {arc: 20, angle: 60, width: [6.5, 6.5]}
    - {arc: 20, angle: -60, width: [5.5, 5.5]}
    - {straight: 148.167, width: [6.0, 6.0]}
    - {arc: 18, angle: 90, width: [6.5, 6.5]}
    - {arc: 18, angle: -90, width: [5.5, 5.5]}
    - {straight: 140.204, width: [6.0, 6.0]}
    - {arc: 17, angle: 90, width: [6.5, 6.5]}
    - {straight: 125.856, width: [5.5, 5.5]}
    - {arc: 17, angle: 90, width: [6.0, 6.0]}
