"""The environments of :mod:`vsmpc.envs`: the steppable closed loop behind Gymnasium's interface.

Every action is checked against the environment's ``action_space`` (``action_space.contains``) before
the step runs; one outside it is an :class:`InvalidAction` (Gymnasium's ``gymnasium.error.InvalidAction``,
also a ``ValueError``) naming the action and the space, and the step is not taken. Before the check an
action is converted only where nothing is lost or guessed:

- ``TargetSelection-v0`` (``Discrete(N_r + 1)``): a Python ``int`` as it is, a NumPy integer scalar or 0-d
  integer array; a bool (Python's or NumPy's), a float (even 1.0), a string or anything else is refused;
- ``CameraVelocity-v0`` (``Box``, float64, (2,); float32 with ``dtype=np.float32``): a NumPy array of a
  real dtype (integers or floats, as float64), or a list or tuple of Python or NumPy real numbers; bools,
  strings, NaN, other shapes and values outside the bounds (16) (outside [−1, 1] with
  ``normalize_actions=True``) are refused. The bounds are checked in float64 whatever the space's dtype
  (a float64 action within a float32 space's bounds is taken).
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from vsmpc.agent import NO_TARGET
from vsmpc.backends import default_solver
from vsmpc.closed_loop import ClosedLoop, as_scenario
from vsmpc.controllers import Observation
from vsmpc.errors import InputError
from vsmpc.models import log_arrays
from vsmpc.noise import check_seed
from vsmpc.results import SUCCESS_DISTANCE, metrics
from vsmpc.run_view import RunView
from vsmpc.scenario import MAX_LENGTH, Scenario, paper_scenario
from vsmpc.uncertainty import sigmas


class InvalidAction(gymnasium.error.InvalidAction, ValueError):
    """An action outside the environment's action space: Gymnasium's error (also a ``ValueError``)."""

    def __init__(self, action: Any, space: spaces.Space[Any]) -> None:
        self.action, self.space = action, space
        text = " ".join(repr(action).split())  # one line (an array's repr spans several)
        text = text if len(text) <= 80 else text[:77] + "..."
        super().__init__(f"action {text} ({type(action).__name__}) is not in the action space {space}")


OBSERVATION_FIELDS = (
    "camera_model",
    "robots_model",
    "uncertainty",
    "uncertainty_predicted",
    "thresholds",
    "uncertainty_growth",
    "uncertainty_ratio",
    "seen",
)
"""The observation's fields, in this order, before the on-board states of the scenario's models."""

BOUND = 1e9
"""The bound of the observation's unbounded fields (uncertainties, ratios, on-board states)."""


