"""
Reproduce the paper's Fig. 4 and Fig. 5
=======================================

The paper's scenario with a horizon of one step (Fig. 4: the thresholds are exceeded) and of 22
steps (Fig. 5: no threshold is exceeded), seed 0, with the default exact solver.
"""

# %%
import vsmpc
from vsmpc.plotting import RunView, paper_figure

s = vsmpc.paper_scenario()
runs = {n: vsmpc.simulate(s, horizon=n, seed=0) for n in (1, 22)}
for n, log in runs.items():
    ratio = (log["uncertainty"] / log["threshold"]).max(axis=0)
    print(f"N = {n:2d}: max p_j/p_max_j = {ratio.round(2)}  (landmark, robot 1, robot 2)")

# %%
# Fig. 4, N = 1: the camera corrects one target at a time too late; every ratio passes 1.
fig4 = paper_figure(RunView.from_log(runs[1]))
fig4  # noqa: B018 (the value of a notebook cell is shown: this figure)

# %%
# Fig. 5, N = 22: the horizon sees the crossings coming; no ratio reaches 1.
fig5 = paper_figure(RunView.from_log(runs[22]))
fig5  # noqa: B018 (the value of a notebook cell is shown: this figure)
