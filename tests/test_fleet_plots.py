"""Figures and animation of a fleet run (vsmpc.fleet.plots), rendered headless (Agg) from short real runs."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import numpy as np
import pytest
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from PIL import Image

from vsmpc.errors import InputError
from vsmpc.fleet import plots
from vsmpc.fleet.file import load
from vsmpc.fleet.log import FleetLog
from vsmpc.fleet.loop import FleetLoop
from vsmpc.fleet.plots import (
    animate_fleet,
    assignment_figure,
    camera_color,
    target_labels,
    top_view,
    uncertainty_panels,
    write_fleet_figures,
)
from vsmpc.fleet.scenario import FleetScenario


def run(name: str, steps: int) -> FleetLog:
    fleet = load(name)
    assert isinstance(fleet, FleetScenario)
    return FleetLoop(fleet, seed=0, steps=steps).run()


@pytest.fixture(scope="module")
def two() -> FleetLog:
    return run("two-uavs", 60)


@pytest.fixture(scope="module")
def fleet() -> FleetLog:
    return run("fleet", 40)


@pytest.fixture(params=["two", "fleet"])
def log(request: pytest.FixtureRequest) -> FleetLog:
    return request.getfixturevalue(request.param)


def axes() -> Axes:
    fig = Figure(figsize=(8, 6))
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def sizes(log: FleetLog) -> tuple[int, int]:
    return log.fleet.n_cameras, log.fleet.n_robots


def test_top_view_one_path_per_camera_in_distinct_colours(log):
    ax = axes()
    artists = top_view(log, ax=ax)
    assert artists and all(isinstance(x, Artist) for x in artists)
    assert all(x.axes is ax for x in artists)
    nc, _ = sizes(log)
    paths = [line for line in ax.get_lines() if str(line.get_label()).startswith("camera ")]
    assert [line.get_label() for line in paths] == [f"camera {c + 1}" for c in range(nc)]
    for c, line in enumerate(paths):
        np.testing.assert_array_equal(line.get_xydata(), log.arrays["cameras"][:, c])
    colours = {to_rgba(line.get_color()) for line in paths}
    assert len(colours) == nc
    assert colours == {to_rgba(camera_color(c)) for c in range(nc)}
    legend = ax.get_legend()
    assert legend is not None
    assert [t.get_text() for t in legend.get_texts()][:nc] == [line.get_label() for line in paths]
    assert ax.get_aspect() == 1.0


def test_top_view_fields_of_view_at_the_last_step_and_landmarks(two):
    ax = axes()
    top_view(two, ax=ax)
    a = two.arrays
    boxes = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(boxes) == two.fleet.n_cameras
    for c, box in enumerate(boxes):
        s = two.fleet.sensors[c]
        np.testing.assert_allclose(box.get_xy(), a["cameras"][-1, c] + np.asarray(s.fov_min))
        assert box.get_width() == pytest.approx(s.fov_max[0] - s.fov_min[0])
        assert to_rgba(box.get_edgecolor()) == to_rgba(camera_color(c))
    (marks,) = [line for line in ax.get_lines() if line.get_label() == "landmarks"]
    np.testing.assert_array_equal(marks.get_xydata(), a["landmarks"])
    # every sighting of a robot is a dot at its position in the camera's colour
    dots = [line for line in ax.get_lines() if line.get_marker() == "."]
    assert sum(np.size(line.get_xdata()) for line in dots) == int(a["seen_robots"].sum())


def test_top_view_makes_its_own_figure():
    log = run("corridor", 20)
    artists = top_view(log)
    fig = artists[0].figure
    assert isinstance(fig, Figure) and isinstance(fig.canvas, FigureCanvasAgg)
    assert len(fig.axes) == 1


def test_assignment_figure_has_a_row_per_target(log):
    ax = axes()
    artists = assignment_figure(log, ax=ax)
    assert artists and all(isinstance(x, Artist) for x in artists)
    nc, nr = sizes(log)
    assert len(ax.get_yticks()) == nc + nr
    assert [t.get_text() for t in ax.get_yticklabels()] == target_labels(log)
    assert target_labels(log)[:nc] == [f"camera {c + 1} landmark" for c in range(nc)]
    assert ax.get_xlabel() == "t [s]"
    bars: list[Any] = artists
    colours = {tuple(np.round(x.get_facecolor()[0][:3], 3).tolist()) for x in bars}
    assert colours <= {tuple(np.round(to_rgba(camera_color(c))[:3], 3).tolist()) for c in range(nc)}


def test_assignment_bars_span_the_assigned_time(fleet):
    """In the fleet's first 40 steps every camera keeps one robot: one light bar per camera over the whole run."""
    ax = axes()
    artists: list[Any] = list(assignment_figure(fleet, ax=ax))
    a, tau = fleet.arrays, fleet.fleet.tau
    light = [x for x in artists if x.get_alpha() == pytest.approx(0.3)]
    assert len(light) == fleet.fleet.n_cameras
    assert np.unique(a["assigned"], axis=0).shape[0] == 1
    for x in light:
        (path,) = x.get_paths()
        xs = path.vertices[:, 0]
        assert xs.min() == pytest.approx(0.0) and xs.max() == pytest.approx(a["t"][-1] + tau)


