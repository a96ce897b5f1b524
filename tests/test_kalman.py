"""The ``kalman`` estimator: an independent dense recursion, a Monte Carlo covariance, NEES consistency.

With a field of view so wide that every target is in view every step, the measurement model is
fixed and linear, so the filter must equal a textbook Kalman filter written independently over
the stacked state of both axes, and its covariance must be the covariance of its errors over
many runs. In the paper's scenario the mean NEES over 50 runs must lie in its 95 % band for every
target (the must-hold of the issue); the paper's estimator is overconfident for the robots.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import vsmpc
from helpers import paper_copies
from vsmpc import consistency
from vsmpc.errors import InputError
from vsmpc.estimators import KalmanEstimator
from vsmpc.estimators.kalman import measurement_matrix
from vsmpc.messages import Command
from vsmpc.models import camera_model, robot_model
from vsmpc.noise import draw_noise
from vsmpc.scenario import Scenario
from vsmpc.world import World


def _wide(n_robots: int = 3) -> Scenario:
    """Copies of the paper's robots, every target always in view (field of view ±50 m)."""
    s = paper_copies(n_robots)
    return s.with_(sensor=dataclasses.replace(s.sensor, fov_min=(-50.0, -50.0), fov_max=(50.0, 50.0)))


def _parts(s: Scenario) -> tuple[World, KalmanEstimator]:
    world = World(s)
    return world, KalmanEstimator(s, world.camera_vehicle, world.robot_vehicles)


class DenseKalman:
    """A textbook Kalman filter on z = (c_x, c_y, r_1x, r_1y, …): Kronecker-expanded matrices,
    explicit inverse, the short covariance update P ← (I − K H) P."""

    def __init__(self, s: Scenario) -> None:
        n = s.n_robots + 1
        sig = np.array([s.camera.sigma, *(r.sigma for r in s.robots)])
        eye2 = np.eye(2)
        self.q = np.kron(np.diag(s.tau**2 * sig**2), eye2)
        self.tau, self.r2 = s.tau, s.sensor.sigma**2
        self.m = np.array(s.landmark)
        self.z = np.concatenate([s.camera.position, *(r.position for r in s.robots)]).astype(float)
        self.p = s.sensor.sigma**2 * np.eye(2 * n)
        h = np.zeros((n, n))  # measurement j: landmark c − m, robot r_i − c
        h[0, 0] = 1.0
        for i in range(1, n):
            h[i, i], h[i, 0] = 1.0, -1.0
        self.h = np.kron(h, eye2)
        self.offset = np.concatenate([-self.m, np.zeros(2 * (n - 1))])

    def correct(self, values: np.ndarray) -> None:
        y = values.reshape(-1)
        s = self.h @ self.p @ self.h.T + self.r2 * np.eye(y.size)
        k = self.p @ self.h.T @ np.linalg.inv(s)
        self.z = self.z + k @ (y - (self.h @ self.z + self.offset))
        self.p = (np.eye(self.z.size) - k @ self.h) @ self.p

    def propagate(self, u: np.ndarray) -> None:
        self.z = self.z + self.tau * u.reshape(-1)
        self.p = self.p + self.q


def test_measurement_matrix_rows():
    h = measurement_matrix(4, np.array([True, False, True, True]))
    assert np.array_equal(h, [[1, 0, 0, 0], [-1, 0, 1, 0], [-1, 0, 0, 1]])


def test_filter_equals_an_independent_dense_recursion():
    s = _wide(3)
    world, kf = _parts(s)
    dense = DenseKalman(s)
    steps, n = 60, s.n_robots + 1
    world.reset(draw_noise(5, steps, s.n_robots))
    kf.reset()
    rng = np.random.default_rng(1)
    for k in range(steps):
        meas = world.measure(k)
        assert meas.seen.all()
        kf.correct(meas)
        dense.correct(meas.values)
        mean = np.concatenate([kf.camera_model, kf.robots_model.ravel()])
        assert np.max(np.abs(mean - dense.z)) <= 1e-12
        per_axis = dense.p[0::2, 0::2]  # x block; the y block is the same and the x–y block zero
        assert np.max(np.abs(kf.P - per_axis)) <= 1e-12 * np.max(np.abs(per_axis))
        assert np.max(np.abs(dense.p[1::2, 1::2] - per_axis)) <= 1e-15
        assert np.max(np.abs(dense.p[0::2, 1::2])) <= 1e-15
        u = rng.uniform(-0.5, 0.5, (n, 2))
        world.apply(Command(k, 0, u[0], u[1:], u[0]))
        kf.propagate(u[0], u[1:])
        dense.propagate(u)


