# The paper noise; the SNMPC assumes a fixed sigma_w that underestimates it: half of the lower bound
# of each range (v_lon 0.25, v_lat 0.25 m/s, psi_dot 0.02 rad/s).
name: inaccurate
disturbance: paper
sigma_assumption: fixed
sigma_w: [0.25, 0.25, 0.02]
