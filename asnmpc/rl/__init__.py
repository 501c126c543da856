"""RL layer: the Gymnasium environment that adapts kappa and T_u, and PPO training.

Importing it registers ``asnmpc/ASNMPC-v0`` (built from a config by ``asnmpc.experiments.rl_env``).
"""

import gymnasium

if "asnmpc/ASNMPC-v0" not in gymnasium.registry:
    gymnasium.register(id="asnmpc/ASNMPC-v0", entry_point="asnmpc.experiments.rl_env:make_env", disable_env_checker=True)
