"""The closed loop: determinism, corrections, uncertainties, noise replay, the paper's outcome."""

from __future__ import annotations

import numpy as np
import pytest

from vsmpc.controllers import MPCController
from vsmpc.errors import InputError
from vsmpc.models.sensor import in_view
from vsmpc.results import metrics
from vsmpc.scenario import paper_scenario
from vsmpc.simulation import draw_noise, load_noise, simulate
from vsmpc.solution import Status

TIMING = {"solve_time", "objective", "violation", "iterations", "solver_status"}


@pytest.fixture(scope="module")
def run22():
    return simulate(paper_scenario(), horizon=22, seed=0)


def test_same_seed_bit_identical(run22):
    again = simulate(paper_scenario(), horizon=22, seed=0)
    for key, value in run22.arrays.items():
        if key != "solve_time":
            assert np.array_equal(value, again.arrays[key]), key
    other = simulate(paper_scenario(), horizon=22, seed=1, steps=50)
    assert not np.array_equal(other["camera"], run22["camera"][:50])


def test_log_shapes_and_dtypes(run22):
    k, nr = 375, 2
    shapes = {
        "t": (k,),
        "camera": (k, 2),
        "camera_model": (k, 2),
        "landmark": (2,),
        "robots": (k, nr, 2),
        "robots_model": (k, nr, 2),
        "robots_desired": (k, nr, 2),
        "robots_nominal": (k, nr, 2),
        "u_camera": (k, 2),
        "uncertainty": (k, nr + 1),
        "uncertainty_predicted": (k, nr + 1),
        "threshold": (nr + 1,),
        "selected": (k,),
        "seen": (k, nr + 1),
        "solve_time": (k,),
        "solver_status": (k,),
    }
    for key, shape in shapes.items():
        assert run22[key].shape == shape, key
    assert run22["seen"].dtype == bool
    assert np.issubdtype(run22["selected"].dtype, np.integer)
    assert np.issubdtype(run22["solver_status"].dtype, np.integer)


def test_corrections_only_when_noisy_measurement_in_view(run22):
    s = paper_scenario()
    noise = draw_noise(0, 375, 2)
    m = np.array(s.landmark)
    fmin, fmax = np.array(s.sensor.fov_min), np.array(s.sensor.fov_max)
    s_c = run22["camera"] - m + s.sensor.sigma * noise.measurements[:, 0]
    s_r = run22["robots"] - run22["camera"][:, None] + s.sensor.sigma * noise.measurements[:, 1:]
    assert np.array_equal(run22["seen"][:, 0], in_view(s_c, fmin, fmax))
    assert np.array_equal(run22["seen"][:, 1:], in_view(s_r, fmin, fmax))
    seen0 = run22["seen"][:, 0]
    assert np.allclose(run22["camera_model"][seen0], s_c[seen0] + m, atol=1e-15)
    for i in range(2):
        seen = run22["seen"][:, i + 1]
        assert np.allclose(run22["robots_model"][seen, i], s_r[seen, i] + run22["camera_model"][seen], atol=1e-15)
    assert run22["seen"].any(axis=0).all()  # every target is corrected at some point


def test_uncertainty_resets_and_grows(run22):
    s = paper_scenario()
    p, seen = run22["uncertainty"], run22["seen"]
    sig2 = np.array([0.07, 0.09, 0.08]) ** 2
    assert np.all(p[seen] == s.sensor.sigma**2)
    grow = ~seen[1:]
    expected = p[:-1] + s.tau**2 * sig2
    assert np.allclose(p[1:][grow], expected[grow], rtol=1e-13, atol=0)
    assert np.all(p >= s.sensor.sigma**2)


def test_velocities_within_bounds(run22):
    assert np.all(np.abs(run22["u_camera"]) <= 2.0)


def test_noise_file_replay_equals_seeded_run(tmp_path):
    noise = draw_noise(7, 60, 2)
    path = tmp_path / "noise.npz"
    np.savez(path, camera=noise.camera, robots=noise.robots, measurements=noise.measurements)
    a = simulate(paper_scenario(), seed=7, steps=60)
    b = simulate(paper_scenario(), steps=60, noise=load_noise(path, 60, 2))
    for key in a.arrays:
        if key != "solve_time":
            assert np.array_equal(a[key], b[key]), key


