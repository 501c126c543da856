# The paper noise; the SNMPC assumes 1.5 x each range's upper bound (it overestimates every sigma).
name: inaccurate-high
disturbance: paper
sigma_assumption: fixed
sigma_w: [1.5, 1.5, 0.12]
