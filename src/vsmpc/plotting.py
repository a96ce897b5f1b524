"""Static figures of a run: the paper's Fig. 4/5 (one panel per robot, landmark, uncertainties) and a top view.

Every ``plot_*`` function draws on the ``ax`` it is given and returns the artists it added; the
``*_figure`` functions build a :class:`matplotlib.figure.Figure` (Agg canvas, no pyplot, never
shown) of a fixed pixel size. Inputs are a :class:`RunView`: the arrays of ``run.npz``
(docs/guide/run-log.md) and the few scenario settings the figures need, built from a
:class:`~vsmpc.simulation.RunLog` or read from a run folder.

Conventions (paper Sect. IV-B, Fig. 4 caption): the camera frame coordinates are s_i = r_i − c for
robot i and s_c = c − m for the landmark (eqs (11)–(12)); the field of view is s_min … s_max
(orange); the tolerance bounds (21) are s_min − δ_j and s_max + δ_j with δ_j = δ⁻ while target j
is selected by (20) and δ⁺ otherwise (22), drawn in magenta (robot 1), cyan (robot 2) and black
(landmark). Uncertainties p_j [m²] (17)–(18) are drawn with their thresholds p_max_j (23).
All positions are in metres, times in seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
from numpy.typing import NDArray

from vsmpc import layout
from vsmpc.results import visit_start_mask
from vsmpc.run_view import REQUIRED, RunView

__all__ = ["REQUIRED", "RunView", "compare_figure", "paper_figure", "top_view_figure", "write_figures"]

FOV_COLOR = "orange"
DESIRED_COLOR = "green"
CAMERA_COLOR = "darkorange"
_TAB20 = (
    "#1f77b4",
    "#aec7e8",
    "#ff7f0e",
    "#ffbb78",
    "#2ca02c",
    "#98df8a",
    "#d62728",
    "#ff9896",
    "#9467bd",
    "#c5b0d5",
    "#8c564b",
    "#c49c94",
    "#e377c2",
    "#f7b6d2",
    "#7f7f7f",
    "#c7c7c7",
    "#bcbd22",
    "#dbdb8d",
    "#17becf",
    "#9edae5",
)
"""matplotlib's tab20: distinct colours for targets beyond the first eight (up to 28 in all)."""
_TARGET_COLORS = ("black", "magenta", "cyan", "tab:purple", "tab:brown", "tab:olive", "tab:pink", "tab:gray", *_TAB20)
_ROBOT_PATH_COLORS = ("tab:red", "tab:blue", "tab:purple", "tab:brown", "tab:olive", "tab:pink", "tab:gray", *_TAB20)

DPI = 100
"""Resolution of the saved PNGs [pixels per inch]; sizes below are in inches."""
PANEL_SIZE = (10.0, 2.3)
TOP_VIEW_SIZE = (8.0, 6.5)
COMPARE_SIZE = (12.0, 7.0)


def target_color(j: int) -> str:
    """Colour of target j (0 the landmark, black; 1 robot 1, magenta; 2 robot 2, cyan; as the paper)."""
    return _TARGET_COLORS[j % len(_TARGET_COLORS)]


def robot_color(i: int) -> str:
    """Colour of robot i's real and model paths in the top view (i = 0 for robot 1)."""
    return _ROBOT_PATH_COLORS[i % len(_ROBOT_PATH_COLORS)]


target_name = layout.target_name
"""Target j's name (``landmark``, ``robot j``), :func:`vsmpc.layout.target_name`."""


# ----------------------------------------------------------------------------------------
# Panels


def shade_selected(ax: Axes, run: RunView, targets: Sequence[int], alpha: float = 0.12) -> list[Artist]:
    """Shade, in each target's colour, the steps where (20) selects it (full axes height)."""
    t, sel = run.arrays["t"], run.arrays["selected"]
    tau = float(t[1] - t[0]) if t.size > 1 else 1.0
    edges = np.append(t, t[-1] + tau)
    out: list[Artist] = []
    for j in targets:
        on = np.append(sel == j, False)
        if not on[:-1].any():
            continue
        out.append(
            ax.fill_between(
                edges,
                0,
                1,
                where=on,
                step="post",
                color=target_color(j),
                alpha=alpha,
                linewidth=0,
                transform=ax.get_xaxis_transform(),
                label=f"{target_name(j)} selected (20)",
            )
        )
    return out


