"""
Fleets: several cameras share the robots
========================================

On ``crowd`` one camera keeps ten robots strict by flying 35–41 m in 15 s. ``two-uavs`` gives the same
robots (same noise: the runs are paired by seed) to two cameras: each flies its own MPC, and a *fleet
assignment* decides every step which camera corrects which target (docs/interpretation.md §18; the
1000-seed results are on the results page "Fleets", docs/results/fleets.md).
"""

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import vsmpc
from vsmpc.fleet.log import fleet_metrics
from vsmpc.fleet.loop import FleetLoop
from vsmpc.fleet.plots import assignment_figure, top_view
from vsmpc.results import metrics

smoke = bool(os.environ.get("VSMPC_SMOKE"))
seeds = range(2) if smoke else range(10)
steps = 100 if smoke else None
fleet = vsmpc.fleet.load("two-uavs")
print(f"{fleet.name}: {fleet.n_cameras} cameras, {fleet.n_landmarks} landmark, {fleet.n_robots} robots")

# %%
# One run with the look-ahead assignment and the search: each camera's path, and who served whom.
log = FleetLoop(fleet, seed=0, steps=steps).run()
fig, (a, b) = plt.subplots(1, 2, figsize=(13, 5))
top_view(log, ax=a)
assignment_figure(log, ax=b)
m = fleet_metrics(log)
print("strict:", m["strict"], "paths [m]:", [round(d, 1) for d in m["camera_distance"]])
print(f"closest approach between the cameras: {m['closest_approach']['distance']:.3f} m")

# %%
# The same seeds with one camera on ``crowd`` (look-ahead + search) against two on ``two-uavs``.
crowd = vsmpc.load("crowd")
crowd = crowd.with_(controller=crowd.controller.__class__(selection="lookahead", search=True))
one, two = [], []
for seed in seeds:
    one.append(metrics(vsmpc.simulate(crowd, seed=seed, steps=steps)))
    two.append(fleet_metrics(FleetLoop(fleet, seed=seed, steps=steps).run()))
print(f"one camera: strict {sum(r['strict'] for r in one)}/{len(one)}, median path "
      f"{np.median([r['camera_distance'] for r in one]):.1f} m")
print(f"two cameras: strict {sum(r['strict'] for r in two)}/{len(two)}, median path per camera "
      f"{np.median([r['camera_distance'] for r in two], axis=0).round(1).tolist()} m")
