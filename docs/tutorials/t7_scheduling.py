"""
Scheduling many targets: the look-ahead policy and the search on a miss
=======================================================================

With three robots and a landmark, the paper's rule (20) lets a second target wait past its
threshold when two are due together. The ``lookahead`` policy plans visiting orders against
revisit deadlines, and the search sweeps cells around a model when the camera sits on it without
seeing its target. Both are keys of the scenario's ``[controller]`` table, off by default
(the results page "Scheduling", docs/results/scheduling.md, has the 1000-seed results).
"""

# %%
import dataclasses
import os

import matplotlib.pyplot as plt
import numpy as np

import vsmpc
from vsmpc.plotting import RunView, plot_uncertainty_ratio
from vsmpc.results import metrics

smoke = bool(os.environ.get("VSMPC_SMOKE"))
seeds = range(2) if smoke else range(20)
steps = 120 if smoke else None
base = vsmpc.load("three-robots")


def with_controller(selection: str, search: bool) -> vsmpc.Scenario:
    return base.with_(controller=dataclasses.replace(base.controller, selection=selection, search=search))


policies = {"paper": with_controller("paper", False), "lookahead + search": with_controller("lookahead", True)}
first = {}  # each policy's run of seed 0, drawn below
for label, scenario in policies.items():
    logs = [vsmpc.simulate(scenario, seed=seed, steps=steps) for seed in seeds]
    first[label] = logs[0]
    ms = [metrics(log) for log in logs]
    print(
        f"{label:>18}: strict {sum(m['strict'] for m in ms)}/{len(ms)}, "
        f"largest p/p_max {max(max(m['max_uncertainty_ratio']) for m in ms):.2f}, "
        f"camera path median {np.median([m['camera_distance'] for m in ms]):.1f} m, "
        f"search phases {sum(m['search_phases'] for m in ms)}"
    )

# %%
# One run of each, seed 0: the ratio p_j/p_max_j of every target. Rule (20) lets it cross 1; the
# look-ahead keeps every target below its threshold and flies a shorter path.
fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, layout="constrained")
for ax, (label, log) in zip(axes, first.items(), strict=True):
    run = RunView.from_log(log)
    plot_uncertainty_ratio(ax, run)
    ax.set_title(label)
    print(
        f"{label:>18}, seed 0: largest p_j/p_max_j per target",
        np.round(run.arrays["uncertainty"].max(axis=0) / run.arrays["threshold"], 2),
    )
axes[0].legend(loc="upper right", fontsize=7)
