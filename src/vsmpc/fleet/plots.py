"""Figures of a fleet run (:class:`~vsmpc.fleet.log.FleetLog`): a top view, who served whom, Fig. 4/5-style
uncertainty panels, the PNG files of a run folder and a GIF of the top view.

Each camera c keeps one colour everywhere (:func:`camera_color`, matplotlib's tab10 without its grey, then
tab20's light shades); robots are grey. The targets, in the order of ``arrays["uncertainty"]``: each camera's
own landmark need (``camera c landmark``), then each robot (``robot i``); ``arrays["assigned"]`` names them per
camera as 0 (its landmark need) and i (robot i). The field of view of camera c is
[c + s_min, c + s_max] with its sensor's ``fov_min``/``fov_max`` [m]. Positions in metres, times in seconds.

Plot functions draw on the ``ax``/``axes`` given (a new Agg :class:`~matplotlib.figure.Figure` when None, its
figure ``artists[0].figure``) and return the artists they drew; nothing here uses pyplot or shows a figure,
and matplotlib is imported only when a function runs (``import vsmpc`` stays free of it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from vsmpc.fleet.log import FleetLog

__all__ = [
    "animate_fleet",
    "assignment_figure",
    "camera_color",
    "target_labels",
    "top_view",
    "uncertainty_panels",
    "write_fleet_figures",
]

_TAB10 = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf")
_TAB10_LIGHT = ("#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5")
_CAMERA_COLORS = _TAB10 + _TAB10_LIGHT
ROBOT_COLOR = "0.45"
DESIRED_COLOR = "0.65"
TOP_VIEW_SIZE = (9.0, 6.5)
ANIMATION_SIZE = (7.0, 5.0)
"""Frame size [inches]: 560 × 400 pixels at 80 dpi."""
MAX_FRAMES = 150
"""Most frames :func:`animate_fleet` draws when it chooses the stride."""


def camera_color(c: int) -> str:
    """Camera c's colour (0-based), the same in every figure of the fleet."""
    return _CAMERA_COLORS[c % len(_CAMERA_COLORS)]


def target_labels(log: FleetLog) -> list[str]:
    """The targets' names in the order of ``arrays["uncertainty"]``: each camera's landmark need, then each robot."""
    nc, nr = log.fleet.n_cameras, log.fleet.n_robots
    return [f"camera {c + 1} landmark" for c in range(nc)] + [f"robot {i + 1}" for i in range(nr)]


def _new_axes(size: tuple[float, float]) -> tuple[Figure, Axes]:
    """A new Agg figure of ``size`` [inches] at the single camera's DPI, and its one axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from vsmpc.plotting import DPI

    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _fov(log: FleetLog, c: int, centre: NDArray[Any], **kw: Any) -> Rectangle:
    """Camera c's field of view around ``centre`` [m] as an unfilled rectangle (not yet added to axes)."""
    from matplotlib.patches import Rectangle

    s = log.fleet.sensors[c]
    lo, hi = np.asarray(s.fov_min, dtype=float), np.asarray(s.fov_max, dtype=float)
    xy = (float(centre[0] + lo[0]), float(centre[1] + lo[1]))
    return Rectangle(xy, float(hi[0] - lo[0]), float(hi[1] - lo[1]), fill=False, **kw)


def _add(ax: Axes, patch: Rectangle) -> Rectangle:
    ax.add_patch(patch)
    return patch


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first step, length) of each run of True in ``mask``."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(int(s), int(e - s)) for s, e in zip(starts, ends, strict=True)]


def _segments(path: NDArray[Any], mask: NDArray[np.bool_]) -> list[NDArray[Any]]:
    """The segments path[k] → path[k + 1] for the steps k where ``mask`` holds."""
    return [path[k : k + 2] for k in np.flatnonzero(mask[:-1])]


# ----------------------------------------------------------------------------------------
# Top view


