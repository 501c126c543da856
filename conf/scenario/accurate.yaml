# The paper noise, re-drawn every 30 s; the SNMPC assumes the simulated sigmas.
name: accurate
disturbance: paper
sigma_assumption: accurate
sigma_w: null
