"""
Your own selection policy
=========================

A selection policy is any object with ``name``, ``reset()`` and ``select(obs) -> target``; the MPC
flies to the target it picks through the paper's boxes (21)–(22). This one always corrects the
target with the largest p_j/p_max_j but never leaves a target before it is seen.
"""

# %%
import dataclasses
import os

import numpy as np

import vsmpc
from vsmpc.plotting import RunView, compare_figure
from vsmpc.results import metrics

SEEDS = range(3 if os.environ.get("VSMPC_SMOKE") else 20)


class StickyGreedy:
    name = "sticky-greedy"

    def reset(self) -> None:
        self.target = None

    def select(self, obs) -> int:
        if self.target is None or obs.seen[self.target]:
            self.target = int(np.argmax(obs.ratio))
        return self.target


s = vsmpc.load("three-robots")
first = {}
for policy in ("paper", StickyGreedy(), "lookahead"):
    logs = [vsmpc.simulate(s, seed=seed, selection=policy) for seed in SEEDS]
    runs = [metrics(log) for log in logs]
    name = policy if isinstance(policy, str) else policy.name
    first[name] = logs[0]
    print(
        f"{name:>14}: strict {sum(m['strict'] for m in runs)}/{len(runs)}, "
        f"median camera path {np.median([m['camera_distance'] for m in runs]):.1f} m"
    )

# %%
# Seed 0 of each: the ratios p_j/p_max_j (top) and the tracking errors (bottom).
fig = compare_figure([dataclasses.replace(RunView.from_log(log), title=name) for name, log in first.items()])
fig  # noqa: B018 (the value of a notebook cell is shown: this figure)