@pytest.mark.parametrize(
    ("arrays", "fragment"),
    [
        ({"camera": np.zeros((60, 2)), "robots": np.zeros((60, 2, 2))}, "measurements"),
        ({"camera": np.zeros((59, 2)), "robots": np.zeros((60, 2, 2)), "measurements": np.zeros((60, 3, 2))}, "camera"),
        (
            {
                "camera": np.zeros((60, 2), dtype=int),
                "robots": np.zeros((60, 2, 2)),
                "measurements": np.zeros((60, 3, 2)),
            },
            "float",
        ),
    ],
)
def test_bad_noise_files(tmp_path, arrays, fragment):
    path = tmp_path / "noise.npz"
    np.savez(path, **arrays)
    with pytest.raises(InputError, match=fragment):
        load_noise(path, 60, 2)
    path.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="cannot read"):
        load_noise(path, 60, 2)


def test_paper_outcome_n22_succeeds_and_is_strict(run22):
    m = metrics(run22)
    assert m["success"] and m["strict"]
    assert max(m["max_uncertainty_ratio"]) <= 1.0
    assert min(m["visits"]) >= 5


def test_paper_outcome_n1_is_not_strict():
    m = metrics(simulate(paper_scenario(), horizon=1, seed=0))
    assert not m["strict"]
    assert max(m["max_uncertainty_ratio"]) > 1.0


def test_faulty_backend_never_stops_the_run():
    from helpers import FaultyBackend
    from vsmpc.backends.qp import QPBackend

    s = paper_scenario()
    ctrl = MPCController(s, 22)
    # raise on every 7th call, NaN on every 5th (raising wins on calls 35 and 70)
    ctrl.backend = FaultyBackend(
        QPBackend(ctrl.problem), lambda c: "raise" if c % 7 == 0 else "nan" if c % 5 == 0 else None
    )
    log = simulate(s, steps=70, controller=ctrl)
    status = log["solver_status"]
    faults = np.count_nonzero(status & Status.FALLBACK)
    assert faults == 10 + 14 - 2  # calls 5,10,..,70 and 7,14,..,70 (35 and 70 counted once)
    assert np.all(np.isfinite(log["u_camera"])) and np.all(np.abs(log["u_camera"]) <= 2.0)


@pytest.mark.slow
def test_cobyla_short_run_completes_within_cap():
    s = paper_scenario()
    log = simulate(s, horizon=22, solver="cobyla", seed=0, steps=100)
    st = log["solve_time"]
    cap = s.solver.cobyla_max_time
    status = log["solver_status"]
    overrun = (status & Status.OVERRUN) != 0
    assert np.array_equal(overrun, st > 1.1 * cap)  # every overrun is recorded
    assert np.all(np.abs(log["u_camera"]) <= 2.0)
    # NLopt may report a failure (roundoff-limited) on a few steps, depending on the wall-clock cap:
    # each such step falls back, and they stay rare (times themselves are measured in benchmarks/)
    failed = (status & Status.FAILED) != 0
    assert np.array_equal(failed, (status & Status.FALLBACK) != 0)
    assert failed.sum() <= 5


def test_cobyla_without_time_cap_is_deterministic():
    s = paper_scenario()
    s = s.with_(solver=s.solver.__class__(cobyla_max_time=0.0, cobyla_max_eval=60))
    a = simulate(s, horizon=5, solver="cobyla", seed=2, steps=25)
    b = simulate(s, horizon=5, solver="cobyla", seed=2, steps=25)
    for key in a.arrays:
        if key != "solve_time":
            assert np.array_equal(a[key], b[key]), key
    assert not np.any(a["solver_status"] & Status.TIME_CAP)


def test_cobyla_hang_is_killed_and_the_run_goes_on():
    """NLopt's COBYLA can loop for ever (issue #370): the watchdog kills the call, the step falls back."""
    from helpers import serve_hanging
    from vsmpc.backends.cobyla import CobylaBackend, CobylaSettings

    s = paper_scenario()
    s = s.with_(solver=s.solver.__class__(cobyla_watchdog=0.5))
    ctrl = MPCController(s, 5, "cobyla")
    settings = CobylaSettings.from_solver_settings(s.solver)
    ctrl.backend = CobylaBackend(ctrl.problem, settings, serve_target=serve_hanging)
    log = simulate(s, horizon=5, seed=0, steps=9, controller=ctrl)
    status = log["solver_status"]
    hung = np.arange(9) % 3 == 2
    assert np.all((status[hung] & Status.FALLBACK) != 0) and np.all((status[hung] & Status.FAILED) != 0)
    assert not np.any(status[~hung] & Status.FAILED)
    assert ctrl.backend.hangs == 3
    assert np.all(np.abs(log["u_camera"]) <= 2.0)
