"""
Vehicles and camera beyond the paper
====================================

The paper's scenario flown by a camera that cannot change its velocity at once (a double
integrator), with unicycle robots, and seen by a pinhole camera whose altitude the MPC chooses.
Each is one key of the scenario (docs/interpretation.md §13); only ``qp`` solves the first and the
last, and it is picked when no solver is named.
"""

# %%
import os

import numpy as np

import vsmpc
from vsmpc.backends import default_solver
from vsmpc.plotting import RunView
from vsmpc.results import metrics
from vsmpc.vehicle_plots import vehicles_figure

steps = 120 if os.environ.get("VSMPC_SMOKE") else None
logs = {}
for name in ("paper", "agile-uav", "unicycles", "altitude"):
    s = vsmpc.load(name)
    logs[name] = log = vsmpc.simulate(s, solver=default_solver(s), seed=0, steps=steps)
    m = metrics(log)
    print(
        f"{name:>10}: solver {log.solver}, N = {log.horizon}, success {m['success']}, strict {m['strict']}, "
        f"visits {m['visits']}"
    )

# %%
# What the models add to the log, and the bounds it holds at every step:
a = logs["agile-uav"].arrays
print(
    "agile-uav: |a| max",
    np.abs(a["camera_acceleration"]).max().round(3),
    "m/s²;",
    "|v| max",
    np.abs(a["camera_velocity"]).max().round(3),
    "m/s",
)
u = logs["unicycles"].arrays
print(
    "unicycles: |v| max",
    np.abs(u["robots_input"][..., 0]).max().round(3),
    "m/s;",
    "|ω| max",
    np.abs(u["robots_input"][..., 1]).max().round(3),
    "rad/s",
)
h = logs["altitude"].arrays["altitude"]
print(f"altitude: from {h[0]:.2f} m, mean {h.mean():.2f} m, max {h.max():.2f} m")

# %%
fig = vehicles_figure(RunView.from_log(logs["agile-uav"]))
fig  # noqa: B018 (the value of a notebook cell is shown: this figure)
