"""The closed loop of NOTES "The closed loop", one step k at a time, and its noise.

Per step: (1) measure and correct, landmark first (9)–(12), (17); the log records the state
here, after correction; (2) predict the uncertainties (19); (3) select one target (20);
(4)–(5) tolerances (22) and the MPC (13)–(16), (21), applying its first velocity; (6) the robots'
law (8); (7) propagate real states with noise, models without (3), uncertainties (18).

All noise of a run is drawn up front as standard normals (NOTES "common random numbers"):
``default_rng(seed)`` gives camera (K, 2), then robots (K, N_r, 2), then measurements
(K, N_r+1, 2), each scaled by its σ; the same seed gives every solver and horizon the same noise.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc import dynamics
from vsmpc.controller import Controller, MPCController, Observation, make_controller
from vsmpc.errors import InputError
from vsmpc.horizon import resolve
from vsmpc.scenario import Scenario
from vsmpc.sensing import measure_and_correct
from vsmpc.uncertainty import predict, propagate, select, sigmas, thresholds

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Noise:
    """Standard normal draws of a run: camera (K, 2), robots (K, N_r, 2), measurements (K, N_r+1, 2)."""

    camera: FloatArray
    robots: FloatArray
    measurements: FloatArray


def draw_noise(seed: int, steps: int, n_robots: int) -> Noise:
    """The common random numbers of NOTES, from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    camera = rng.standard_normal((steps, 2))
    robots = rng.standard_normal((steps, n_robots, 2))
    measurements = rng.standard_normal((steps, n_robots + 1, 2))
    return Noise(camera, robots, measurements)


def load_noise(path: str | Path, steps: int, n_robots: int) -> Noise:
    """Read a noise file (``.npz`` with ``camera``, ``robots``, ``measurements``) and check it."""
    expected = {"camera": (steps, 2), "robots": (steps, n_robots, 2), "measurements": (steps, n_robots + 1, 2)}
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {name: f[name] for name in expected if name in f.files}
    except Exception as exc:  # zipfile, OSError, ValueError: all mean "not a valid npz"
        raise InputError("--noise", str(path), f"cannot read noise file: {exc.__class__.__name__}") from None
    out = {}
    for name, shape in expected.items():
        if name not in arrays:
            raise InputError(f"--noise[{name}]", str(path), "missing array")
        a = arrays[name]
        if not np.issubdtype(a.dtype, np.floating):
            raise InputError(f"--noise[{name}]", str(a.dtype), "expected a float array")
        if a.shape != shape:
            raise InputError(f"--noise[{name}]", a.shape, f"expected shape {shape}")
        if not np.all(np.isfinite(a)):
            raise InputError(f"--noise[{name}]", "nan/inf", "values must be finite")
        out[name] = a.astype(float)
    return Noise(**out)


@dataclass
class RunLog:
    """Everything a run produced; ``arrays`` are the contents of ``run.npz`` (see README)."""

    scenario: Scenario
    horizon: int
    solver: str
    seed: int | None
    arrays: dict[str, NDArray[Any]]
    wall_time: float
    meta: dict[str, Any] = field(default_factory=dict)
    controller: str = "mpc"
    """``mpc`` or the baseline's name; ``solver`` is the MPC backend (or the baseline's name)."""

    def __getitem__(self, key: str) -> NDArray[Any]:
        return self.arrays[key]


