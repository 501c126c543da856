# A preset sized for a 2-core machine; the paper's hyperparameters otherwise. 8,192 steps: the shipped
# agents' training (about 17 min alone with 2 workers; see the README for what they gain).
name: default
learning_rate: 7.0e-4
n_steps: 512
batch_size: 64
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
clip_range: 0.2
net_arch: [64, 64]
total_steps: 8192
checkpoint_every: 1000
eval_every: 2000
