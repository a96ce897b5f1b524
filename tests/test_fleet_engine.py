"""The compiled fleet loop (vsmpc.fleet.engine) against the Python fleet loop: the same log, bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vsmpc.cli import main
from vsmpc.errors import InputError
from vsmpc.fleet.engine import CompiledFleet
from vsmpc.fleet.file import load
from vsmpc.fleet.loop import FleetLoop, replay_fleet
from vsmpc.fleet.scenario import ASSIGNMENTS
from vsmpc.sweep.spec import apply_set


def _differ(a, b) -> list[str]:
    """The arrays of two fleet logs that differ (solve_time apart: a clock)."""
    return [k for k in a if k != "solve_time" and not np.array_equal(a[k], b[k])]


def _pair(fleet, **kw):
    python = FleetLoop(fleet, engine="python", **kw).run()
    loop = FleetLoop(fleet, **kw)
    assert loop.engine == "compiled"
    return python, loop.run()


@pytest.mark.parametrize("name", ["two-uavs", "corridor", "fleet"])
@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_compiled_equals_python_bit_for_bit(name, assignment):
    a, b = _pair(load(name), seed=2, steps=200, assignment=assignment)
    assert not _differ(a.arrays, b.arrays)
    assert a.shares == b.shares and a.assignment == b.assignment


def _missing(name: str):
    """``name`` with every other robot's noise at 0.4 m/s and the search after one step: searches in every run."""
    f = load(name)
    for i in range(0, f.n_robots, 2):
        f = apply_set(f, f"robots.{i}.sigma", 0.4)
    return apply_set(f, "controller.search_after", 1)


@pytest.mark.parametrize("name", ["two-uavs", "fleet"])
@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_compiled_equals_python_through_the_searches(name, assignment):
    a, b = _pair(_missing(name), seed=1, steps=150, assignment=assignment)
    assert not _differ(a.arrays, b.arrays)
    assert b.arrays["search"].sum() > 20  # the searches ran


def test_compiled_equals_python_with_cameras_that_differ_and_without_the_search():
    f = apply_set(apply_set(load("fleet"), "cameras.1.sigma", 0.07), "cameras.2.velocity_max.0", 2.5)
    f = apply_set(f, "cameras.3.sensor.sigma", 0.008)  # each camera its sensor's σ_s
    assert f.sensors[3].sigma == 0.008 != f.sensors[0].sigma and f.cameras[1].sigma == 0.07
    for assignment in ("lookahead", "round-robin"):
        a, b = _pair(f, seed=5, steps=250, assignment=assignment)
        assert not _differ(a.arrays, b.arrays), assignment
    quiet = apply_set(_missing("two-uavs"), "controller.search", False)
    a, b = _pair(quiet, seed=5, steps=150)
    assert not _differ(a.arrays, b.arrays) and not b.arrays["search"].any()


def test_what_the_compiled_fleet_loop_does_not_run_runs_on_python():
    f = load("two-uavs")
    assert FleetLoop(f, steps=5, estimator="kalman").engine == "python"
    assert FleetLoop(f, steps=5, solver="qp").engine == "python"
    assert FleetLoop(f, steps=5, engine="python").engine == "python"
    with pytest.raises(InputError, match="does not run the estimator"):
        FleetLoop(f, steps=5, estimator="kalman", engine="compiled")
    with pytest.raises(InputError, match="unknown engine"):
        FleetLoop(f, steps=5, engine="fast")
    log = FleetLoop(f, seed=1, steps=80).run()
    replay = replay_fleet(log)  # a logged world: the Python loop
    assert not replay.differences()


def test_a_run_after_steps_by_hand_and_a_failed_compiled_run_are_the_python_run(monkeypatch):
    f = load("corridor")
    want = FleetLoop(f, seed=4, steps=120, engine="python").run().arrays
    loop = FleetLoop(f, seed=4, steps=120)
    for _ in range(7):
        loop.step()
    assert not _differ(want, loop.run().arrays)  # from step 7 the Python loop

    def fails(self, progress=None):
        self.loop._log["cameras"][:] = np.nan  # what a failed run leaves is rewritten by the Python run
        return False

    monkeypatch.setattr(CompiledFleet, "run", fails)
    assert not _differ(want, FleetLoop(f, seed=4, steps=120).run().arrays)


