"""
Your own scenario, in code
==========================

Scenarios are frozen, validated dataclasses: start from the paper's and change what you need.
Here a third robot drives along a line below the landmark, and the camera is a little slower.
"""

# %%
import dataclasses

import vsmpc
from vsmpc.plotting import RunView, top_view_figure
from vsmpc.results import metrics
from vsmpc.scenario import Robot
from vsmpc.trajectories import Line

base = vsmpc.paper_scenario()
third = Robot(position=(0.2, 0.3), sigma=0.06, gain=1.0, trajectory=Line(start=(0.2, 0.3), velocity=(0.03, 0.0)))
s = base.with_(
    name="three-in-code",
    robots=(*base.robots, third),
    camera=dataclasses.replace(base.camera, velocity_min=(-1.5, -1.5), velocity_max=(1.5, 1.5)),
    horizon="auto",
)
log = vsmpc.simulate(s, seed=0)
m = metrics(log)
print(f"N from (27): {log.horizon}; success {m['success']}, strict {m['strict']}; visits {m['visits']}")

# %%
# A bad value is refused when the scenario is built, naming the field:
try:
    s.with_(tau=-1.0)
except vsmpc.InputError as exc:
    print(exc)

# %%
fig = top_view_figure(RunView.from_log(log))
fig  # noqa: B018 (the value of a notebook cell is shown: this figure)