def top_view(log: FleetLog, ax: Axes | None = None) -> list[Artist]:
    """Cameras' real paths (one colour each) with their fields of view at the last step, robots' real paths
    (grey) and desired paths (dashed), landmarks (stars); a robot's path is thick in camera c's colour while c is
    assigned to it and dotted in that colour where c saw it; a camera's path is thick while it flies to its landmark."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    ax = _new_axes(TOP_VIEW_SIZE)[1] if ax is None else ax
    a, nc, nr = log.arrays, log.fleet.n_cameras, log.fleet.n_robots
    cams, robots, assigned = a["cameras"], a["robots"], a["assigned"]
    out: list[Artist] = []
    for i in range(nr):
        out += ax.plot(*a["robots_desired"][:, i].T, color=DESIRED_COLOR, lw=0.9, ls="--")
        out += ax.plot(*robots[:, i].T, color=ROBOT_COLOR, lw=1.0)
    for c in range(nc):
        col = camera_color(c)
        segs = [s for i in range(nr) for s in _segments(robots[:, i], assigned[:, c] == i + 1)]
        segs += _segments(cams[:, c], assigned[:, c] == 0)
        if segs:
            out.append(ax.add_collection(LineCollection(segs, colors=col, linewidths=4.0, alpha=0.35)))
        seen = a["seen_robots"][:, c, :]
        if seen.any():
            out += ax.plot(*robots[seen].T, ".", color=col, markersize=4, alpha=0.9)
    handles: list[Any] = []
    for c in range(nc):
        col = camera_color(c)
        line = ax.plot(*cams[:, c].T, color=col, lw=1.4, label=f"camera {c + 1}")[0]
        out += [line, *ax.plot(*cams[0, c], "s", color=col, markersize=5)]
        out.append(ax.add_patch(_fov(log, c, cams[-1, c], edgecolor=col, lw=1.4)))
        handles.append(line)
    out += ax.plot(*a["landmarks"].T, "*", color="black", markersize=12, linestyle="none", label="landmarks")
    handles += [
        out[-1],
        Line2D([], [], color=ROBOT_COLOR, lw=1.0, label="robots, real"),
        Line2D([], [], color=DESIRED_COLOR, lw=0.9, ls="--", label="robots, desired"),
        Line2D([], [], color="0.3", lw=4.0, alpha=0.35, label="assigned (camera's colour)"),
        Line2D([], [], color="0.3", marker=".", ls="none", label="seen (camera's colour)"),
        Line2D([], [], color="0.3", marker="s", ls="none", markersize=5, label="camera start"),
        Line2D([], [], color="0.3", marker="s", ls="none", markerfacecolor="none", label="field of view, last step"),
    ]
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.25)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    ax.set_title(f"{log.fleet.name}: top view", fontsize=10)
    return out


# ----------------------------------------------------------------------------------------
# Assignment


def assignment_figure(log: FleetLog, ax: Axes | None = None) -> list[Artist]:
    """Who served whom: one row per target (each camera's landmark need, then each robot, top down) over t [s];
    a light bar in camera c's colour while c was assigned the target, a solid bar where c saw it (each camera its
    own band within a robot's row)."""
    from matplotlib.patches import Patch

    a, nc, nr = log.arrays, log.fleet.n_cameras, log.fleet.n_robots
    ax = _new_axes(_assignment_size(nc + nr))[1] if ax is None else ax
    t, tau = a["t"], float(log.fleet.tau)
    labels = target_labels(log)
    band = 0.8 / nc
    out: list[Artist] = []

    def bars(mask: NDArray[np.bool_], y: float, h: float, col: str, alpha: float) -> None:
        spans = [(float(t[k]), n * tau) for k, n in _runs(mask)]
        if spans:
            out.append(ax.broken_barh(spans, (y, h), facecolors=col, alpha=alpha, linewidth=0))

    for c in range(nc):
        col = camera_color(c)
        bars(a["assigned"][:, c] == 0, c - 0.4, 0.8, col, 0.3)
        bars(np.asarray(a["seen_landmarks"][:, c, :].any(axis=-1)), c - 0.25, 0.5, col, 1.0)
        for i in range(nr):
            y = nc + i - 0.4 + c * band
            bars(a["assigned"][:, c] == i + 1, y, band, col, 0.3)
            bars(a["seen_robots"][:, c, i], y + 0.15 * band, 0.7 * band, col, 1.0)
    ax.set_yticks(range(nc + nr), labels, fontsize=7 if nc + nr <= 30 else 5)
    ax.set_ylim(nc + nr - 0.5, -0.5)
    ax.set_xlim(float(t[0]), float(t[-1]) + tau)
    ax.set_xlabel("t [s]")
    ax.grid(axis="x", alpha=0.25)
    handles = [Patch(color=camera_color(c), label=f"camera {c + 1}") for c in range(nc)]
    handles += [Patch(color="0.3", alpha=0.3, label="assigned"), Patch(color="0.3", label="seen")]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    ax.set_title(f"{log.fleet.name}: assignment ({log.assignment})", fontsize=10)
    return out


# ----------------------------------------------------------------------------------------
# Uncertainty panels


def panel_grid(n: int) -> tuple[int, int]:
    """(rows, columns) of ``n`` panels: one column up to six, then up to six rows per column."""
    cols = max(1, math.ceil(n / 6))
    return math.ceil(n / cols), cols


def _assignment_size(n: int) -> tuple[float, float]:
    return 10.0, 1.6 + 0.22 * n


def _panel_axes(log: FleetLog) -> tuple[Figure, list[Axes]]:
    """A new figure with one panel per target (shared t axis), the grid's unused cells removed."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from vsmpc.plotting import DPI

    n = log.fleet.n_cameras + log.fleet.n_robots
    rows, cols = panel_grid(n)
    fig = Figure(figsize=(max(10.0, 4.2 * cols), 0.8 + 1.7 * rows), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.subplots(rows, cols, sharex=True, squeeze=False)
    for ax in grid.ravel()[n:]:
        ax.remove()
    for c in range(cols):  # the lowest panel of each column keeps its t labels
        low = grid[(n - 1 - c) // cols, c] if c < n else None
        if low is not None:
            low.xaxis.set_tick_params(labelbottom=True)
            low.set_xlabel("t [s]")
    fig.suptitle(f"{log.fleet.name}: uncertainty over threshold, $p_j / p_{{max_j}}$", fontsize=10)
    return fig, list(grid.ravel()[:n])


def uncertainty_panels(log: FleetLog, axes: Sequence[Axes] | Any = None) -> list[Artist]:
    """One panel per target (each camera's landmark need, then each robot): p_j / p_max_j with the line 1 and,
    shaded in camera c's colour, the steps where camera c saw the target. ``axes``: at least N_c + N_r axes (any
    shape, read in order); None makes a figure (a grid, up to six panels per column)."""
    a, nc, nr = log.arrays, log.fleet.n_cameras, log.fleet.n_robots
    n = nc + nr
    panels = _panel_axes(log)[1] if axes is None else list(np.asarray(axes, dtype=object).ravel())
    if len(panels) < n:
        raise ValueError(f"uncertainty_panels needs {n} axes (one per target), got {len(panels)}")
    t, tau = a["t"], float(log.fleet.tau)
    edges = np.append(t, t[-1] + tau)
    ratio = a["uncertainty"] / a["threshold"][None, :]
    top = max(1.25, 1.08 * float(np.nanmax(ratio)))
    out: list[Artist] = []
    for j, (ax, name) in enumerate(zip(panels, target_labels(log), strict=False)):
        if j < nc:
            seen = {j: a["seen_landmarks"][:, j, :].any(axis=-1)}
        else:
            seen = {c: a["seen_robots"][:, c, j - nc] for c in range(nc)}
        for c, mask in seen.items():
            if mask.any():
                on = np.append(mask, False)
                out.append(
                    ax.fill_between(
                        edges,
                        0,
                        1,
                        where=on,
                        step="post",
                        color=camera_color(c),
                        alpha=0.25,
                        linewidth=0,
                        transform=ax.get_xaxis_transform(),
                    )
                )
        col = camera_color(j) if j < nc else "black"
        out += ax.plot(t, ratio[:, j], color=col, lw=1.2)
        out.append(ax.axhline(1.0, color="red", lw=0.9, ls="--"))
        ax.set_ylim(0.0, top)
        ax.set_xlim(float(t[0]), float(edges[-1]))
        ax.set_title(f"({_letter(j)}) {name}", loc="left", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.25)
    return out


def _letter(j: int) -> str:
    letters = "abcdefghijklmnopqrstuvwxyz"
    return letters[j] if j < 26 else letters[j // 26 - 1] + letters[j % 26]


# ----------------------------------------------------------------------------------------
# Files


def write_fleet_figures(log: FleetLog, folder: str | Path) -> list[Path]:
    """Write ``top_view.png``, ``assignment.png`` and ``figure.png`` (the panels) into ``folder`` (Agg figures,
    no pyplot); returns the paths."""
    from vsmpc.plotting import save

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    fig, ax = _new_axes(TOP_VIEW_SIZE)
    top_view(log, ax)
    paths.append(_saved(save, fig, folder / "top_view.png"))
    fig, ax = _new_axes(_assignment_size(log.fleet.n_cameras + log.fleet.n_robots))
    assignment_figure(log, ax)
    paths.append(_saved(save, fig, folder / "assignment.png"))
    fig, panels = _panel_axes(log)
    uncertainty_panels(log, panels)
    paths.append(_saved(save, fig, folder / "figure.png"))
    return paths


def _saved(save: Any, fig: Figure, path: Path) -> Path:
    """``save(fig, path)``, then the figure emptied (its memory released; it never was pyplot's)."""
    try:
        return Path(save(fig, path))
    finally:
        fig.clear()


# ----------------------------------------------------------------------------------------
# Animation


def animate_fleet(
    log: FleetLog, path: str | Path, *, fps: float = 25, stride: int | None = None, progress: bool = False
) -> Path:
    """A GIF of the top view over time: each camera (square) with its field of view and a line to its assigned
    target's position (a robot's model position, or the landmark its need flies to), robots as dots, every
    ``stride`` steps (default: the least stride giving at most :data:`MAX_FRAMES` frames); returns ``path``.

    As :mod:`vsmpc.animation`: the static background is drawn once and the moving artists blitted on it, each
    frame quantised by Pillow (128 colours), so a frame costs milliseconds rather than a full redraw."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from PIL import Image

    from vsmpc.errors import InputError
    from vsmpc.progress import progress as progress_bar

    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise InputError("path", str(path), "must end in .gif")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not (math.isfinite(fps) and fps > 0):
        raise InputError("fps", fps, "must be > 0")
    a, nc, nr = log.arrays, log.fleet.n_cameras, log.fleet.n_robots
    k_steps = int(a["t"].size)
    stride = max(1, math.ceil(k_steps / MAX_FRAMES)) if stride is None else stride
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise InputError("stride", stride, "must be an integer >= 1")
    cams, robots, lms = a["cameras"], a["robots"], a["landmarks"]

    fig = Figure(figsize=ANIMATION_SIZE, dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.1, 0.86, 0.82))
    for i in range(nr):
        ax.plot(*a["robots_desired"][:, i].T, color=DESIRED_COLOR, lw=0.8, ls="--")
    ax.plot(*lms.T, "*", color="black", markersize=11, linestyle="none")
    pad = max(float(np.abs([*s.fov_min, *s.fov_max]).max()) for s in log.fleet.sensors) + 0.03
    pts = np.concatenate([cams.reshape(-1, 2), robots.reshape(-1, 2), lms])
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.25)
    (dots,) = ax.plot([], [], "o", color=ROBOT_COLOR, markersize=4)
    trails = [ax.plot([], [], color=camera_color(c), lw=0.8, alpha=0.4)[0] for c in range(nc)]
    links = [ax.plot([], [], color=camera_color(c), lw=1.0)[0] for c in range(nc)]
    marks = [ax.plot([], [], "s", color=camera_color(c), markersize=6, label=f"camera {c + 1}")[0] for c in range(nc)]
    boxes = [_add(ax, _fov(log, c, cams[0, c], edgecolor=camera_color(c), lw=1.4)) for c in range(nc)]
    title = fig.text(0.1, 0.95, " ", fontsize=9)
    if nc <= 12:
        ax.legend(loc="upper right", fontsize=6, framealpha=0.6)
    moving: list[Artist] = [dots, *trails, *links, *marks, *boxes, title]
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    fmin = [np.asarray(s.fov_min, dtype=float) for s in log.fleet.sensors]

    steps = range(0, k_steps, stride)
    frames: list[Any] = []
    with progress_bar(len(steps), f"animate {path.name}", "frame", progress) as bar:
        for k in steps:
            dots.set_data(*robots[k].T)
            for c in range(nc):
                j = int(a["assigned"][k, c])
                target = lms[int(a["landmark_used"][k, c])] if j == 0 else a["robots_model"][k, j - 1]
                trails[c].set_data(*cams[: k + 1, c].T)
                links[c].set_data([cams[k, c, 0], target[0]], [cams[k, c, 1], target[1]])
                marks[c].set_data([cams[k, c, 0]], [cams[k, c, 1]])
                boxes[c].set_xy((float(cams[k, c, 0] + fmin[c][0]), float(cams[k, c, 1] + fmin[c][1])))
            title.set_text(f"{log.fleet.name}   t = {a['t'][k]:6.2f} s   ({log.assignment})")
            canvas.restore_region(background)
            for artist in moving:
                fig.draw_artist(artist)
            rgb = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])
            frames.append(rgb.quantize(colors=128, method=Image.Quantize.FASTOCTREE))
            bar.update(1)
    fig.clear()
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=round(1000.0 / fps), loop=0, disposal=1)
    return path
