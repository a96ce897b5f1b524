"""The vehicle and sensor models beyond the paper (docs/interpretation.md §13).

From the logs: every bound holds at every step (accelerations, velocities, wheel speeds, turn
rates, climb rate, altitude range) and the dynamics integrate exactly (finite differences against
the run's own noise draws). The pinhole camera at a fixed altitude is the paper's sensor bit for
bit; the dense QP of the new models is held to an independent formulation (in the commands, not
the states) solved by Clarabel; the joint Kalman filter to the per-axis one where they must agree.
"""

from __future__ import annotations

import dataclasses

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp

import vsmpc
from vsmpc import dynamics
from vsmpc.backends import default_solver, make_backend
from vsmpc.cli import main
from vsmpc.errors import InputError
from vsmpc.estimators.kalman import KalmanEstimator
from vsmpc.estimators.kalman_joint import JointKalmanEstimator
from vsmpc.horizon import report
from vsmpc.messages import Measurement
from vsmpc.models import camera_model, robot_model
from vsmpc.models.camera.double_integrator import steps_to_cross
from vsmpc.models.sensor.pinhole import CLIMB, Pinhole
from vsmpc.noise import draw_noise
from vsmpc.problem import MPCProblem
from vsmpc.scenario import Tolerance
from vsmpc.scenario_file import from_dict, to_dict
from vsmpc.uncertainty import sigmas

TAU = 0.04
STEPS = 150


@pytest.fixture(scope="module")
def runs():
    """One run of each example scenario (qp, the solver they need), seed 4."""
    return {
        name: vsmpc.simulate(vsmpc.load(name), solver="qp", seed=4, steps=STEPS)
        for name in ("agile-uav", "unicycles", "altitude")
    }


# ------------------------------------------------------------------ scenario keys


@pytest.mark.parametrize("name", ["agile-uav", "unicycles", "altitude"])
def test_example_scenarios_round_trip_through_their_tables(name):
    s = vsmpc.load(name)
    assert from_dict(to_dict(s), name=name) == s


def test_the_paper_scenario_has_no_model_keys():
    """Sweep folders compare scenario tables: the paper's must stay what it was before the models."""
    d = to_dict(vsmpc.paper_scenario())
    assert "model" not in d["camera"] and "model" not in d["sensor"] and all("model" not in r for r in d["robots"])


def test_pinhole_at_a_fixed_altitude_is_the_paper_sensor_bit_for_bit():
    s = vsmpc.paper_scenario()
    pin = s.with_(sensor=Pinhole(altitude=1.0, focal_length=500.0, image_size=(80.0, 80.0), pixel_sigma=2.5).sensor())
    assert (pin.sensor.fov_min, pin.sensor.fov_max, pin.sensor.sigma) == (
        s.sensor.fov_min,
        s.sensor.fov_max,
        s.sensor.sigma,
    )
    for n in (1, 22):
        for seed in (0, 1):
            a = vsmpc.simulate(s, horizon=n, seed=seed, solver="qp")
            b = vsmpc.simulate(pin, horizon=n, seed=seed, solver="qp")
            for key, value in a.arrays.items():
                if key != "solve_time":
                    assert np.array_equal(value, b[key]), (n, seed, key)


# ------------------------------------------------------------------ double integrator


def test_double_integrator_log_holds_its_bounds_and_integrates_exactly(runs):
    log, s = runs["agile-uav"], vsmpc.load("agile-uav")
    di = s.camera.settings
    a, v, u, c = log["camera_acceleration"], log["camera_velocity"], log["u_camera"], log["camera"]
    assert np.all(a >= np.array(di.acceleration_min) - 1e-12) and np.all(a <= np.array(di.acceleration_max) + 1e-12)
    assert np.all(v >= np.array(s.camera.velocity_min)) and np.all(v <= np.array(s.camera.velocity_max))
    assert np.array_equal(v[0], di.velocity)
    assert np.allclose(v[1:], v[:-1] + TAU * a[:-1], atol=1e-12, rtol=0)  # v ← v + τ a
    assert np.allclose(u, v + 0.5 * TAU * a, atol=1e-12, rtol=0)  # the velocity over the step
    noise = draw_noise(4, STEPS, s.n_robots)
    assert np.allclose(c[1:] - c[:-1], TAU * (u[:-1] + s.camera.sigma * noise.camera[:-1]), atol=1e-12, rtol=0)
    assert np.abs(a).max() > 0.99 * 8.0  # it does use its acceleration bounds
    assert int(np.sum(log["solver_status"] & int(vsmpc.runlog.Status.FAILED))) == 0