def test_uncertainty_panels_one_per_target(log):
    artists = uncertainty_panels(log)
    assert artists and all(isinstance(x, Artist) for x in artists)
    fig = artists[0].figure
    nc, nr = sizes(log)
    assert len(fig.axes) == nc + nr
    ratio = log.arrays["uncertainty"] / log.arrays["threshold"]
    for j, ax in enumerate(fig.axes):
        lines = ax.get_lines()
        assert any(np.allclose(line.get_ydata(), 1.0) for line in lines)  # the threshold
        assert any(np.allclose(line.get_ydata(), ratio[:, j]) for line in lines if np.size(line.get_ydata()) > 2)
        assert ax.get_title(loc="left").endswith(target_labels(log)[j])
    x0 = fig.axes[0].get_xlim()
    assert all(ax.get_xlim() == x0 for ax in fig.axes)  # shared t axis
    if nc + nr > 6:  # a grid, not one long column
        assert len({round(ax.get_position().x0, 3) for ax in fig.axes}) > 1


def test_uncertainty_panels_shade_the_steps_seen(fleet):
    artists = uncertainty_panels(fleet)
    fig = artists[0].figure
    nc = fleet.fleet.n_cameras
    seen = fleet.arrays["seen_robots"].any(axis=1)  # (K, N_r)
    for i in range(fleet.fleet.n_robots):
        shaded = len(fig.axes[nc + i].collections) > 0
        assert shaded == bool(seen[:, i].any())
    for c in range(nc):
        assert (len(fig.axes[c].collections) > 0) == bool(fleet.arrays["seen_landmarks"][:, c].any())


def test_uncertainty_panels_on_given_axes(two):
    nc, nr = sizes(two)
    fig = Figure()
    FigureCanvasAgg(fig)
    grid = fig.subplots(3, 4)
    uncertainty_panels(two, axes=grid)
    assert all(ax.get_lines() for ax in grid.ravel()[: nc + nr])
    with pytest.raises(ValueError, match="needs 12 axes"):
        uncertainty_panels(two, axes=grid.ravel()[:5])


@pytest.mark.slow  # a subprocess or figures: several seconds
def test_write_fleet_figures_writes_valid_pngs_and_leaves_no_figure_open(two, tmp_path):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    paths = write_fleet_figures(two, tmp_path / "out")
    assert [p.name for p in paths] == ["top_view.png", "assignment.png", "figure.png"]
    for p in paths:
        assert p.parent == tmp_path / "out" and p.is_file()
        with Image.open(p) as im:
            im.verify()
        with Image.open(p) as im:
            assert im.format == "PNG" and im.size[0] >= 800
            assert np.asarray(im.convert("L")).std() > 5  # something drawn
    assert plt.get_fignums() == before == []


def test_animate_fleet_writes_a_gif(fleet, tmp_path):
    out = animate_fleet(fleet, tmp_path / "fleet.gif", fps=10)
    assert out == tmp_path / "fleet.gif"
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert getattr(im, "n_frames", 1) == fleet.arrays["t"].size  # 40 steps: stride 1
        assert im.info["duration"] == 100
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
        im.seek(getattr(im, "n_frames", 1) - 1)
        assert not np.array_equal(first, np.asarray(im.convert("RGB")))


def test_animate_fleet_chooses_its_stride(two, tmp_path, monkeypatch):
    monkeypatch.setattr(plots, "MAX_FRAMES", 8)
    out = animate_fleet(two, tmp_path / "a.gif")
    with Image.open(out) as im:
        assert getattr(im, "n_frames", 1) == 8  # 60 steps, stride ceil(60 / 8) = 8: steps 0, 8, …, 56
    out = animate_fleet(two, tmp_path / "b.gif", stride=20)
    with Image.open(out) as im:
        assert getattr(im, "n_frames", 1) == 3


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"stride": 0}, "stride"), ({"stride": 1.5}, "stride"), ({"fps": 0}, "fps"), ({"fps": float("nan")}, "fps")],
)
def test_animate_fleet_rejects_bad_inputs(two, tmp_path, kwargs, field):
    with pytest.raises(InputError) as info:
        animate_fleet(two, tmp_path / "x.gif", **kwargs)
    assert info.value.field == field
    assert not (tmp_path / "x.gif").exists()


def test_animate_fleet_only_writes_gifs(two, tmp_path):
    with pytest.raises(InputError, match="gif"):
        animate_fleet(two, tmp_path / "x.mp4")


def test_camera_colours_distinct_and_stable():
    colours = [camera_color(c) for c in range(18)]
    assert len(set(colours)) == 18
    assert camera_color(18) == camera_color(0)
    assert to_rgba("#7f7f7f") not in {to_rgba(c) for c in colours}  # no grey: the robots are grey


def test_import_does_not_load_matplotlib():
    code = "import sys, vsmpc.fleet.plots; print('matplotlib' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert done.stdout.strip() == "False"
