"""Figures and animation, rendered headless (Agg) from short real runs."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from vsmpc import paper_scenario, simulate
from vsmpc.animation import animate, ffmpeg_path, frame_steps
from vsmpc.errors import InputError
from vsmpc.plotting import (
    DPI,
    PANEL_SIZE,
    TOP_VIEW_SIZE,
    RunView,
    compare_figure,
    paper_figure,
    plot_landmark,
    plot_robot,
    plot_top_view,
    plot_tracking_error,
    plot_uncertainty,
    plot_uncertainty_ratio,
    save,
    visit_starts,
    write_figures,
)
from vsmpc.scenario_file import from_dict, to_dict

STEPS = 60


@pytest.fixture(scope="module")
def run() -> RunView:
    return RunView.from_log(simulate(paper_scenario(), steps=STEPS, seed=0))


@pytest.fixture(scope="module")
def run3() -> RunView:
    """Three robots: the paper's two and a copy of robot 1 (one more panel)."""
    d = to_dict(paper_scenario())
    d["robots"].append(copy.deepcopy(d["robots"][0]))
    return RunView.from_log(simulate(from_dict(d, name="three"), steps=30, seed=0))


def pixels(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


@pytest.mark.slow  # (4 s here: make test-slow, in CI)
def test_write_figures_pngs_have_expected_size_and_content(run, tmp_path):
    paths = write_figures(run, tmp_path)
    assert [p.name for p in paths] == ["figure.png", "top_view.png"]
    fig_px, top_px = pixels(paths[0]), pixels(paths[1])
    w, h = PANEL_SIZE
    # 2 robots + landmark + uncertainty panels; matplotlib versions round the pixel size ±1
    assert np.allclose(fig_px.shape[:2], (h * 4 * DPI, w * DPI), atol=1)
    assert np.allclose(top_px.shape[:2], (TOP_VIEW_SIZE[1] * DPI, TOP_VIEW_SIZE[0] * DPI), atol=1)
    for px in (fig_px, top_px):
        assert px.var() > 100.0  # not blank
        assert len(np.unique(px.reshape(-1, 3), axis=0)) > 50  # many colours drawn


def test_paper_figure_has_one_panel_per_robot(run, run3):
    assert len(paper_figure(run).axes) == 4
    fig3 = paper_figure(run3)
    assert len(fig3.axes) == 5
    assert [ax.get_title(loc="left") for ax in fig3.axes] == ["(a)", "(b)", "(c)", "(d)", "(e)"]
    assert fig3.get_size_inches()[1] == pytest.approx(5 * PANEL_SIZE[1])


@pytest.mark.parametrize(
    "draw",
    [
        lambda ax, r: plot_robot(ax, r, 1),
        lambda ax, r: plot_robot(ax, r, 2),
        plot_landmark,
        plot_uncertainty,
        plot_top_view,
        plot_uncertainty_ratio,
        plot_tracking_error,
    ],
)
def test_plot_functions_draw_on_the_given_axes(run, draw):
    fig = Figure()
    ax, other = fig.subplots(1, 2)
    artists = draw(ax, run)
    assert artists, "returns the artists it drew"
    children = set(ax.get_children())
    assert all(a in children for a in artists)
    assert not other.lines and not other.collections and not other.patches


def test_robot_panel_bounds_switch_with_selection(run):
    """s_min − δ_i and s_max + δ_i (21)–(22): 0 while robot i is selected (δ⁻ = −0.08), ±2.08 otherwise."""
    d = run.delta(1)
    sel = np.asarray(run.arrays["selected"]) == 1
    assert np.all(d[sel] == run.delta_minus) and np.all(d[~sel] == run.delta_plus)
    fig = Figure()
    ax = fig.add_subplot()
    plot_robot(ax, run, 1)
    upper = [ln for ln in ax.lines if ln.get_drawstyle() == "steps-post"][1]
    assert np.allclose(upper.get_ydata(), run.fov_max[0] + d)
    lo, hi = ax.get_ylim()
    assert lo < run.fov_min[0] and hi > run.fov_max[0] and hi < 2.0  # the δ⁺ bounds do not squash the data


def test_top_view_draws_a_square_per_visit(run):
    fig = Figure()
    ax = fig.add_subplot()
    plot_top_view(ax, run)
    seen = np.asarray(run.arrays["seen"])
    assert len(ax.patches) == sum(len(visit_starts(seen[:, j])) for j in range(seen.shape[1])) > 0


def test_visit_starts():
    assert list(visit_starts(np.array([1, 1, 0, 0, 1, 0, 1, 1], dtype=bool))) == [0, 4, 6]
    assert list(visit_starts(np.zeros(4, dtype=bool))) == []


def test_compare_figure(run, tmp_path):
    fig = compare_figure([run, run])
    assert len(fig.axes) == 4
    assert pixels(save(fig, tmp_path / "c.png")).var() > 100.0


def test_animation_gif_has_one_frame_per_stride(run, tmp_path):
    out = tmp_path / "a.gif"
    seen: list[int] = []
    n = animate(run, out, stride=7, fps=10, dpi=40, progress=False, on_frame=seen.append)
    assert n == math.ceil(STEPS / 7) == len(frame_steps(STEPS, 7))
    assert seen == list(range(0, STEPS, 7))
    with Image.open(out) as im:
        assert im.n_frames == n
        assert im.size == (320, 180)
        assert im.info["duration"] == 100
        im.seek(n - 1)
        assert np.asarray(im.convert("RGB")).var() > 100.0


@pytest.mark.skipif(ffmpeg_path() is None, reason="no ffmpeg (pip install imageio-ffmpeg)")
def test_animation_mp4(run, tmp_path):
    out = tmp_path / "a.mp4"
    assert animate(run, out, stride=10, dpi=40, progress=False) == 6
    assert out.stat().st_size > 1000


def test_animation_rejects_bad_options(run, tmp_path):
    with pytest.raises(InputError, match="--out"):
        animate(run, tmp_path / "a.avi", progress=False)
    with pytest.raises(InputError, match="--stride"):
        animate(run, tmp_path / "a.gif", stride=0, progress=False)


def test_from_folder_rejects_missing_arrays(run, tmp_path):
    np.savez(tmp_path / "run.npz", t=np.asarray(run.arrays["t"]))
    with pytest.raises(InputError, match="lacks arrays"):
        RunView.from_folder(tmp_path)


@pytest.fixture(scope="module")
def vehicle_runs():
    from vsmpc.scenario_file import load

    return {
        name: RunView.from_log(simulate(load(name), solver="qp", seed=1, steps=60))
        for name in ("agile-uav", "unicycles", "altitude")
    }


@pytest.mark.parametrize("name", ["agile-uav", "altitude", "unicycles"])
def test_vehicle_panels_draw_on_the_given_axes(vehicle_runs, name):
    from vsmpc import plotting, vehicle_plots

    run = vehicle_runs[name]
    draws = [lambda ax, a=a, p=p: vehicle_plots.plot_panel(ax, run, a, p) for a, p in vehicle_plots.panels(run)]
    if name == "unicycles":
        draws.append(lambda ax: plotting.plot_headings(ax, run))
    assert len(draws) == {"agile-uav": 2, "altitude": 1, "unicycles": 2}[name]
    for fn in draws:
        fig = Figure()
        ax, other = fig.subplots(1, 2)
        artists = fn(ax)
        assert artists
        children = set(ax.get_children())
        assert all(a in children for a in artists if a.axes is ax)
        assert not other.lines and not other.collections and not other.patches


def test_top_view_draws_headings_and_the_altitude_view(vehicle_runs):
    from matplotlib.quiver import Quiver

    fig = Figure()
    ax = fig.subplots()
    plotting_artists = plot_top_view(ax, vehicle_runs["unicycles"])
    assert any(isinstance(a, Quiver) for a in plotting_artists)
    run = vehicle_runs["altitude"]
    k = int(np.argmax(run.arrays["altitude"]))
    lo, hi = run.fov_at(k)
    assert np.allclose(hi, 0.08 * run.arrays["altitude"][k]) and np.allclose(lo, -hi)
