"""Figures of the states and inputs the models beyond the paper add (docs/interpretation.md §13).

Each model declares its log arrays with how to draw them (:class:`~vsmpc.models.spec.LogArray`,
:class:`~vsmpc.models.spec.Panel`): a double-integrator camera its velocity state against the
bounds (16) and the accelerations it applied against theirs, unicycles their headings, a chosen
altitude its altitude within [h_min, h_max] with the half view it gave. :func:`plot_panel` draws
one such array on given axes and returns its artists; :func:`vehicles_figure` stacks the panels a
run has (``vehicles.png`` of ``vsmpc run``). Nothing here knows a model.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vsmpc.models.spec import Panel
from vsmpc.plotting import CAMERA_COLOR, DPI, PANEL_SIZE, robot_color, save
from vsmpc.run_view import RunView

AXIS_STYLE = {0: "-", 1: "--"}


def panels(run: RunView) -> list[tuple[str, Panel]]:
    """(array name, panel) of every model array of the run that has a panel, in the models' order."""
    out = []
    for a in run.extras:
        if a.panel is not None:
            out.append((a.name, a.panel(_record(run, a.name))))
    return out


def _record(run: RunView, name: str) -> Any:
    """The scenario record (camera, sensor or robot) whose model declared the array ``name``."""
    from vsmpc.models import specs

    s = run.scenario
    cam, rob, sen = specs(s)
    for spec, record in ((cam, s.camera), (sen, s.sensor), (rob, s.robots[0])):
        if any(a.name == name for a in spec.arrays(record)):
            return record
    raise KeyError(name)


def has_vehicle_states(run: RunView) -> bool:
    """Whether the run has any array a model draws."""
    return bool(panels(run))


def plot_panel(ax: Axes, run: RunView, name: str, panel: Panel) -> list[Artist]:
    """``run.arrays[name]`` against time as ``panel`` says, with its bounds dotted."""
    a, out = run.arrays, list[Artist]()
    t, values = a["t"], a[name]
    color = panel.color or CAMERA_COLOR
    if panel.style == "axes":
        for axis in (0, 1):
            style: dict[str, Any] = {
                "color": color,
                "ls": AXIS_STYLE[axis],
                "lw": 1.0,
                "label": f"${panel.symbol}_{'xy'[axis]}$",
            }
            if panel.step:  # a command held over its step
                out += ax.step(t, values[:, axis], where="post", **style)
            else:
                out += ax.plot(t, values[:, axis], **style)
    elif panel.style == "robots":
        for i in range(values.shape[1]):
            y = np.unwrap(values[:, i]) if panel.unwrap else values[:, i]
            out += ax.plot(t, y, color=robot_color(i), lw=1.0, label=f"${panel.symbol}_{{{i + 1}}}$")
    else:
        out += ax.plot(t, values, color=color, lw=1.2, label=f"${panel.symbol}$")
    for b in panel.bounds:
        out.append(ax.axhline(b, color="grey", lw=0.7, ls=":"))
    ax.set_ylabel(panel.ylabel)
    if panel.secondary is not None:
        label, factor = panel.secondary
        right = ax.secondary_yaxis(
            "right", functions=(lambda v: np.multiply(factor, v), lambda v: np.divide(v, factor))
        )
        right.set_ylabel(label)
        out.append(right)
    return out


def vehicles_figure(run: RunView) -> Figure:
    """The panels the run has, one above the other, against time (``PANEL_SIZE`` each), with the
    bounds of the run's scenario."""
    chosen = panels(run)
    w, h = PANEL_SIZE
    fig = Figure(figsize=(w, h * len(chosen)), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(chosen), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (name, panel) in zip(axes, chosen, strict=True):
        plot_panel(ax, run, name, panel)
        ax.grid(alpha=0.25)
        ax.legend(loc="upper right", fontsize=8, ncols=4)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(run.title, fontsize=10)
    return fig


def write_vehicle_figure(run: RunView, folder: str | Path) -> list[Path]:
    """Write ``vehicles.png`` into ``folder`` when the run has such states; returns the paths written."""
    if not has_vehicle_states(run):
        return []
    return [save(vehicles_figure(run), Path(folder) / "vehicles.png")]