def simulate(
    scenario: Scenario,
    *,
    horizon: int | None = None,
    solver: str = "qp",
    seed: int = 0,
    steps: int | None = None,
    noise: Noise | None = None,
    controller: Controller | str | None = None,
    progress: Callable[[int], None] | None = None,
) -> RunLog:
    """Run the closed loop; returns its log. ``noise`` overrides the draws of ``seed``.

    ``controller`` is a controller object, or the name of one (``mpc``, ``round-robin``,
    ``greedy``); by default the MPC with ``solver``.
    """
    s = scenario
    n = resolve(s) if horizon is None else int(horizon)
    if n < 1:
        raise InputError("--horizon", n, "must be >= 1")
    k_steps = s.steps if steps is None else int(steps)
    if k_steps < 1:
        raise InputError("--steps", k_steps, "must be >= 1")
    nr, tau = s.n_robots, s.tau
    if noise is None:
        noise = draw_noise(seed, k_steps, nr)
    if controller is None or isinstance(controller, str):
        ctrl = make_controller(controller or "mpc", s, n, solver)
    else:
        ctrl = controller
    ctrl.reset()

    sig = sigmas(s)
    th = thresholds(s)
    sigma_s = s.sensor.sigma
    gain = np.array([r.gain for r in s.robots])
    fov_min, fov_max = np.array(s.sensor.fov_min), np.array(s.sensor.fov_max)
    landmark = np.array(s.landmark, dtype=float)
    desired = dynamics.desired_table(tuple(r.trajectory for r in s.robots), tau, k_steps + n)
    n_cam = s.camera.sigma * noise.camera
    n_rob = np.array([r.sigma for r in s.robots])[None, :, None] * noise.robots
    n_meas = sigma_s * noise.measurements

    c = np.array(s.camera.position, dtype=float)
    cm = c.copy()
    start_robots = np.array([rb.position for rb in s.robots], dtype=float)
    r = start_robots.copy()
    rm = r.copy()
    p = np.full(nr + 1, sigma_s**2)

    log = {
        "camera": np.empty((k_steps, 2)),
        "camera_model": np.empty((k_steps, 2)),
        "robots": np.empty((k_steps, nr, 2)),
        "robots_model": np.empty((k_steps, nr, 2)),
        "u_camera": np.empty((k_steps, 2)),
        "uncertainty": np.empty((k_steps, nr + 1)),
        "uncertainty_predicted": np.empty((k_steps, nr + 1)),
        "selected": np.empty(k_steps, dtype=np.int64),
        "seen": np.empty((k_steps, nr + 1), dtype=bool),
        "solve_time": np.empty(k_steps),
        "solver_status": np.empty(k_steps, dtype=np.int64),
        "objective": np.empty(k_steps),
        "violation": np.empty(k_steps),
        "iterations": np.empty(k_steps, dtype=np.int64),
    }
    start = time.perf_counter()
    for k in range(k_steps):
        # 1. measure and correct, landmark first (9)–(12), (17)
        corr = measure_and_correct(c, cm, r, rm, landmark, n_meas[k], fov_min, fov_max)
        cm, rm, seen = corr.camera_model, corr.robots_model, corr.seen
        p = np.where(seen, sigma_s**2, p)
        log["camera"][k], log["camera_model"][k] = c, cm
        log["robots"][k], log["robots_model"][k] = r, rm
        log["uncertainty"][k], log["seen"][k] = p, seen
        # 2.–3. predict (19) and select (20)
        p_pred = predict(p, seen, n, tau, sig, sigma_s)
        j = select(p_pred, th.p_max)
        # 4.–5. tolerances (22) and MPC (13)–(21)
        sol = ctrl.plan(Observation(k, cm, rm, j, desired[k : k + n], seen, p / th.p_max))
        if sol.target >= 0:  # a baseline flies to a target of its own choosing
            j = sol.target
        uc = sol.u[0]
        # 6. robot control (8)
        ui = dynamics.robot_control(gain, desired[k], rm)
        # 7. propagate: real with noise (1), models without (3), uncertainty (18)
        c = dynamics.step(c, uc, tau, n_cam[k])
        cm = dynamics.step(cm, uc, tau)
        r = dynamics.step(r, ui, tau, n_rob[k])
        rm = dynamics.step(rm, ui, tau)
        p = propagate(p, tau, sig)
        log["uncertainty_predicted"][k], log["selected"][k], log["u_camera"][k] = p_pred, j, uc
        log["solve_time"][k], log["solver_status"][k] = sol.solve_time, sol.status
        log["objective"][k], log["violation"][k], log["iterations"][k] = sol.objective, sol.violation, sol.iterations
        if progress is not None:
            progress(k)
    wall = time.perf_counter() - start

    arrays: dict[str, NDArray[Any]] = {
        "t": tau * np.arange(k_steps),
        "landmark": landmark,
        "robots_desired": desired[:k_steps].copy(),
        "robots_nominal": dynamics.nominal_loop(start_robots, gain, desired[:k_steps], tau),
        "threshold": th.p_max.copy(),
        "n_min": th.n_min.copy(),
        **log,
    }
    kind = "mpc" if isinstance(ctrl, MPCController) else ctrl.name
    return RunLog(scenario=s, horizon=n, solver=ctrl.name, seed=seed, arrays=arrays, wall_time=wall, controller=kind)