@pytest.mark.slow  # (7 s here: make test-slow, in CI)
def test_covariance_is_the_covariance_of_the_errors_over_2000_runs():
    """2000 runs of 30 steps, both axes pooled (4000 samples per entry): every entry of the
    empirical error covariance within 0.1·sqrt(P_ii P_jj) of P (about 4.5 standard errors)."""
    s = _wide(2)
    world, kf = _parts(s)
    runs, steps = 2000, 30
    errors = np.empty((runs, s.n_robots + 1, 2))
    zero_c, zero_r = np.zeros(2), np.zeros((s.n_robots, 2))
    for run in range(runs):
        world.reset(draw_noise(10_000 + run, steps, s.n_robots))
        kf.reset()
        for k in range(steps):
            kf.correct(world.measure(k))
            if k < steps - 1:
                world.apply(Command(k, 0, zero_c, zero_r, zero_c))
                kf.propagate(zero_c, zero_r)
        errors[run, 0] = world.camera - kf.camera_model
        errors[run, 1:] = world.robots - kf.robots_model
    samples = errors.transpose(0, 2, 1).reshape(-1, s.n_robots + 1)  # (runs·2, n): both axes pooled
    empirical = samples.T @ samples / samples.shape[0]  # the errors have mean zero
    scale = np.sqrt(np.outer(np.diag(kf.P), np.diag(kf.P)))
    assert np.all(np.abs(empirical - kf.P) <= 0.1 * scale)
    assert np.all(np.abs(samples.mean(axis=0)) <= 4.0 * np.sqrt(np.diag(kf.P) / samples.shape[0]))


def test_kalman_nees_is_inside_its_band_over_50_paper_runs_and_the_paper_estimator_is_not():
    s = vsmpc.paper_scenario()
    per = {
        est: [consistency.nees(vsmpc.simulate(s, seed=seed, estimator=est).arrays) for seed in range(50)]
        for est in ("kalman", "paper")
    }
    lo, hi = consistency.band(50)
    kalman = consistency.of_runs({}, per["kalman"]).series.mean(axis=0)
    paper = consistency.of_runs({}, per["paper"]).series.mean(axis=0)
    assert np.all((kalman >= lo) & (kalman <= hi)), kalman  # measured: 2.02, 1.93, 2.08 in [1.48, 2.59]
    assert paper[0] <= hi and np.all(paper[1:] > hi), paper  # robots overconfident: measured 5.4, 5.2


def test_band_is_the_chi_square_band_of_a_mean():
    lo, hi = consistency.band(1)
    assert lo == pytest.approx(0.0506356, rel=1e-5) and hi == pytest.approx(7.377759, rel=1e-6)
    lo, hi = consistency.band(50)
    assert lo < 2.0 < hi and hi - lo < 1.2


def test_nees_of_a_known_error():
    arrays = {
        "camera": np.array([[1.0, 0.0]]),
        "camera_model": np.zeros((1, 2)),
        "robots": np.array([[[0.0, 2.0]]]),
        "robots_model": np.zeros((1, 1, 2)),
        "covariance": np.array([[[[2.0, 0.0], [0.0, 2.0]], [[1.0, 0.5], [0.5, 1.0]]]]),
    }
    eps = consistency.nees(arrays)
    assert eps[0, 0] == pytest.approx(0.5) and eps[0, 1] == pytest.approx(4.0 / 0.75)


