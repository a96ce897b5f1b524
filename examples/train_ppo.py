"""Train Stable-Baselines3's PPO on ``vsmpc/TargetSelection-v0`` and compare it with rule (20) and the look-ahead.

Stable-Baselines3 and torch are not dependencies of vsmpc (neither required nor dev). Install them,
with the CPU build of torch (no CUDA libraries, about 200 MB instead of several GB), in a venv of
their own::

    python3 -m venv /tmp/sb3-venv
    /tmp/sb3-venv/bin/pip install --index-url https://download.pytorch.org/whl/cpu torch
    /tmp/sb3-venv/bin/pip install stable-baselines3
    /tmp/sb3-venv/bin/pip install -e .          # vsmpc with its gym extra: -e '.[gym]'
    /tmp/sb3-venv/bin/python examples/train_ppo.py [--steps 20000] [--episodes 20]

The training environment is the SB3 configuration of the environment, float32 and flattened
(``dtype=np.float32, flatten=True``: SB3's ``check_env`` warns about nothing); it resets with seeds
from 10 000 on (``make_vec_env(seed=10_000)``), then with seeds drawn from the environment's own
generator (63-bit). The three policies are then evaluated on seeds 1000 … 1000 + EPISODES − 1,
which training did not see (the same noise for each policy: common random numbers):

- ``ppo``: the trained policy, deterministic;
- ``rule (20)``: ``vsmpc.uncertainty.select`` on the observation's ``uncertainty_predicted`` and
  ``thresholds`` alone (on the float64 environment: its runs are ``vsmpc run``'s bit for bit);
- ``lookahead``: :class:`~vsmpc.controllers.lookahead.LookaheadSelection` on
  :func:`vsmpc.envs.as_observation` of the observation.

For each the script prints the mean return (minus the threshold excess summed over steps), the
strict runs (``info["is_success"]``) and the robots lost (``info["lost"]``). Measured with the
defaults (SB3 2.9.2, torch 2.13.0+cpu, 2 shared cores, 234 s of training): ppo −109, 0/20 strict,
1/20 lost; rule (20) and lookahead 0, 20/20 strict, 0/20 lost.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

import vsmpc.envs  # noqa: F401  (registers the environments)
from vsmpc.controllers.lookahead import LookaheadSelection
from vsmpc.envs import as_observation
from vsmpc.uncertainty import select

ENV_ID = "vsmpc/TargetSelection-v0"
SB3: dict[str, Any] = {"dtype": np.float32, "flatten": True}
"""The SB3 configuration of the environment: float32 observations, every field one-dimensional."""
EVAL_SEED = 1000
TRAIN_SEED = 10_000


def episode(env: gymnasium.Env, seed: int, act: Callable[[dict[str, Any]], int]) -> tuple[float, bool, bool]:
    """(return, strict, a robot lost) of one episode of policy ``act`` from ``reset(seed=seed)``."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        total += float(reward)
        if terminated or truncated:
            return total, bool(info["is_success"]), bool(info["lost"])


def report(name: str, runs: list[tuple[float, bool, bool]]) -> None:
    n = len(runs)
    print(
        f"{name:>9}: mean return {np.mean([r[0] for r in runs]):9.3f}, strict {sum(r[1] for r in runs)}/{n}, "
        f"robots lost {sum(r[2] for r in runs)}/{n}"
    )


def rule_20(obs: dict[str, Any]) -> int:
    """Rule (20) from the observation alone."""
    return select(obs["uncertainty_predicted"], obs["thresholds"])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="PPO training steps (default 20000)")
    parser.add_argument("--episodes", type=int, default=20, help="evaluation episodes (default 20)")
    parser.add_argument("--envs", type=int, default=2, help="training environments (default 2)")
    args = parser.parse_args(argv)

    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    seeds = range(EVAL_SEED, EVAL_SEED + args.episodes)
    env = gymnasium.make(ENV_ID)
    report("rule (20)", [episode(env, s, rule_20) for s in seeds])
    scenario: Any = env.unwrapped.scenario  # type: ignore[attr-defined]
    look = LookaheadSelection(scenario)

    def lookahead(obs: dict[str, Any]) -> int:
        return look.select(as_observation(obs))

    runs = []
    for s in seeds:
        look.reset()  # the policy's own memory (the target it keeps until seen)
        runs.append(episode(env, s, lookahead))
    report("lookahead", runs)

    train = make_vec_env(ENV_ID, n_envs=args.envs, seed=TRAIN_SEED, env_kwargs=SB3)
    model = PPO("MultiInputPolicy", train, seed=0, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    wall = time.perf_counter() - start
    print(f"PPO: {args.steps} steps in {wall:.0f} s ({args.steps / wall:.0f} env steps/s with the updates)")

    def ppo(obs: dict[str, Any]) -> int:
        action, _ = model.predict(obs, deterministic=True)
        return int(action)

    test = gymnasium.make(ENV_ID, **SB3)
    report("ppo", [episode(test, s, ppo) for s in seeds])


if __name__ == "__main__":
    main()
