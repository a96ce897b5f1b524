"""
The Gymnasium environment
=========================

``vsmpc/TargetSelection-v0``: the action is the target to correct, and the MPC flies the camera.
A random policy against the paper's rule (20), on the same seeds; nothing is trained. Rule (20) is a
function of the observation alone: the predicted uncertainties p_j(t_{k+N}) (19) against the
thresholds p_max_j (23).
"""

# %%
import os

import gymnasium

import vsmpc.envs  # noqa: F401  (registers the environments)
from vsmpc.uncertainty import select

env = gymnasium.make(
    "vsmpc/TargetSelection-v0", steps=100 if os.environ.get("VSMPC_SMOKE") else None, render_mode="rgb_array"
)
print(env.observation_space)
print(env.action_space)

# %%
for policy in ("random", "paper"):
    returns = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        total = 0.0
        while True:
            rule = select(obs["uncertainty_predicted"], obs["thresholds"])
            a = env.action_space.sample() if policy == "random" else rule
            obs, reward, terminated, truncated, info = env.step(a)
            total += reward
            if terminated or truncated:
                break
        returns.append((round(total, 2), info["is_success"]))
    print(f"{policy:>6}: (return, strict) {returns}")

# %%
# ``render_mode="rgb_array"``: ``env.render()`` is the top view of the episode so far (here the last
# one, rule (20) on seed 2) as an RGB array, drawn on the figure shown below.
frame = env.render()
print(frame.shape, frame.dtype)
