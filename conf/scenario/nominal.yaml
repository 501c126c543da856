# No noise.
name: nominal
disturbance: none
sigma_assumption: accurate
sigma_w: null
