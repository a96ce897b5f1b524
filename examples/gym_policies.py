"""A random policy and the paper's rule (20) side by side in ``vsmpc/TargetSelection-v0`` (nothing is trained).

``python examples/gym_policies.py [EPISODES]``: for seeds 0 … EPISODES−1 (default 5), each policy
plays one episode of the paper's scenario. The script prints each policy's mean return (minus the
threshold excess summed over steps), its strict runs and its robots lost.
"""

from __future__ import annotations

import sys

import gymnasium
import numpy as np

import vsmpc.envs  # noqa: F401  (registers the environments)
from vsmpc.uncertainty import select


def episode(env: gymnasium.Env, seed: int, policy: str) -> tuple[float, bool, bool]:
    """(return, strict, a robot lost) of one episode (the last step's ``info["is_success"]`` and ``["lost"]``)."""
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    total = 0.0
    while True:  # rule (20) is a function of the observation: p_j(t_{k+N}) (19) against p_max_j (23)
        rule = select(obs["uncertainty_predicted"], obs["thresholds"])
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample() if policy == "random" else rule)
        total += reward
        if terminated or truncated:
            return total, info["is_success"], info["lost"]


def main(episodes: int = 5) -> None:
    env = gymnasium.make("vsmpc/TargetSelection-v0")
    for policy in ("random", "paper"):
        runs = [episode(env, seed, policy) for seed in range(episodes)]
        print(
            f"{policy:>6}: mean return {np.mean([r[0] for r in runs]):9.3f}, "
            f"strict {sum(r[1] for r in runs)}/{episodes}, robots lost {sum(r[2] for r in runs)}/{episodes}"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