def test_double_integrator_prediction_is_the_model_stepped():
    s = vsmpc.load("agile-uav")
    cam = camera_model(s)
    a = np.random.default_rng(1).uniform(-8, 8, (25, 2)) * 0.1
    v0 = np.array([0.5, -1.0])
    path = cam.positions(cam.start, a, {"camera_velocity": v0})
    x, v = cam.start.copy(), v0.copy()
    for k in range(25):
        x = x + TAU * v + 0.5 * TAU**2 * a[k]
        v = v + TAU * a[k]
        assert np.allclose(path[k], x, atol=1e-12)


def test_horizon_of_the_double_integrator_is_the_least_crossing_time():
    s = vsmpc.load("agile-uav")
    r = report(s)
    n = r.n_auto
    # by hand: accelerate at 8 m/s² to 2 m/s (0.25 s, 0.25 m), then cruise
    t = 0.25 + (r.d_max - 0.25) / 2.0
    assert abs(n * TAU - t) <= TAU
    assert steps_to_cross(r.d_max, TAU, 2.0, 8.0) == n
    # the rigid limit: the hold makes the first step cover τ u/2, then τ u a step, so (27)'s N or one more
    rigid = steps_to_cross(r.d_max, TAU, 2.0, 1e6)
    assert rigid == 1 + int(np.ceil((r.d_max - TAU) / (2.0 * TAU))) == report(vsmpc.paper_scenario()).n_auto + 1
    x, vv = 0.0, 0.0  # n − 1 steps of the same profile fall short
    for _ in range(n - 1):
        acc = min(8.0, (2.0 - vv) / TAU)
        x, vv = x + TAU * vv + 0.5 * TAU**2 * acc, vv + TAU * acc
    assert x < r.d_max


# ------------------------------------------------------------------ unicycles


def test_unicycle_log_holds_its_bounds_and_integrates_exactly(runs):
    log, s = runs["unicycles"], vsmpc.load("unicycles")
    uni = [r.settings for r in s.robots]
    u, th, p = log["robots_input"], log["robots_heading"], log["robots"]
    assert np.all(np.abs(u[..., 0]) <= np.array([x.speed_max for x in uni]) + 1e-12)
    assert np.all(np.abs(u[..., 1]) <= np.array([x.turn_rate_max for x in uni]) + 1e-12)
    noise = draw_noise(4, STEPS, s.n_robots).robots
    sig_v = np.array([r.sigma for r in s.robots])
    sig_w = np.array([x.sigma_turn for x in uni])
    ell = np.array([x.offset for x in uni])
    v = u[..., 0] + sig_v * noise[..., 0]
    w = u[..., 1] + sig_w * noise[..., 1]
    assert np.allclose(th[1:], th[:-1] + TAU * w[:-1], atol=1e-12, rtol=0)
    step = np.stack([np.cos(th) * v - np.sin(th) * ell * w, np.sin(th) * v + np.cos(th) * ell * w], axis=-1)
    assert np.allclose(p[1:], p[:-1] + TAU * step[:-1], atol=1e-12, rtol=0)
    assert np.ptp(th) > 3.0  # they drive round their circles


def test_unicycles_without_saturation_move_as_the_paper_robots():
    """Feedback linearisation of the reference point makes the unsaturated law (8) exact."""
    s = vsmpc.load("unicycles")
    uni = robot_model(s)
    pts = robot_model(s.with_(robots=tuple(dataclasses.replace(r, model="point", settings=None) for r in s.robots)))
    desired = pts.start + 0.01
    state = uni.start_state()
    u = uni.control(desired, pts.start, state)
    assert np.allclose(
        uni.step(pts.start, u, state=state), pts.step(pts.start, pts.control(desired, pts.start, {})), atol=1e-14
    )


def test_unicycle_noise_bound_of_the_paper_estimator():
    s = vsmpc.load("unicycles")
    sig = sigmas(s)
    for i, r in enumerate(s.robots):
        assert sig[i + 1] == max(r.sigma, r.settings.offset * r.settings.sigma_turn)


def _measurements(rng, n_targets, seen_p=0.4):
    seen = rng.random(n_targets) < seen_p
    return Measurement(
        rng.normal(0, 0.05, (n_targets, 2)), seen, None, {"robots_heading": rng.uniform(-3, 3, n_targets - 1)}
    )