def test_paper_estimator_logs_p_times_identity_and_kalman_its_marginals():
    s = vsmpc.paper_scenario()
    log = vsmpc.simulate(s, steps=50)
    cov = log["covariance"]
    assert np.array_equal(cov[..., 0, 0], log["uncertainty"]) and np.array_equal(cov[..., 1, 1], log["uncertainty"])
    assert np.all(cov[..., 0, 1] == 0)
    klog = vsmpc.simulate(s, steps=50, estimator="kalman")
    assert np.array_equal(klog["covariance"][:, 0, 0, 0], klog["uncertainty"][:, 0])  # landmark: c's variance
    assert np.all(klog["covariance"][..., 0, 0] > 0)
    # a robot's visibility variance (relative to the camera) is not its absolute one
    assert not np.allclose(klog["covariance"][:, 1:, 0, 0], klog["uncertainty"][:, 1:])


def test_kalman_thresholds_keep_the_meaning_of_23():
    s = vsmpc.paper_scenario()
    kf = _parts(s)[1]
    d2 = s.tolerance.delta_minus**2
    assert kf.thresholds[1:] == pytest.approx(s.sensor.sigma**2 + d2 / 9)  # |δ⁻| at 3σ of r_i − c
    paper = vsmpc.estimators.PaperEstimator(s, camera_model(s), robot_model(s))
    assert kf.thresholds[0] == pytest.approx(paper.thresholds[0]) and np.array_equal(kf.n_min, paper.n_min)


# ---------------------------------------------------------------------------- scenario and command line
def test_estimator_kind_from_a_scenario_file(tmp_path):
    from vsmpc.scenario_file import load, to_dict

    text = (
        (Path(__file__).parents[1] / "scenarios" / "paper.toml")
        .read_text()
        .replace('kind = "paper"', 'kind = "kalman"')
    )
    (tmp_path / "k.toml").write_text(text)
    s = load(tmp_path / "k.toml")
    assert s.estimator.kind == "kalman" and to_dict(s)["estimator"] == {"kind": "kalman"}
    loop = vsmpc.ClosedLoop(s, steps=5)
    assert loop.estimator.name == "kalman"
    assert vsmpc.ClosedLoop(s, steps=5, estimator="paper").estimator.name == "paper"  # an argument wins


