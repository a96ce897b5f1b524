"""
The Gymnasium environment
=========================

``vsmpc/TargetSelection-v0``: the action is the target to correct, and the MPC flies the camera.
A random policy against the paper's rule (20), on the same seeds; nothing is trained.
"""

# %%
import os

import gymnasium
import numpy as np

import vsmpc.envs  # noqa: F401  (registers the environments)
from vsmpc.controllers import PaperSelection

env = gymnasium.make("vsmpc/TargetSelection-v0", steps=100 if os.environ.get("VSMPC_SMOKE") else None)
print(env.observation_space)
print(env.action_space)

# %%
for policy in ("random", "paper"):
    returns = []
    for seed in range(3):
        env.reset(seed=seed)
        env.action_space.seed(seed)
        rule, total = PaperSelection(), 0.0
        while True:
            a = env.action_space.sample() if policy == "random" else rule.select(env.unwrapped.loop.observation)
            _, reward, terminated, truncated, _ = env.step(a)
            total += reward
            if terminated or truncated:
                break
        returns.append(total)
    print(f"{policy:>6}: returns {np.round(returns, 2)}")