class VsmpcEnv(gymnasium.Env[dict[str, NDArray[Any]], Any]):
    """The closed loop of a scenario, one step per ``step``.

    Observation (a dict, the state of step k after its correction, docs/interpretation.md §1; every
    array of ``dtype``, float64 by default, ``seen`` int8; index 0 of a target axis is the landmark,
    j robot j):

        ``camera_model`` (2,): the camera model c_m(t_k) [m];
        ``robots_model`` (N_r, 2): the robot models r_im(t_k) [m];
        ``uncertainty`` (N_r+1,): p_j(t_k) after the correction, (17)–(18) [m²];
        ``uncertainty_predicted`` (N_r+1,): p_j(t_{k+N}), the estimator's prediction (19) N steps
        ahead [m²], what rule (20) compares;
        ``thresholds`` (N_r+1,): p_max_j, (23) [m²] (the estimator's own: σ_s² + δ⁻²/9 for ``kalman``);
        ``uncertainty_growth`` (N_r+1,): the growth of p_j per step while target j is unseen
        [m² per step], τ²σ_j² for the paper's estimator (18) (the slope of (19));
        ``uncertainty_ratio`` (N_r+1,): p_j(t_k)/p_max_j [1];
        ``seen`` (N_r+1,): 1 where target j is in view at t_k, (12);
        and the on-board states of the scenario's models under their log-array names
        (docs/guide/run-log.md): ``camera_velocity`` (2,) [m/s] of the double integrator, ``robots_heading`` (N_r,)
        [rad] of unicycles, ``altitude`` (1,) [m] when the MPC chooses it; none for the paper's.

    Rule (20) is a function of the observation alone,
    ``vsmpc.uncertainty.select(obs["uncertainty_predicted"], obs["thresholds"])``, and the look-ahead
    (:class:`~vsmpc.controllers.lookahead.LookaheadSelection`) of :func:`as_observation` of it (its
    deadlines from ``uncertainty``, ``thresholds`` and ``uncertainty_growth``, its legs from the
    models and the on-board states; its own memory, the target it keeps until seen, is the policy's).

    Reward: minus the total threshold excess after the step, −Σ_j max(p_j/p_max_j − 1, 0): zero
    while the run is strict.
    Termination: a robot lost, farther than 0.1 m (the success distance) from its nominal path.
    Truncation: the scenario's K steps are done (``steps=`` of them when given; the registered
    ``max_episode_steps`` is the paper scenario's K = 375: pass ``max_episode_steps=`` to
    ``gymnasium.make`` with a longer ``steps=``).
    Info: ``k``, ``target`` (the target flown to), ``u_camera`` [m/s]; at the last step of an
    episode (terminated or truncated) also ``is_success`` and ``lost`` (docs/interpretation.md §9):
    ``lost`` is the termination, a robot farther than 0.1 m from its nominal closed loop;
    ``is_success`` is the run's **strict** over the steps done, as ``vsmpc run`` reports it in
    ``summary.json`` (every robot within 0.1 m of its nominal closed loop, no ratio p_j/p_max_j
    reaching 3, and p_j ≤ p_max_j at every step for every target), and false when ``lost``.

    Args:
        scenario, horizon, solver, steps: as :class:`~vsmpc.ClosedLoop`'s (the paper's scenario by default).
        render_mode: ``None``, ``"rgb_array"`` (:meth:`render` returns the top view of the run so far,
            an (H, W, 3) uint8 frame drawn on a non-interactive Agg canvas, 650 × 800) or ``"human"``
            (a matplotlib window through pyplot, redrawn at each reset and step).
        dtype: the observation's float dtype, ``np.float64`` (the default) or ``np.float32`` (as
            Stable-Baselines3 expects; rule (20) on it may then break a near tie differently).
        flatten: every field one-dimensional: ``robots_model`` (2 N_r,), [x_1, y_1, x_2, y_2, …] (what
            Stable-Baselines3's ``MultiInputPolicy`` takes without a warning).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}  # noqa: RUF012 (Gymnasium's)
    """Gymnasium's declaration; ``render_fps`` is 1/τ rounded (25 for the packaged scenarios' τ = 0.04 s:
    an instance's is its scenario's)."""

    def __init__(
        self,
        scenario: Scenario | str | None = None,
        horizon: int | None = None,
        solver: str | None = None,
        steps: int | None = None,
        *,
        render_mode: str | None = None,
        dtype: Any = np.float64,
        flatten: bool = False,
    ) -> None:
        if not isinstance(flatten, (bool, np.bool_)):
            raise InputError("flatten", flatten, "expected True or False")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError("render_mode", render_mode, "expected None, 'human' or 'rgb_array'")
        if dtype not in (np.float64, np.float32) and np.dtype(dtype) not in (np.float64, np.float32):
            raise InputError("dtype", dtype, "expected np.float64 or np.float32")
        self.render_mode = render_mode
        self.dtype = np.dtype(dtype)
        self.flatten = bool(flatten)
        self.scenario = paper_scenario() if scenario is None else as_scenario(scenario)
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / self.scenario.tau))}
        solver = default_solver(self.scenario) if solver is None else solver
        self.loop = ClosedLoop(self.scenario, horizon=horizon, solver=solver, steps=steps, seed=0)
        nr, nt, f = self.scenario.n_robots, self.scenario.n_robots + 1, self.dtype.type
        first = self.loop.observation
        self._growth = np.asarray(
            self.scenario.tau**2 * sigmas(self.scenario) ** 2
            if first.uncertainty_growth is None
            else first.uncertainty_growth,
            dtype=np.float64,
        )
        self._known = tuple(sorted(first.known))
        fields: dict[str, spaces.Space[Any]] = {
            "camera_model": spaces.Box(-MAX_LENGTH, MAX_LENGTH, (2,), f),
            "robots_model": spaces.Box(-MAX_LENGTH, MAX_LENGTH, (2 * nr,) if self.flatten else (nr, 2), f),
            "uncertainty": spaces.Box(0.0, BOUND, (nt,), f),
            "uncertainty_predicted": spaces.Box(0.0, BOUND, (nt,), f),
            "thresholds": spaces.Box(0.0, BOUND, (nt,), f),
            "uncertainty_growth": spaces.Box(0.0, BOUND, (nt,), f),
            "uncertainty_ratio": spaces.Box(0.0, BOUND, (nt,), f),
            "seen": spaces.MultiBinary(nt),
        }
        for name in self._known:
            fields[name] = spaces.Box(-BOUND, BOUND, np.shape(first.known[name]) or (1,), f)  # a scalar as (1,)
        self.observation_space = spaces.Dict(fields)  # type: ignore[assignment]
        self._shapes: dict[str, tuple[int, ...]] = {name: tuple(space.shape or ()) for name, space in fields.items()}
        self._nominal = self.loop.robot_vehicles.nominal(self.loop.desired[: self.loop.steps])
        self._last: dict[str, NDArray[Any]] | None = None
        self._figure: Any = None

    def _observe(self, obs: Observation) -> dict[str, NDArray[Any]]:
        f = self.dtype
        growth = self._growth if obs.uncertainty_growth is None else obs.uncertainty_growth
        out = {
            "camera_model": np.array(obs.camera_model, dtype=f),
            "robots_model": np.array(obs.robots_model, dtype=f).reshape(self._shapes["robots_model"]),
            "uncertainty": np.array(obs.uncertainty, dtype=f),
            "uncertainty_predicted": np.array(obs.uncertainty_predicted, dtype=f),
            "thresholds": np.array(obs.thresholds, dtype=f),
            "uncertainty_growth": np.array(growth, dtype=f),
            "uncertainty_ratio": np.array(obs.ratio, dtype=f),
            "seen": np.array(obs.seen, dtype=np.int8),
        }
        for name in self._known:
            out[name] = np.array(obs.known[name], dtype=f).reshape(self._shapes[name])
        return out

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
        if seed is not None:  # Gymnasium refuses NumPy integers and negative seeds with its own error
            seed = check_seed(seed)
        super().reset(seed=seed)
        run_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63 - 1))
        self._last = self._observe(self.loop.reset(seed=run_seed))
        if self.render_mode == "human":
            self.render()
        return self._last, {"k": 0, "seed": run_seed}

    def _step(
        self, target: int | None, velocity: Any
    ) -> tuple[dict[str, NDArray[Any]], float, bool, bool, dict[str, Any]]:
        record = self.loop.step(target=target, velocity=velocity)
        k = record.k
        lost = bool(
            np.any(
                np.linalg.norm(self.loop.world.robots - self._nominal[min(k + 1, len(self._nominal) - 1)], axis=-1)
                > SUCCESS_DISTANCE
            )
        )
        if not self.loop.done:
            self._last = self._observe(self.loop.observation)
        assert self._last is not None
        ratio = self.loop.estimator.uncertainty / self.loop.estimator.thresholds
        reward = -float(np.sum(np.maximum(ratio - 1.0, 0.0)))
        info: dict[str, Any] = {"k": k, "target": record.target, "u_camera": record.u_camera}
        truncated = self.loop.done and not lost
        if lost or truncated:
            info["lost"] = lost
            info["is_success"] = not lost and bool(metrics(self.loop.log())["strict"])
        if self.render_mode == "human":
            self.render()
        return self._last, reward, lost, truncated, info

    # ------------------------------------------------------------------ rendering
    def view(self) -> RunView:
        """The run so far as the figures' :class:`~vsmpc.plotting.RunView`: the observed steps 0 … k
        (all K once done) of the world and the models, what the top view draws."""
        loop, s = self.loop, self.scenario
        n = loop.steps if loop.done else loop.k + 1
        log = loop._log  # the engine's and the Python loop's shared arrays: row k is observed, not yet stepped
        names: tuple[str, ...] = ("camera", "camera_model", "robots", "robots_model", "seen")
        names += tuple(a.name for a in log_arrays(s) if a.role == "state")
        arrays: dict[str, NDArray[Any]] = {name: log[name][:n].copy() for name in names}
        arrays.update(
            t=s.tau * np.arange(n),
            landmark=np.array(s.landmark, dtype=float),
            robots_desired=loop.desired[:n].copy(),
            selected=np.full(n, NO_TARGET, dtype=np.int64),
        )
        arrays["selected"][: loop.k] = log["selected"][: loop.k]
        title = f"{s.name}  N = {loop.horizon}  seed {loop.seed}  k = {n - 1}  t = {(n - 1) * s.tau:.2f} s"
        fov_min: Any = tuple(s.sensor.fov_min)
        fov_max: Any = tuple(s.sensor.fov_max)
        return RunView(
            arrays,
            fov_min,
            fov_max,
            s.tolerance.delta_plus,
            s.tolerance.delta_minus,
            title,
            s,
        )

    def render(self) -> NDArray[np.uint8] | None:
        """The top view of the run so far (:func:`vsmpc.plotting.draw_top_view`): an (H, W, 3) uint8 frame
        in ``"rgb_array"`` mode (650 × 800), drawn on a non-interactive Agg canvas; in ``"human"`` mode the
        pyplot window is redrawn and None returned; without a render mode, a warning and None."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: pass render_mode='rgb_array' or 'human'")
            return None
        from vsmpc.plotting import DPI, TOP_VIEW_SIZE, draw_top_view

        if self.render_mode == "rgb_array":
            if self._figure is None:
                from matplotlib.backends.backend_agg import FigureCanvasAgg
                from matplotlib.figure import Figure

                self._figure = Figure(figsize=TOP_VIEW_SIZE, dpi=DPI, layout="constrained")
                FigureCanvasAgg(self._figure)
            draw_top_view(self._figure, self.view())
            canvas = self._figure.canvas
            canvas.draw()
            return np.asarray(canvas.buffer_rgba())[..., :3].copy()
        import matplotlib.pyplot as plt  # "human" only: a window of the user's backend

        if self._figure is None:
            self._figure = plt.figure(figsize=TOP_VIEW_SIZE, dpi=DPI, layout="constrained")
        draw_top_view(self._figure, self.view())
        self._figure.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self) -> None:
        """Free the render figure (closing the window in ``"human"`` mode)."""
        if self._figure is not None and self.render_mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self._figure)
        self._figure = None
        super().close()