def test_run_and_sweep_take_estimator_and_consistency_reads_the_sweep(tmp_path, capsys):
    from vsmpc.cli import main

    out = tmp_path / "run"
    assert main(["run", "--estimator", "kalman", "--steps", "30", "--out", str(out), "--no-figures", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["estimator"] == {"kind": "kalman"}
    assert np.load(out / "run.npz")["covariance"].shape == (30, 3, 2, 2)
    sweep = tmp_path / "sweep"
    assert (
        main(
            [
                "sweep",
                "--seeds",
                "0:4",
                "--steps",
                "60",
                "--estimator",
                "paper,kalman",
                "--workers",
                "1",
                "--quiet",
                "--out",
                str(sweep),
            ]
        )
        == 0
    )
    assert main(["consistency", str(sweep)]) == 0
    text = capsys.readouterr().out
    assert "estimator.kind=kalman" in text and "estimator.kind=paper" in text and "mean NEES" in text
    rows = (sweep / "consistency.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 3 and (sweep / "nees.png").stat().st_size > 10_000
    assert (
        main(
            [
                "sweep",
                "--seeds",
                "0:4",
                "--estimator",
                "paper",
                "--set",
                "estimator.kind=kalman",
                "--out",
                str(tmp_path / "both"),
            ]
        )
        == 2
    )
    assert main(["consistency", str(tmp_path)]) == 2
    assert "SWEEP_DIR: not a sweep folder" in capsys.readouterr().err


# ---------------------------------------------------------------------------- the start covariance
def test_start_variance_is_read_written_back_and_checked(tmp_path):
    from vsmpc.scenario_file import dumps, load, to_dict
    from vsmpc.sweep.spec import apply_set

    assert "start_variance" not in to_dict(vsmpc.paper_scenario())["estimator"]  # unset: the files unchanged
    text = (Path(__file__).parents[1] / "scenarios" / "paper.toml").read_text()
    text = text.replace('kind = "paper"', 'kind = "kalman"\nstart_variance = 1e-10')
    (tmp_path / "k.toml").write_text(text)
    s = load(tmp_path / "k.toml")
    assert s.estimator.start_variance == 1e-10
    assert to_dict(s)["estimator"] == {"kind": "kalman", "start_variance": 1e-10}
    (tmp_path / "again.toml").write_text(dumps(s))
    assert load(tmp_path / "again.toml").estimator == s.estimator
    swept = apply_set(vsmpc.paper_scenario(), "estimator.start_variance", 2e-6)  # --set on a file without it
    assert swept.estimator.start_variance == 2e-6
    for bad in (-1e-6, 0.0, float("nan"), "big"):
        with pytest.raises(InputError, match=r"estimator\.start_variance"):
            apply_set(vsmpc.paper_scenario(), "estimator.start_variance", bad)
    with pytest.raises(InputError, match=r"estimator\.start_variance"):
        vsmpc.scenario.validate(s.with_(estimator=dataclasses.replace(s.estimator, start_variance=float("inf"))))


def test_start_variance_is_the_filter_s_p_t0_in_python_and_compiled():
    s = vsmpc.load("crowd")
    s = s.with_(estimator=dataclasses.replace(s.estimator, kind="kalman", start_variance=3e-9))
    loop = vsmpc.ClosedLoop(s, steps=5, engine="python")
    assert np.array_equal(loop.estimator.P, 3e-9 * np.eye(s.n_robots + 1))
    default = vsmpc.ClosedLoop(vsmpc.load("crowd"), steps=5, estimator="kalman", engine="python")
    assert np.array_equal(default.estimator.P, vsmpc.load("crowd").sensor.sigma ** 2 * np.eye(s.n_robots + 1))
    a = vsmpc.simulate(s, seed=4, steps=150, engine="compiled")
    b = vsmpc.simulate(s, seed=4, steps=150, engine="python")
    assert not [k for k in b.arrays if k != "solve_time" and not np.array_equal(a[k], b[k])]
    c = vsmpc.simulate(s.with_(estimator=dataclasses.replace(s.estimator, start_variance=None)), seed=4, steps=150)
    assert not np.array_equal(a["covariance"], c["covariance"])  # the setting is used


def test_a_state_never_corrected_has_nees_2_with_the_exact_start_and_below_with_sigma_s():
    """Nothing in view (a field of view far off): the camera's error is a random walk from 0. With
    P(t_0) = σ_s² its NEES at step k is 2kq/(σ_s² + kq) on average (1.22 at k = 5 on the paper's
    numbers), with P(t_0) ≈ 0 it is 2: 2000 runs (sd of the mean 0.045)."""
    s = dataclasses.replace(vsmpc.paper_scenario().sensor, fov_min=(40.0, 40.0), fov_max=(50.0, 50.0))
    base = vsmpc.paper_scenario().with_(
        sensor=s, estimator=dataclasses.replace(vsmpc.paper_scenario().estimator, kind="kalman")
    )
    steps, runs = 6, 2000
    means = {}
    for v in (None, 1e-12):
        sc = base.with_(estimator=dataclasses.replace(base.estimator, start_variance=v))
        world, kf = _parts(sc)
        eps = []
        zero_c, zero_r = np.zeros(2), np.zeros((sc.n_robots, 2))
        for run in range(runs):
            world.reset(draw_noise(20_000 + run, steps, sc.n_robots))
            kf.reset()
            for k in range(steps - 1):
                assert not kf.correct(world.measure(k)).any()
                world.apply(Command(k, 0, zero_c, zero_r, zero_c))
                kf.propagate(zero_c, zero_r)
            e = world.camera - kf.camera_model
            eps.append(float(e @ e) / kf.P[0, 0])
        means[v] = float(np.mean(eps))
    q = sc.tau**2 * sc.camera.sigma**2
    expected = 2 * 5 * q / (sc.sensor.sigma**2 + 5 * q)
    assert abs(means[None] - expected) < 0.2 and expected < 1.4, means
    assert abs(means[1e-12] - 2.0) < 0.2, means