def test_joint_kalman_equals_the_per_axis_filter_when_the_noise_is_isotropic():
    """With σ_v = ℓ σ_ω the linearised noise is isotropic: both axes decouple and the joint filter's
    covariance must be the per-axis filter's, block for block, whatever the headings."""
    s = vsmpc.load("unicycles")
    robots = tuple(
        dataclasses.replace(r, settings=dataclasses.replace(r.settings, sigma_turn=r.sigma / r.settings.offset))
        for r in s.robots
    )
    s = s.with_(robots=robots)
    cam, rob = camera_model(s), robot_model(s)
    joint = JointKalmanEstimator(s, cam, rob)
    points = s.with_(robots=tuple(dataclasses.replace(r, model="point", settings=None) for r in s.robots))
    plain = KalmanEstimator(points, camera_model(points), robot_model(points))
    rng = np.random.default_rng(0)
    for _ in range(40):
        m = _measurements(rng, s.n_robots + 1)
        joint.correct(m)
        plain.correct(Measurement(m.values, m.seen))
        assert np.allclose(joint.covariance, plain.covariance, atol=1e-15, rtol=1e-10)
        assert np.allclose(joint.uncertainty, plain.uncertainty, atol=1e-15, rtol=1e-10)
        assert np.allclose(joint.predict(22), plain.predict(22), atol=1e-15, rtol=1e-10)
        zero = np.zeros((s.n_robots, 2))
        joint.propagate(np.zeros(2), zero)
        plain.propagate(np.zeros(2), zero)


def test_joint_kalman_uses_the_anisotropic_linearised_noise():
    s = vsmpc.load("unicycles")  # σ_v = 0.09, ℓ σ_ω = 0.05: the noise is larger along the heading
    est = JointKalmanEstimator(s, camera_model(s), robot_model(s))
    est.known = {"robots_heading": np.array([0.0, np.pi / 2])}
    before = est.P.copy()
    est.propagate(np.zeros(2), np.zeros((2, 2)))
    n = s.n_robots + 1
    grow = np.diag(est.P - before)
    r0, r1 = s.robots
    assert np.isclose(grow[1], TAU**2 * r0.sigma**2) and np.isclose(grow[n + 1], TAU**2 * (0.05 * 1.0) ** 2)
    assert np.isclose(grow[2], TAU**2 * (0.05 * 1.0) ** 2) and np.isclose(grow[n + 2], TAU**2 * r1.sigma**2)
    # consistent in closed loop: mean NEES over steps near 2 (χ² with 2 degrees of freedom)
    nees = []
    for seed in range(6):
        log = vsmpc.simulate(s, seed=seed, estimator="kalman", steps=200)
        err = log["robots"] - log["robots_model"]
        cov = log["covariance"][:, 1:]
        nees.append(np.einsum("kia,kiab,kib->ki", err, np.linalg.inv(cov), err).mean())
    assert 1.5 < float(np.mean(nees)) < 2.7, nees


# ------------------------------------------------------------------ altitude


def test_altitude_log_holds_its_bounds_and_integrates_exactly(runs):
    log, s = runs["altitude"], vsmpc.load("altitude")
    pin = s.sensor.settings
    h, w = log["altitude"], log["climb_rate"]
    assert h[0] == pin.altitude and np.all(h >= pin.altitude_min) and np.all(h <= pin.altitude_max)
    assert np.all(np.abs(w) <= pin.climb_rate + 1e-12)
    assert np.allclose(h[1:], np.clip(h[:-1] + TAU * w[:-1], pin.altitude_min, pin.altitude_max), atol=1e-12)
    assert h.max() > pin.altitude_min + 0.2  # it does climb
    # in view means within the field of view of that step's altitude, and only then
    noise = draw_noise(4, STEPS, s.n_robots).measurements
    sigma = h * pin.pixel_sigma / pin.focal_length
    rel = np.concatenate([(log["camera"] - np.array(s.landmark))[:, None], log["robots"] - log["camera"][:, None]], 1)
    values = rel + sigma[:, None, None] * noise
    half = (h * 40.0 / 500.0)[:, None, None]
    assert np.array_equal(log["seen"], np.all(np.abs(values) <= half, axis=-1))
    # a sighting resets p_j to σ_s(h)² of that step (the paper's estimator)
    k, j = np.nonzero(log["seen"])
    assert np.allclose(log["uncertainty"][k, j], sigma[k] ** 2, rtol=1e-12)