def as_observation(obs: dict[str, NDArray[Any]], k: int = 0) -> Observation:
    """A controller's :class:`~vsmpc.controllers.Observation` from an environment's observation (float64),
    for the selection policies: ``LookaheadSelection(scenario).select(as_observation(obs))``. Its
    ``desired_window`` is empty (the environment's observation does not carry r_i*); ``known`` holds
    the on-board states."""
    robots = np.asarray(obs["robots_model"], dtype=np.float64).reshape(-1, 2)  # (N_r, 2), flattened or not
    nr = robots.shape[0]
    known: dict[str, Any] = {
        name: np.asarray(v, dtype=np.float64) for name, v in obs.items() if name not in OBSERVATION_FIELDS
    }
    if "altitude" in known:
        known["altitude"] = float(known["altitude"].reshape(()))  # a scalar on board, (1,) in the observation
    return Observation(
        k,
        np.asarray(obs["camera_model"], dtype=np.float64),
        robots,
        np.asarray(obs["uncertainty"], dtype=np.float64),
        np.asarray(obs["uncertainty_predicted"], dtype=np.float64),
        np.asarray(obs["thresholds"], dtype=np.float64),
        np.asarray(obs["seen"], dtype=bool),
        np.empty((0, nr, 2)),
        np.asarray(obs["uncertainty_growth"], dtype=np.float64),
        known,
    )


