# The paper noise; the SNMPC assumes half of each range's lower bound (it underestimates every sigma).
name: inaccurate-low
disturbance: paper
sigma_assumption: fixed
sigma_w: [0.25, 0.25, 0.02]