def mark_seen(ax: Axes, run: RunView, j: int, y: float = 0.03, label: str | None = None) -> list[Artist]:
    """Tick marks at the steps where target j is seen (in view, (12)), at height ``y`` in axes units."""
    t, seen = run.arrays["t"], run.arrays["seen"][:, j]
    if not seen.any():
        return []
    (line,) = ax.plot(
        t[seen],
        np.full(int(seen.sum()), y),
        "|",
        color=target_color(j),
        markersize=7,
        markeredgewidth=1.2,
        transform=ax.get_xaxis_transform(),
        clip_on=False,
        label=label if label is not None else f"{target_name(j)} seen",
    )
    return [line]


def _bounds(ax: Axes, run: RunView, j: int) -> list[Artist]:
    """Field of view (orange) and tolerance bounds s_min − δ_j, s_max + δ_j (21)–(22), per distinct axis."""
    t = run.arrays["t"]
    d = run.delta(j)
    out: list[Artist] = []
    pairs = sorted({(run.fov_min[a], run.fov_max[a]) for a in (0, 1)})
    for n, (lo, hi) in enumerate(pairs):
        fov_label = "field of view $s_{min}, s_{max}$" if n == 0 else None
        out.append(ax.axhline(lo, color=FOV_COLOR, lw=1.2, label=fov_label))
        out.append(ax.axhline(hi, color=FOV_COLOR, lw=1.2))
        tol_label = f"$s_{{min}}-\\delta_{j}$, $s_{{max}}+\\delta_{j}$" if n == 0 else None
        out += ax.plot(t, lo - d, color=target_color(j), lw=1.0, drawstyle="steps-post", label=tol_label)
        out += ax.plot(t, hi + d, color=target_color(j), lw=1.0, drawstyle="steps-post")
    return out


def _ylim(ax: Axes, run: RunView, *series: NDArray[np.float64]) -> None:
    """Limits that show the data and the field of view, not the δ⁺ bounds (±2.08 m for the paper)."""
    data = np.concatenate([np.ravel(s) for s in series] + [np.asarray(run.fov_min), np.asarray(run.fov_max)])
    lo, hi = float(np.nanmin(data)), float(np.nanmax(data))
    pad = 0.08 * (hi - lo) + 0.02
    ax.set_ylim(lo - pad, hi + pad)


def plot_robot(ax: Axes, run: RunView, i: int) -> list[Artist]:
    """Robot i (1-based) in the camera frame, as Fig. 4a/4b: s = r_i − c real (blue x, red y), s* = r_i* − c
    desired (green), field of view, tolerance bounds (21)–(22) as they switch, seen ticks, selection shading."""
    a = run.arrays
    s = a["robots"][:, i - 1] - a["camera"]
    s_star = a["robots_desired"][:, i - 1] - a["camera"]
    t = a["t"]
    out = shade_selected(ax, run, [i])
    out += ax.plot(t, s[:, 0], color="tab:blue", lw=1.3, label="$s_x$")
    out += ax.plot(t, s[:, 1], color="tab:red", lw=1.3, label="$s_y$")
    out += ax.plot(t, s_star[:, 0], color=DESIRED_COLOR, lw=1.0, ls="--", label="$s^*_x$")
    out += ax.plot(t, s_star[:, 1], color=DESIRED_COLOR, lw=1.0, ls=":", label="$s^*_y$")
    out += _bounds(ax, run, i)
    out += mark_seen(ax, run, i)
    _ylim(ax, run, s, s_star)
    ax.set_ylabel(f"robot {i}, $r_{{{i}}}-c$ [m]")
    return out


