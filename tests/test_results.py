"""Run folders: metrics definitions, atomic writes, fault counts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vsmpc.controllers import MPCController
from vsmpc.results import metrics, read_run, visits, write_run
from vsmpc.scenario import paper_scenario
from vsmpc.simulation import simulate


def test_visits_counts_runs_of_consecutive_steps():
    seen = np.array([[1, 0], [1, 0], [0, 1], [1, 1], [0, 0], [1, 1]], dtype=bool)
    assert list(visits(seen)) == [3, 2]


def test_write_run_is_atomic_when_interrupted(tmp_path):
    log = simulate(paper_scenario(), steps=10)
    out = write_run(log, tmp_path / "run")
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def crash(folder):
        (folder / "half.png").write_bytes(b"\x89PNG half")
        raise KeyboardInterrupt  # killed while writing the figures

    with pytest.raises(KeyboardInterrupt):
        write_run(simulate(paper_scenario(), steps=12), out, force=True, also=crash)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the previous state, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary left behind
    assert read_run(out)["t"].shape == (10,)


def test_run_folder_permissions_follow_umask(tmp_path):
    out = write_run(simulate(paper_scenario(), steps=5), tmp_path / "run")
    assert out.stat().st_mode & 0o755 == 0o755


def test_summary_counts_faults_by_kind(tmp_path):
    from helpers import FaultyBackend
    from vsmpc.backends.qp import QPBackend

    s = paper_scenario()
    ctrl = MPCController(s, 22)
    kinds = {1: "raise", 2: "nan", 3: "failed", 4: "overrun"}  # in turn, on calls 1-4 of every 10
    ctrl.backend = FaultyBackend(QPBackend(ctrl.problem), lambda c: kinds.get(c % 10))
    log = simulate(s, steps=100, controller=ctrl)
    counts = metrics(log)["status_counts"]
    assert counts["FALLBACK"] == 30 and counts["FAILED"] == 30  # kinds 1, 2, 3 on 10 calls each
    assert counts["OVERRUN"] == 10 and counts["TIME_CAP"] == 10  # kept, not a fallback
    assert np.all(np.abs(log["u_camera"]) <= 2.0)
    out = write_run(log, tmp_path / "f")
    assert json.loads((out / "summary.json").read_text())["metrics"]["status_counts"]["FALLBACK"] == 30


# ----------------------------------------------------------------------------------------
# held: the truth-based verdict (docs/interpretation.md §9)


@pytest.fixture(scope="module")
def short_log():
    return simulate(paper_scenario(), steps=30)


def _zeroed(log):
    """``log`` with every real state and model at 0 (every error 0), arrays copied."""
    import dataclasses

    arrays = dict(log.arrays)
    for name in ("camera", "camera_model", "robots", "robots_model"):
        arrays[name] = np.zeros_like(log.arrays[name])
    return dataclasses.replace(log, arrays=arrays)


def test_held_fails_exactly_at_the_robot_whose_error_passes_delta_minus(short_log):
    from vsmpc.results import held_ratio, relative_errors

    d = abs(short_log.scenario.tolerance.delta_minus)
    log = _zeroed(short_log)
    assert metrics(log)["held"] and metrics(log)["held_ratio"] == [0.0, 0.0, 0.0]
    log.arrays["robots"][7, 1, 1] = 1.25 * d  # robot 2, y axis, one step
    m = metrics(log)
    assert m["held"] is False
    assert m["held_ratio"][:2] == [0.0, 0.0] and m["held_ratio"][2] == pytest.approx(1.25, rel=1e-12)
    assert m["held"] == all(r <= 1 for r in m["held_ratio"])
    # within |δ⁻| per axis is held, though the Euclidean norm passes it: the ∞-norm
    log.arrays["robots"][7, 1] = (0.9 * d, 0.9 * d)
    assert metrics(log)["held"] and metrics(log)["held_ratio"][2] == pytest.approx(0.9, rel=1e-12)
    # the robot's error is relative: a camera moved with the robot leaves it 0, and is the camera's error,
    # seen by the landmark and by the other robot
    log = _zeroed(short_log)
    log.arrays["robots"][3, 0] = (0.0, 1.5 * d)
    log.arrays["camera"][3] = (0.0, 1.5 * d)
    assert list(held_ratio(log)) == pytest.approx([1.5, 0.0, 1.5], rel=1e-12)
    assert not metrics(log)["held"]
    # a real run with one robot model moved by 1.1 |δ⁻| at one step: robot 1 alone fails
    import dataclasses

    before = metrics(short_log)["held_ratio"]
    arrays = {**short_log.arrays, "robots_model": short_log.arrays["robots_model"].copy()}
    e = relative_errors(short_log.arrays)[12, 1, 0]  # robot 1's x error at step 12
    arrays["robots_model"][12, 0, 0] -= 1.1 * d * (1.0 if e >= 0 else -1.0)  # |e| grows by 1.1 |δ⁻|
    m = metrics(dataclasses.replace(short_log, arrays=arrays))
    assert before[1] < 1 and m["held_ratio"][1] > 1.1 and not m["held"]
    assert m["held_ratio"][0] == before[0] and m["held_ratio"][2] == before[2]


def test_held_of_a_paper_run_agrees_with_its_arrays():
    from vsmpc.scenario import EstimatorSettings

    for kind in ("paper", "kalman"):
        s = paper_scenario().with_(estimator=EstimatorSettings(kind=kind))
        log = simulate(s, seed=3)
        a, d = log.arrays, abs(s.tolerance.delta_minus)
        worst = [0.0] * (s.n_robots + 1)
        for k in range(a["t"].size):
            c, cm = a["camera"][k], a["camera_model"][k]
            worst[0] = max(worst[0], *(abs(c[x] - cm[x]) for x in (0, 1)))
            for i in range(s.n_robots):
                e = [(a["robots"][k, i, x] - c[x]) - (a["robots_model"][k, i, x] - cm[x]) for x in (0, 1)]
                worst[i + 1] = max(worst[i + 1], abs(e[0]), abs(e[1]))
        m = metrics(log)
        assert m["held_ratio"] == pytest.approx([w / d for w in worst], rel=1e-12, abs=1e-15)
        assert m["held"] == all(w <= d for w in worst)
        assert 0.05 < min(m["held_ratio"]) and max(m["held_ratio"]) < 1  # errors of real size, within |δ⁻|


# ---------------------------------------------------------------- read_run: a run folder back as a RunLog
def test_read_run_gives_back_the_runlog_that_was_written(tmp_path):
    from vsmpc.runlog import RunLog

    log = simulate(paper_scenario(), steps=12, seed=3)
    out = write_run(log, tmp_path / "run", extra={"command": "test"})
    back = read_run(out)
    assert isinstance(back, RunLog)
    assert (back.scenario, back.horizon, back.solver, back.seed, back.controller) == (
        log.scenario,
        log.horizon,
        log.solver,
        3,
        log.controller,
    )
    assert back.wall_time == log.wall_time
    assert back.meta["command"] == "test"
    assert set(back.arrays) == set(log.arrays)
    assert all(np.array_equal(back[k], log[k], equal_nan=True) for k in log.arrays)
    assert "t" in back and "nothing" not in back
    assert metrics(back) == metrics(log)  # a folder's run is a log like any other


def test_read_run_of_no_run_folder_is_an_input_error(tmp_path):
    from vsmpc.errors import InputError

    with pytest.raises(InputError, match=r"RUN_DIR.*not a folder"):
        read_run(tmp_path / "absent")
    out = write_run(simulate(paper_scenario(), steps=5), tmp_path / "run")
    (out / "summary.json").write_text('{"scenario": {}, "horizon": 1}')
    with pytest.raises(InputError, match="simulation: missing required field"):  # the scenario's field, named
        read_run(out)
    (out / "summary.json").write_text("[]")
    with pytest.raises(InputError, match=r"RUN_DIR.*cannot read summary\.json: TypeError"):
        read_run(out)