# ------------------------------------------------------------------ the dense QP against Clarabel


def _clarabel_in_commands(problem: MPCProblem, data):
    """The soft problem in the commands (accelerations, climb rates), solved by Clarabel: its plan u
    and climb rates. An independent formulation of the dense QP (which works in the states)."""
    n, tau, p = problem.horizon, problem.tau, problem
    tri = np.tril(np.ones((n, n)))
    velocity = data.state.get("camera_velocity")
    double = velocity is not None
    if double:
        d = np.arange(n)[:, None] - np.arange(n)[None, :]
        L = np.where(d >= 0, tau**2 * (d + 0.5), 0.0)
    else:
        L = tau * tri
    alt = p.parts[-1] if p.parts and p.parts[-1].qp_variables else None  # a chosen altitude's part
    na = 3 if alt is not None else 2
    nv = na * n + 4 * n
    P = np.zeros((nv, nv))
    q = np.zeros(nv)
    rows, rhs = [], []

    def var(block):
        return slice(block * n, (block + 1) * n)

    for a in (0, 1):
        free = np.full(n, data.camera_model[a]) + (tau * velocity[a] * np.arange(1, n + 1) if double else 0.0)
        P[var(a), var(a)] = p.hessian * L.T @ L
        q[var(a)] = L.T @ (p.hessian * free + data.linear[:, a])
    q[na * n :] = p.weight
    h0 = float(data.state["altitude"]) if alt is not None else None
    if alt is not None:
        Lh = tau * tri
        P[var(2), var(2)] = 2 * alt.weight * Lh.T @ Lh
        q[var(2)] = 2 * alt.weight * Lh.T @ np.full(n, h0 - alt.minimum)

    def le(block_coeffs, bound):
        r = np.zeros((n, nv))
        for b, m in block_coeffs:
            r[:, var(b)] += m
        rows.append(r)
        rhs.append(bound)

    eye = np.eye(n)
    for a in (0, 1):
        le([(a, eye)], np.full(n, p.u_max[a]))
        le([(a, -eye)], np.full(n, -p.u_min[a]))
        if double:
            v0 = velocity[a]
            le([(a, tau * tri)], np.full(n, p.camera.velocity_max[a] - v0))
            le([(a, -tau * tri)], np.full(n, -(p.camera.velocity_min[a] - v0)))
        free = np.full(n, data.camera_model[a]) + (tau * velocity[a] * np.arange(1, n + 1) if double else 0.0)
        for slack, lo, hi in (
            (na + a, data.lower[data.selected][:, a], data.upper[data.selected][:, a]),
            (na + 2 + a, data.others_lower[:, a], data.others_upper[:, a]),
        ):
            k_a = 0.0 if alt is None else float(alt.k[a])
            wide = 0.0 if alt is None else k_a * (h0 - alt.nominal)
            coeff_lo = [(a, -L), (slack, -eye)] + ([(2, -k_a * tau * tri)] if alt is not None else [])
            coeff_hi = [(a, L), (slack, -eye)] + ([(2, -k_a * tau * tri)] if alt is not None else [])
            le(coeff_lo, -(lo - wide - free))
            le(coeff_hi, hi + wide - free)
            le([(slack, -eye)], np.zeros(n))
    if alt is not None:
        le([(2, eye)], np.full(n, alt.climb_rate))
        le([(2, -eye)], np.full(n, alt.climb_rate))
        le([(2, tau * tri)], np.full(n, alt.maximum - h0))
        le([(2, -tau * tri)], np.full(n, h0 - alt.minimum))
    A = np.vstack(rows)
    b = np.concatenate(rhs)
    finite = np.isfinite(b)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(
        sp.csc_matrix(P),
        q,
        sp.csc_matrix(A[finite]),
        b[finite],
        [clarabel.NonnegativeConeT(int(finite.sum()))],
        settings,
    )
    result = solver.solve()
    assert str(result.status) in ("Solved", "AlmostSolved")
    x = np.asarray(result.x)
    return np.stack([x[var(0)], x[var(1)]], 1), x[var(2)] if alt is not None else None