def plot_landmark(ax: Axes, run: RunView) -> list[Artist]:
    """The landmark in the camera frame, as Fig. 4c: s_c = c − m (blue x, red y) with s_min − δ_0, s_max + δ_0."""
    a = run.arrays
    s = a["camera"] - a["landmark"][None, :]
    t = a["t"]
    out = shade_selected(ax, run, [0])
    out += ax.plot(t, s[:, 0], color="tab:blue", lw=1.3, label="$s_{cx}$")
    out += ax.plot(t, s[:, 1], color="tab:red", lw=1.3, label="$s_{cy}$")
    out += _bounds(ax, run, 0)
    out += mark_seen(ax, run, 0)
    _ylim(ax, run, s)
    ax.set_ylabel("landmark, $c-m$ [m]")
    return out


def _sci(v: float, _pos: object = None) -> str:
    """1, 2, 5 × 10^e tick labels."""
    if v <= 0:
        return ""
    e = int(np.floor(np.log10(v) + 1e-9))
    m = round(v / 10.0**e)
    return f"$10^{{{e}}}$" if m == 1 else f"${m}\\times10^{{{e}}}$"


def _log_ticks(ax: Axes) -> None:
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(_sci))
    ax.yaxis.set_minor_formatter(NullFormatter())


def plot_uncertainty(ax: Axes, run: RunView, log_scale: bool = True) -> list[Artist]:
    """Every p_j [m²] (17)–(18) with its threshold p_max_j (23) dashed, as Fig. 4d; selection shaded, seen ticks."""
    a = run.arrays
    t, p, th = a["t"], a["uncertainty"], a["threshold"]
    targets = list(range(p.shape[1]))
    out = shade_selected(ax, run, targets, alpha=0.10)
    for j in targets:
        out += ax.plot(t, p[:, j], color=target_color(j), lw=1.3, label=f"$p_{{{j}}}$ {target_name(j)}")
        out.append(ax.axhline(th[j], color=target_color(j), lw=1.0, ls="--", label=f"$p_{{max{j}}}$"))
        out += mark_seen(ax, run, j, y=0.03 + 0.05 * j, label="")
    if log_scale:
        ax.set_yscale("log")
        _log_ticks(ax)
        floor, top = float(np.nanmin(p)), float(max(np.nanmax(p), th.max()))
        ax.set_ylim(floor / 3.0, top * 1.3)  # room below the data for the seen ticks
    ax.set_ylabel("uncertainty $p_j$ [m$^2$]")
    return out


def _legend(ax: Axes) -> None:
    handles, labels = ax.get_legend_handles_labels()
    keep = [(h, lab) for h, lab in zip(handles, labels, strict=True) if lab and not lab.startswith("_")]
    if keep:
        ax.legend(
            *zip(*keep, strict=True),
            loc="upper left",
            bbox_to_anchor=(1.005, 1.0),
            fontsize=7,
            frameon=False,
            borderaxespad=0.0,
        )


