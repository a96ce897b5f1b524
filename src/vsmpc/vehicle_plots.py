"""Figures of the states the models beyond the paper add (docs/interpretation.md §13).

- :func:`plot_camera_velocity` and :func:`plot_camera_acceleration`: a double-integrator camera's
  velocity state against its bounds (16) and the accelerations it applied against theirs;
- :func:`~vsmpc.plotting.plot_headings` (in the top view): unicycle headings as arrows along the
  real paths, and here their angle over time;
- :func:`plot_altitude`: the altitude the MPC chose, within [h_min, h_max], and the field of view
  it gave.

Each takes ``ax=`` and returns its artists; :func:`vehicles_figure` stacks the panels a run has
(``vehicles.png`` of ``vsmpc run``). Bounds are read from the run's scenario when given.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vsmpc.plotting import CAMERA_COLOR, DPI, PANEL_SIZE, robot_color, save
from vsmpc.run_view import RunView

AXIS_STYLE = {0: "-", 1: "--"}


def has_vehicle_states(run: RunView) -> bool:
    """Whether the run has any of the states of this module's panels."""
    return any(k in run.arrays for k in ("camera_velocity", "altitude", "robots_heading"))


def _per_axis(ax: Axes, run: RunView, key: str, color: str, symbol: str, ylabel: str, step: bool,
              bounds: tuple[Any, Any] | None) -> list[Artist]:
    """``run.arrays[key]`` (K, 2) against time, x solid and y dashed, with dotted ``bounds`` when given."""
    a, out = run.arrays, list[Artist]()
    for axis in (0, 1):
        style: dict[str, Any] = {"color": color, "ls": AXIS_STYLE[axis], "lw": 1.0, "label": f"${symbol}_{'xy'[axis]}$"}
        if step:  # a command held over its step
            out += ax.step(a["t"], a[key][:, axis], where="post", **style)
        else:
            out += ax.plot(a["t"], a[key][:, axis], **style)
    if bounds is not None:
        for b in (*bounds[0], *bounds[1]):
            out.append(ax.axhline(b, color="grey", lw=0.7, ls=":"))
    ax.set_ylabel(ylabel)
    return out


def plot_camera_velocity(ax: Axes, run: RunView, bounds: tuple[Any, Any] | None = None) -> list[Artist]:
    """v_x, v_y(t_k) [m/s] of a double-integrator camera, with the bounds (16) when given."""
    return _per_axis(ax, run, "camera_velocity", CAMERA_COLOR, "v", "velocity [m/s]", False, bounds)


def plot_camera_acceleration(ax: Axes, run: RunView, bounds: tuple[Any, Any] | None = None) -> list[Artist]:
    """The accelerations a_x, a_y applied at each step [m/s²], with their bounds when given."""
    return _per_axis(ax, run, "camera_acceleration", "tab:purple", "a", "acceleration [m/s²]", True, bounds)


def plot_altitude(ax: Axes, run: RunView, limits: tuple[float, float] | None = None) -> list[Artist]:
    """h(t_k) [m], with [h_min, h_max] when given; the right axis shows the half field of view k_x h."""
    a, out = run.arrays, list[Artist]()
    out += ax.plot(a["t"], a["altitude"], color=CAMERA_COLOR, lw=1.2, label="altitude $h$")
    if limits is not None:
        for b in limits:
            out.append(ax.axhline(b, color="grey", lw=0.7, ls=":"))
    ax.set_ylabel("altitude [m]")
    if run.view_per_metre is not None:
        k = float(run.view_per_metre[0])
        right = ax.secondary_yaxis("right", functions=(lambda h: np.multiply(k, h), lambda s: np.divide(s, k)))
        right.set_ylabel("half view [m]")
        out.append(right)
    return out


def vehicles_figure(run: RunView) -> Figure:
    """The panels the run has, one above the other, against time (``PANEL_SIZE`` each), with the
    bounds of the run's scenario."""
    a, scenario = run.arrays, run.scenario
    panels: list[str] = []
    if "camera_velocity" in a:
        panels += ["velocity", "acceleration"]
    if "altitude" in a:
        panels.append("altitude")
    if "robots_heading" in a:
        panels.append("heading")
    w, h = PANEL_SIZE
    fig = Figure(figsize=(w, h * len(panels)), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    cam = getattr(scenario, "camera", None)
    pin = getattr(getattr(scenario, "sensor", None), "pinhole", None)
    for ax, name in zip(axes, panels, strict=True):
        if name == "velocity":
            plot_camera_velocity(ax, run, None if cam is None else (cam.velocity_min, cam.velocity_max))
        elif name == "acceleration":
            di = None if cam is None else cam.double_integrator
            plot_camera_acceleration(ax, run, None if di is None else (di.acceleration_min, di.acceleration_max))
        elif name == "altitude":
            plot_altitude(ax, run, None if pin is None else (pin.altitude_min, pin.altitude_max))
        else:
            for i in range(run.n_robots):
                ax.plot(a["t"], np.unwrap(a["robots_heading"][:, i]), color=robot_color(i), lw=1.0,
                        label=f"$\\theta_{{{i + 1}}}$")
            ax.set_ylabel("heading [rad]")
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