def _penalised(problem: MPCProblem, data, sol) -> float:
    """J + altitude cost + W (selected-box L1 violation + per-step worst violation of the others' box)."""
    c = problem.camera_positions(data.camera_model, sol.u, data.state)
    wide = problem.widening(data, sol.inputs)
    wide = np.zeros_like(c) if wide is None else wide
    j = float(np.sum((c - problem.landmark) ** 2) + np.sum((data.robots_pred - c[:, None]) ** 2))
    j += problem.parts_cost(data, sol.inputs)
    sel = data.selected
    viol = np.maximum(data.lower[sel] - wide - c, 0) + np.maximum(c - data.upper[sel] - wide, 0)
    oth = np.maximum(data.others_lower - wide - c, 0) + np.maximum(c - data.others_upper - wide, 0)
    return j + problem.weight * float(viol.sum() + oth.sum())


@pytest.mark.parametrize("name", ["agile-uav", "altitude"])
def test_dense_qp_reaches_the_optimum_of_an_independent_formulation(name):
    s = vsmpc.load(name)
    n = 12
    log = vsmpc.simulate(s, horizon=n, solver="qp", seed=2, steps=60)
    problem = MPCProblem(s, n)
    backend = make_backend("qp", problem)
    assert type(backend).__name__ == "DenseQPBackend"
    desired = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, 60 + n)
    checked = 0
    for k in range(0, 60, 3):
        for target in range(s.n_robots + 1):
            state = {name: log[name][k] for name in ("camera_velocity", "altitude") if name in log.arrays}
            data = problem.update(
                k, log["camera_model"][k], log["robots_model"][k], target, desired[k : k + n], state=state
            )
            sol = backend.solve(data)
            assert not sol.status & int(vsmpc.runlog.Status.FAILED)
            u_ref, climb_ref = _clarabel_in_commands(problem, data)
            ours = _penalised(problem, data, sol)
            ref = _penalised(
                problem, data, dataclasses.replace(sol, u=u_ref, inputs={} if climb_ref is None else {CLIMB: climb_ref})
            )
            assert ours <= ref + 1e-7 * max(1.0, abs(ref)), (k, target, ours, ref)  # never worse than Clarabel
            assert ours >= ref - 1e-6 * max(1.0, abs(ref)), (k, target, ours, ref)  # and Clarabel is exact too
            c = problem.camera_positions(data.camera_model, sol.u, data.state)
            c_ref = problem.camera_positions(data.camera_model, u_ref, data.state)
            assert np.abs(c - c_ref).max() < 1e-4  # strictly convex in c (and h): one path, to Clarabel's accuracy
            res = sol.residuals(problem, data)
            assert res.bound_violation <= 1e-9
            checked += 1
    assert checked == 20 * (s.n_robots + 1)


# ------------------------------------------------------------------ solvers and the command line


def test_default_solver_and_refusals():
    assert default_solver(vsmpc.paper_scenario()) == "dp"
    assert default_solver(vsmpc.load("unicycles")) == "dp"  # dp flies unicycles: only the camera matters
    for name in ("agile-uav", "altitude"):
        s = vsmpc.load(name)
        assert default_solver(s) == "qp"
        for solver in ("dp", "cobyla"):
            with pytest.raises(InputError, match=f"^solver: .*use solver 'qp' \\(got '{solver}'\\)"):
                vsmpc.ClosedLoop(s, solver=solver)


def test_dp_and_qp_agree_on_unicycles():
    s = vsmpc.load("unicycles")
    a = vsmpc.simulate(s, solver="dp", seed=1, steps=100)
    b = vsmpc.simulate(s, solver="qp", seed=1, steps=100)
    assert np.array_equal(a["selected"], b["selected"])
    assert np.abs(a["u_camera"] - b["u_camera"]).max() < 1e-8


@pytest.mark.slow  # (about 4 s each: make test-slow, in CI)
@pytest.mark.parametrize("name", ["agile-uav", "unicycles", "altitude"])
def test_cli_run_writes_the_vehicle_figure(tmp_path, name, capsys):
    out = tmp_path / name
    assert main(["run", name, "--steps", "60", "--out", str(out)]) == 0
    assert (out / "vehicles.png").stat().st_size > 10_000
    assert "vehicles.png" in capsys.readouterr().out
    assert main(["plot", str(out), "--out-dir", str(tmp_path)]) == 0
    assert (tmp_path / "vehicles.png").exists()