def paper_figure(run: RunView) -> Figure:
    """The paper's Fig. 4/5 for any run: (a), (b), … one panel per robot, then the landmark, then uncertainties.

    Size: ``PANEL_SIZE`` per panel at ``DPI`` (1000 × 230 pixels per panel; 1000 × 920 for two robots).
    """
    n = run.n_robots + 2
    fig = Figure(figsize=(PANEL_SIZE[0], PANEL_SIZE[1] * n), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    letters = "abcdefghijklmnopqrstuvwxyz"
    for i in range(1, run.n_robots + 1):
        plot_robot(axes[i - 1], run, i)
    plot_landmark(axes[-2], run)
    plot_uncertainty(axes[-1], run)
    for k, ax in enumerate(axes):
        ax.set_title(f"({letters[k % 26]})", loc="left", fontsize=9)
        ax.grid(alpha=0.25)
        _legend(ax)
    axes[-1].set_xlabel("t [s]")
    t = run.arrays["t"]
    axes[-1].set_xlim(float(t[0]), float(t[-1]))
    fig.suptitle(run.title, fontsize=10)
    return fig


# ----------------------------------------------------------------------------------------
# Top view (the paper's Fig. 1)


def visit_starts(seen: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Steps k where a visit of a target starts (seen at k, not at k − 1), for one column of ``seen``."""
    return np.flatnonzero(visit_start_mask(seen))


def fov_square(run: RunView, c: NDArray[np.float64], k: int | None = None, **kw: Any) -> Rectangle:
    """The field of view [c + s_min, c + s_max] in the world frame, for the camera at c [m] (at step
    ``k``'s altitude when the MPC chose it)."""
    fmin, fmax = (np.asarray(run.fov_min), np.asarray(run.fov_max)) if k is None else run.fov_at(k)
    lo = c + fmin
    w, h = fmax - fmin
    return Rectangle((float(lo[0]), float(lo[1])), float(w), float(h), fill=False, **kw)


def plot_top_view(ax: Axes, run: RunView) -> list[Artist]:
    """World-frame top view: desired paths r_i* (green), real r_i (solid) and model r_im (dashed) paths,
    camera c and model c_m paths (orange), landmark m, and the field of view at the start of each visit
    (each correction, (12)) in the colour of the target seen."""
    a = run.arrays
    out: list[Artist] = []
    for i in range(run.n_robots):
        out += ax.plot(
            *a["robots_desired"][:, i].T,
            color=DESIRED_COLOR,
            lw=2.2,
            alpha=0.45,
            label="desired $r_i^*$" if i == 0 else None,
        )
    for i in range(run.n_robots):
        col = robot_color(i)
        out += ax.plot(*a["robots"][:, i].T, color=col, lw=1.2, label=f"robot {i + 1} real $r_{{{i + 1}}}$")
        out += ax.plot(
            *a["robots_model"][:, i].T,
            color=col,
            lw=1.0,
            ls="--",
            alpha=0.8,
            label=f"robot {i + 1} model $r_{{{i + 1}m}}$",
        )
        out += ax.plot(*a["robots"][0, i], "o", color=col, markersize=5)
    out += ax.plot(*a["camera"].T, color=CAMERA_COLOR, lw=0.8, alpha=0.7, label="camera $c$")
    out += ax.plot(*a["camera_model"].T, color=CAMERA_COLOR, lw=0.8, ls="--", alpha=0.7, label="camera model $c_m$")
    out += ax.plot(*a["camera"][0], "s", color=CAMERA_COLOR, markersize=5, label="start")
    out += ax.plot(*a["landmark"], "*", color="black", markersize=13, label="landmark $m$")
    for j in range(a["seen"].shape[1]):
        for n, k in enumerate(visit_starts(a["seen"][:, j])):
            out.append(
                ax.add_patch(
                    fov_square(
                        run,
                        a["camera"][k],
                        k,
                        edgecolor=target_color(j),
                        lw=0.9,
                        alpha=0.8,
                        label=f"field of view, {target_name(j)} seen" if n == 0 else None,
                    )
                )
            )
    for extra in run.extras:
        if extra.arrows:  # an angle per robot (unicycles' headings)
            out += plot_headings(ax, run, extra.name)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return out


def plot_headings(ax: Axes, run: RunView, name: str = "robots_heading", every: int = 25) -> list[Artist]:
    """Arrows of the robots' angles ``name`` (unicycles' headings θ_i) along their real paths, every ``every`` steps."""
    a, out = run.arrays, list[Artist]()
    k = np.arange(0, run.steps, every)
    for i in range(run.n_robots):
        p, th = a["robots"][k, i], a[name][k, i]
        out.append(
            ax.quiver(
                p[:, 0],
                p[:, 1],
                np.cos(th),
                np.sin(th),
                color=robot_color(i),
                angles="xy",
                scale_units="xy",
                scale=20.0,
                width=0.004,
                alpha=0.9,
                label="heading $\\theta_i$" if i == 0 else None,
            )
        )
    return out


def top_view_figure(run: RunView) -> Figure:
    """The top view on its own figure, ``TOP_VIEW_SIZE`` at ``DPI`` (800 × 650 pixels)."""
    fig = Figure(figsize=TOP_VIEW_SIZE, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    draw_top_view(fig, run)
    return fig


def draw_top_view(fig: Figure, run: RunView) -> Axes:
    """Clear ``fig`` and draw the top view of :func:`top_view_figure` on it (grid, legend, title); returns
    its axes. The environments' ``render`` redraws its one figure with this at each frame."""
    fig.clear()
    ax = fig.add_subplot()
    plot_top_view(ax, run)
    ax.grid(alpha=0.25)
    _legend(ax)
    ax.set_title(run.title, fontsize=10)
    return ax


# ----------------------------------------------------------------------------------------
# Comparison of two runs


def plot_uncertainty_ratio(ax: Axes, run: RunView) -> list[Artist]:
    """p_j / p_max_j per target (log scale), with the threshold 1 and the divergence ratio 3."""
    a = run.arrays
    ratio = a["uncertainty"] / a["threshold"][None, :]
    out: list[Artist] = []
    for j in range(ratio.shape[1]):
        out += ax.plot(a["t"], ratio[:, j], color=target_color(j), lw=1.2, label=target_name(j))
    out.append(ax.axhline(1.0, color="gray", lw=1.0, ls="--", label="$p_j = p_{max_j}$"))
    out.append(ax.axhline(3.0, color="red", lw=0.8, ls=":", label="lost (ratio 3)"))
    ax.set_yscale("log")
    _log_ticks(ax)
    ax.set_ylabel("$p_j / p_{max_j}$")
    return out


def plot_tracking_error(ax: Axes, run: RunView, limit: float = 0.1) -> list[Artist]:
    """|r_i − r_i,nominal| [m] per robot (the success metric, docs/guide/run-log.md) with the 0.1 m limit."""
    a = run.arrays
    err = np.linalg.norm(a["robots"] - a["robots_nominal"], axis=-1)
    out: list[Artist] = []
    for i in range(run.n_robots):
        out += ax.plot(a["t"], err[:, i], color=target_color(i + 1), lw=1.2, label=f"robot {i + 1}")
    out.append(ax.axhline(limit, color="red", lw=0.8, ls=":", label=f"{limit} m"))
    ax.set_ylabel("$|r_i - r_{i,nominal}|$ [m]")
    return out


def compare_figure(runs: Sequence[RunView]) -> Figure:
    """Uncertainty ratios (top) and tracking errors (bottom) of several runs side by side, shared axes."""
    fig = Figure(figsize=COMPARE_SIZE, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(runs), sharex=True, sharey="row", squeeze=False)
    for col, run in enumerate(runs):
        plot_uncertainty_ratio(axes[0, col], run)
        plot_tracking_error(axes[1, col], run)
        axes[0, col].set_title(run.title, fontsize=10)
        axes[1, col].set_xlabel("t [s]")
        for ax in axes[:, col]:
            ax.grid(alpha=0.25)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    axes[1, 0].legend(fontsize=7, loc="upper left")
    return fig


# ----------------------------------------------------------------------------------------
# Files


def save(fig: Figure, path: str | Path) -> Path:
    """Save ``fig`` as PNG at its own size and ``DPI`` (no tight bbox, so the pixel size is fixed)."""
    path = Path(path)
    fig.savefig(path, dpi=DPI, format="png")
    return path


def write_figures(run: RunView, folder: str | Path) -> list[Path]:
    """Write ``figure.png`` (paper's Fig. 4/5) and ``top_view.png`` into ``folder``; returns the paths.
    (``vehicles.png``, of the models beyond the paper, is :func:`vsmpc.vehicle_plots.write_vehicle_figure`.)"""
    folder = Path(folder)
    return [save(paper_figure(run), folder / "figure.png"), save(top_view_figure(run), folder / "top_view.png")]
