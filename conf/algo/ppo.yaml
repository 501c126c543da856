# PPO (Stable-Baselines3) with the ppo group's hyperparameters: asnmpc train --algo ppo (the default).
name: ppo
