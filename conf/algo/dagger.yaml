# DAgger: the agent imitates the oracle (oracle.* sets its grid, noise and objective): asnmpc train --algo dagger, with
# --adapt both (the default), kappa or uph; the grid then spans what the agent adapts, the rest keeps its fixed value.
# Each round labels `episodes` episodes that the policy drives (the oracle drives a share beta * decay**round of the
# intervals), then fits the policy to every label so far. Labels cost the oracle's time: about 5 s an interval with the
# clairvoyant noise at the default grid, 19 s with the sampled (oracle.noise=sampled), so a round of 2 laps takes
# 8-30 min on one core (a quarter of that with --adapt kappa: 6 candidates).
name: dagger
iterations: 4
episodes: 2
beta: 1.0
decay: 0.5
epochs: 50
batch_size: 64
learning_rate: 1.0e-3