def test_progress_is_called_for_every_step_in_order():
    seen: list[int] = []
    FleetLoop(load("two-uavs"), steps=230).run(progress=seen.append)
    assert seen == list(range(230))


def test_sweep_engines_give_the_same_rows_and_compiled_is_refused_before_writing(tmp_path: Path, capsys):
    rows = {}
    for engine in ("python", "auto"):
        out = tmp_path / engine
        argv = ["sweep", "two-uavs", "--seeds", "0:3", "--steps", "60", "--workers", "1", "--quiet", "--out", str(out)]
        assert main([*argv, "--engine", engine]) == 0
        lines = (out / "results.jsonl").read_text().splitlines()
        rows[engine] = sorted(line.split('"timing"')[0] for line in lines)
    assert rows["python"] == rows["auto"]
    out = tmp_path / "refused"
    argv = ["sweep", "two-uavs", "--seeds", "0:2", "--steps", "20", "--estimator", "kalman", "--engine", "compiled"]
    assert main([*argv, "--out", str(out), "--quiet"]) == 2
    assert "does not run the estimator" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("assignment", ["lookahead", "round-robin"])
def test_compiled_equals_python_with_shares_of_different_sizes_and_short_runs(assignment):
    f = load("two-uavs")
    nine = f.with_(robots=f.base.robots[:9])  # shares of 4 and 5 robots
    a, b = _pair(nine, seed=3, steps=150, assignment=assignment)
    assert sorted(len(s) for s in b.shares) == [4, 5] and not _differ(a.arrays, b.arrays)
    fleet = load("fleet")
    four = fleet.with_(robots=fleet.base.robots[:4])  # one robot a camera
    a, b = _pair(four, seed=1, steps=150, assignment=assignment)
    assert all(len(s) == 1 for s in b.shares) and not _differ(a.arrays, b.arrays)
    for steps in (1, 2):
        a, b = _pair(f, seed=3, steps=steps, assignment=assignment)
        assert not _differ(a.arrays, b.arrays)


def test_the_compiled_held_ratios_are_numpy_s():
    from vsmpc.compiled import least_relative

    rng = np.random.default_rng(3)
    cam, rob = rng.normal(size=(50, 3, 2)), rng.normal(size=(50, 7, 2))
    rob[10, 4, 1] = np.nan
    out = np.empty(7)
    least_relative(cam, rob, out)
    want = np.abs(rob[:, None, :, :] - cam[:, :, None, :]).max(axis=-1).min(axis=1).max(axis=0)
    assert np.array_equal(out, want, equal_nan=True) and np.isnan(out[4]) and np.isfinite(out[:4]).all()


def test_a_log_without_copies_is_the_log_and_shares_the_loop_s_arrays():
    """``log(copy=False)`` (what a sweep's metrics read): the same arrays as ``log()``, views of the loop's own;
    the forced predictions the compiled loop keeps give the prediction a step computes whole (the same run)."""
    loop = FleetLoop(load("fleet"), seed=2, steps=60)
    copied = loop.run()
    views = loop.log(copy=False)
    assert copied.arrays.keys() == views.arrays.keys()
    for name, a in copied.arrays.items():
        assert np.array_equal(a, views.arrays[name]), name
    assert np.shares_memory(views.arrays["cameras"], loop._log["cameras"])
    assert not np.shares_memory(copied.arrays["cameras"], loop._log["cameras"])
    assert loop._compiled is not None and loop._compiled._forced.shape[0] == 60
    python = FleetLoop(load("fleet"), seed=2, steps=60, engine="python").run()
    for name in ("cameras", "u_cameras", "violation", "assigned"):
        assert np.array_equal(copied.arrays[name], python.arrays[name]), name