class TargetSelectionEnv(VsmpcEnv):
    """The action is the target to select, ``Discrete(N_r + 1)``; the MPC flies the camera to it."""

    @functools.cached_property
    def action_space(self) -> spaces.Discrete:  # type: ignore[override]
        """``Discrete(N_r + 1)``: target 0 the landmark, i robot i (made once: its seed stays with it)."""
        return spaces.Discrete(self.scenario.n_robots + 1)

    def step(self, action: Any) -> tuple[dict[str, NDArray[Any]], float, bool, bool, dict[str, Any]]:
        """One closed-loop step towards target ``action``: (observation, reward, terminated, truncated, info).

        ``action``: an ``int`` (a NumPy integer or 0-d integer array too) in the action space; anything else
        is an :class:`InvalidAction`."""
        x = action
        if isinstance(x, np.ndarray) and x.shape == () and np.issubdtype(x.dtype, np.integer):
            x = x[()]
        if isinstance(x, np.integer):
            x = int(x)
        if isinstance(x, bool) or not isinstance(x, int) or not self.action_space.contains(x):
            raise InvalidAction(action, self.action_space)
        return self._step(x, None)


class CameraVelocityEnv(VsmpcEnv):
    """The action is the camera velocity u_c [m/s], within the bounds (16).

    Args (beyond :class:`VsmpcEnv`'s):
        normalize_actions: the action is then a ∈ [−1, 1]², ``Box(-1, 1, (2,), dtype)``, the velocity
            u_c = u_min + (a + 1)/2 (u_max − u_min) per axis (the middle of the bounds at a = 0);
            ``info["u_camera"]`` is the velocity applied. With ``dtype=np.float32`` the action space is
            float32 too; with ``flatten=True`` as well, neither Gymnasium's checker nor Stable-Baselines3's
            warns about anything.
    """

    def __init__(
        self,
        scenario: Scenario | str | None = None,
        horizon: int | None = None,
        solver: str | None = None,
        steps: int | None = None,
        *,
        render_mode: str | None = None,
        dtype: Any = np.float64,
        flatten: bool = False,
        normalize_actions: bool = False,
    ) -> None:
        super().__init__(scenario, horizon, solver, steps, render_mode=render_mode, dtype=dtype, flatten=flatten)
        if not isinstance(normalize_actions, (bool, np.bool_)):
            raise InputError("normalize_actions", normalize_actions, "expected True or False")
        cam = self.scenario.camera
        if not self.loop.camera_vehicle.velocity_input:
            from vsmpc.models import velocity_cameras

            raise InputError(
                "camera.model",
                cam.model,
                "CameraVelocity-v0 commands the velocity: it needs the "
                f"{' or '.join(velocity_cameras())} camera (TargetSelection-v0 flies any camera)",
            )
        self.normalize_actions = bool(normalize_actions)
        self._u_min = np.array(cam.velocity_min, dtype=np.float64)
        self._u_max = np.array(cam.velocity_max, dtype=np.float64)
        if self.normalize_actions:
            self.action_space = spaces.Box(-1.0, 1.0, (2,), self.dtype.type)
        else:
            self.action_space = spaces.Box(self._u_min, self._u_max, (2,), self.dtype.type)
        space = self.action_space
        self._within = spaces.Box(space.low.astype(np.float64), space.high.astype(np.float64), (2,), np.float64)
        """The action space's bounds in float64: an action is checked in float64 whatever the space's dtype."""

    def step(self, action: Any) -> tuple[dict[str, NDArray[Any]], float, bool, bool, dict[str, Any]]:
        """One closed-loop step at camera velocity ``action`` [m/s] (or, normalised, a ∈ [−1, 1]²):
        (observation, reward, terminated, truncated, info).

        ``action``: a real array (or list or tuple of real numbers) in the action space, within the bounds
        (16) (within [−1, 1] when normalised); anything else is an :class:`InvalidAction`."""
        x = _real_array(action)
        if x is None or not self._within.contains(x):
            raise InvalidAction(action, self.action_space)
        if self.normalize_actions:
            x = np.clip(self._u_min + (x + 1.0) * 0.5 * (self._u_max - self._u_min), self._u_min, self._u_max)
        return self._step(None, x)


def _real_array(action: Any) -> NDArray[np.float64] | None:
    """``action`` as a float64 array when it is a real NumPy array or a list or tuple of real numbers (no bool,
    no string), else None (the conversion of :class:`CameraVelocityEnv`; the same array when it is one)."""
    if isinstance(action, (list, tuple)):
        reals = all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in action)
        if not reals:
            return None
        action = np.array(action, dtype=np.float64)
    if not isinstance(action, np.ndarray) or action.dtype.kind not in "iuf":
        return None
    return np.asarray(action, dtype=np.float64)
