# The paper's Table III: 1e6 steps (22 h on a 16-core desktop).
name: paper
learning_rate: 7.0e-4
n_steps: 512
gamma: 0.99
gae_lambda: 0.95
clip_range: 0.2
total_steps: 1000000
checkpoint_every: 10000
eval_every: 20000