def test_cli_refuses_dp_on_a_double_integrator(tmp_path, capsys):
    assert main(["run", "agile-uav", "--solver", "dp", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "use solver 'qp'" in err and not (tmp_path / "x").exists()


def test_the_baselines_fly_the_new_models():
    for name in ("agile-uav", "unicycles", "altitude"):
        log = vsmpc.simulate(vsmpc.load(name), controller="round-robin", seed=0, steps=80)
        assert log["seen"][:, 1:].any()


def test_velocity_override_is_refused_for_a_double_integrator():
    loop = vsmpc.ClosedLoop(vsmpc.load("agile-uav"), solver="qp", steps=5)
    with pytest.raises(InputError, match=r"^velocity: "):
        loop.step(velocity=[0.1, 0.0])
    loop.step(target=1)


# ------------------------------------------------------------------ properties of the new settings

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=150, deadline=None)
@given(
    h=st.floats(0.05, 100.0),
    f=st.floats(10.0, 5000.0),
    w=st.floats(8.0, 4000.0),
    hh=st.floats(8.0, 4000.0),
    px=st.floats(0.05, 10.0),
)
def test_pinhole_derives_its_view_and_round_trips(h, f, w, hh, px):
    pin = Pinhole(altitude=h, focal_length=f, image_size=(w, hh), pixel_sigma=px)
    half = min(h * (w / 2) / f, h * (hh / 2) / f)  # δ⁻ = −s_max, as the paper, on the narrower axis
    s = vsmpc.paper_scenario().with_(
        sensor=pin.sensor(), tolerance=Tolerance(delta_plus=max(2.0, 2 * half), delta_minus=-half)
    )
    assert s.sensor.fov_max == (h * (w / 2) / f, h * (hh / 2) / f) and s.sensor.fov_min == tuple(
        -v for v in s.sensor.fov_max
    )
    assert s.sensor.sigma == h * px / f
    assert from_dict(to_dict(s), name=s.name) == s


@settings(max_examples=150, deadline=None)
@given(
    v0=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    cmd=st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)),
    a=st.floats(0.01, 100.0),
)
def test_double_integrator_actuation_keeps_every_bound(v0, cmd, a):
    s = vsmpc.load("agile-uav")
    di = dataclasses.replace(s.camera.settings, acceleration_min=(-a, -a), acceleration_max=(a, a), velocity=v0)
    cam = camera_model(s.with_(camera=dataclasses.replace(s.camera, settings=di)))
    mean, state, applied = cam.actuate({"camera_velocity": np.array(v0)}, np.array(cmd))
    v_next = state["camera_velocity"]
    assert np.all(np.abs(applied) <= a) and np.all(np.abs(v_next) <= 2.0) and np.all(np.abs(mean) <= 2.0)
    assert np.allclose(v_next, np.array(v0) + TAU * applied, atol=1e-12)
    assert np.allclose(mean, np.array(v0) + 0.5 * TAU * applied, atol=1e-12)
    c, v = np.array(cmd), np.array(v0)
    inside = (np.abs(c) <= a) & ((-2.0 - v) / TAU <= c) & (c <= (2.0 - v) / TAU)
    assert np.array_equal(applied[inside], np.array(cmd)[inside])  # a feasible command is applied as it is


@settings(max_examples=100, deadline=None)
@given(theta=st.floats(-10, 10), ux=st.floats(-5, 5), uy=st.floats(-5, 5))
def test_unicycle_inputs_hold_their_bounds(theta, ux, uy):
    s = vsmpc.load("unicycles")
    rob = robot_model(s)
    models = rob.start
    desired = models + np.array([[ux, uy], [uy, ux]])
    u = rob.control(desired, models, {"robots_heading": np.array([theta, -theta])})
    assert np.all(np.abs(u[:, 0]) <= rob.speed_max) and np.all(np.abs(u[:, 1]) <= rob.turn_rate_max)


@pytest.mark.parametrize("name", ["altitude", "agile-uav"])
def test_simulate_and_closed_loop_pick_the_solver_the_command_line_picks(name):
    """With no solver named, the library flies what the CLI flies (qp where dp cannot), instead of refusing."""
    from vsmpc.closed_loop import ClosedLoop

    s = vsmpc.load(name)
    assert ClosedLoop(s, steps=3).controller.solver == "qp"
    assert vsmpc.simulate(s, steps=3).solver == "qp"
    assert ClosedLoop(vsmpc.paper_scenario(), steps=3).controller.solver == "dp"
