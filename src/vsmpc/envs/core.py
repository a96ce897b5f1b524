"""The environments of :mod:`vsmpc.envs`: the steppable closed loop behind Gymnasium's interface.

Every action is checked against the environment's ``action_space`` (``action_space.contains``) before
the step runs; one outside it is an :class:`InvalidAction` (Gymnasium's ``gymnasium.error.InvalidAction``,
also a ``ValueError``) naming the action and the space, and the step is not taken. Before the check an
action is converted only where nothing is lost or guessed:

- ``TargetSelection-v0`` (``Discrete(N_r + 1)``): a Python ``int`` as it is, a NumPy integer scalar or 0-d
  integer array; a bool (Python's or NumPy's), a float (even 1.0), a string or anything else is refused;
- ``CameraVelocity-v0`` (``Box``, float64, (2,)): a NumPy array of a real dtype (integers or floats, as
  float64), or a list or tuple of Python or NumPy real numbers; bools, strings, NaN, other shapes and
  values outside the bounds (16) are refused.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from vsmpc.backends import default_solver
from vsmpc.closed_loop import ClosedLoop, as_scenario
from vsmpc.controllers import Observation
from vsmpc.errors import InputError
from vsmpc.noise import check_seed
from vsmpc.results import SUCCESS_DISTANCE
from vsmpc.scenario import MAX_LENGTH, Scenario, paper_scenario


class InvalidAction(gymnasium.error.InvalidAction, ValueError):
    """An action outside the environment's action space: Gymnasium's error (also a ``ValueError``)."""

    def __init__(self, action: Any, space: spaces.Space[Any]) -> None:
        self.action, self.space = action, space
        text = " ".join(repr(action).split())  # one line (an array's repr spans several)
        text = text if len(text) <= 80 else text[:77] + "..."
        super().__init__(f"action {text} ({type(action).__name__}) is not in the action space {space}")


class VsmpcEnv(gymnasium.Env[dict[str, NDArray[Any]], Any]):
    """The closed loop of a scenario, one step per ``step``.

    Observation (a dict, the state after the step's correction):
        ``camera_model`` (2,) and ``robots_model`` (N_r, 2): the models c_m, r_im [m];
        ``uncertainty_ratio`` (N_r+1,): p_j / p_max_j (index 0 the landmark);
        ``seen`` (N_r+1,): which targets are in view.

    Reward: minus the total threshold excess after the step, −Σ_j max(p_j/p_max_j − 1, 0): zero
    while the run is strict.
    Termination: a robot lost, farther than 0.1 m (the success distance) from its nominal path.
    Truncation: the scenario's K steps are done.
    Info: ``k``, ``target`` (the target flown to), ``u_camera`` [m/s].
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's own declaration)

    def __init__(
        self,
        scenario: Scenario | str | None = None,
        horizon: int | None = None,
        solver: str | None = None,
        steps: int | None = None,
    ) -> None:
        self.scenario = paper_scenario() if scenario is None else as_scenario(scenario)
        solver = default_solver(self.scenario) if solver is None else solver
        self.loop = ClosedLoop(self.scenario, horizon=horizon, solver=solver, steps=steps, seed=0)
        nr, nt = self.scenario.n_robots, self.scenario.n_robots + 1
        self.observation_space = spaces.Dict(
            {  # type: ignore[assignment]
                "camera_model": spaces.Box(-MAX_LENGTH, MAX_LENGTH, (2,), np.float64),
                "robots_model": spaces.Box(-MAX_LENGTH, MAX_LENGTH, (nr, 2), np.float64),
                "uncertainty_ratio": spaces.Box(0.0, 1e9, (nt,), np.float64),
                "seen": spaces.MultiBinary(nt),
            }
        )
        self._nominal = self.loop.robot_vehicles.nominal(self.loop.desired[: self.loop.steps])
        self._last: dict[str, NDArray[Any]] | None = None

    @staticmethod
    def _observe(obs: Observation) -> dict[str, NDArray[Any]]:
        return {
            "camera_model": np.array(obs.camera_model, dtype=np.float64),
            "robots_model": np.array(obs.robots_model, dtype=np.float64),
            "uncertainty_ratio": np.array(obs.ratio, dtype=np.float64),
            "seen": np.array(obs.seen, dtype=np.int8),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
        if seed is not None:  # Gymnasium refuses NumPy integers and negative seeds with its own error
            seed = check_seed(seed)
        super().reset(seed=seed)
        run_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63 - 1))
        self._last = self._observe(self.loop.reset(seed=run_seed))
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
        info = {"k": k, "target": record.target, "u_camera": record.u_camera}
        return self._last, reward, lost, self.loop.done and not lost, info


class TargetSelectionEnv(VsmpcEnv):
    """The action is the target to select, ``Discrete(N_r + 1)``; the MPC flies the camera to it."""

    def __init__(
        self,
        scenario: Scenario | None = None,
        horizon: int | None = None,
        solver: str | None = None,
        steps: int | None = None,
    ) -> None:
        super().__init__(scenario, horizon, solver, steps)
        self.action_space = spaces.Discrete(self.scenario.n_robots + 1)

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
    """The action is the camera velocity u_c [m/s], within the bounds (16)."""

    def __init__(
        self,
        scenario: Scenario | None = None,
        horizon: int | None = None,
        solver: str | None = None,
        steps: int | None = None,
    ) -> None:
        super().__init__(scenario, horizon, solver, steps)
        cam = self.scenario.camera
        if not self.loop.camera_vehicle.velocity_input:
            from vsmpc.models import velocity_cameras

            raise InputError(
                "camera.model",
                cam.model,
                "CameraVelocity-v0 commands the velocity: it needs the "
                f"{' or '.join(velocity_cameras())} camera (TargetSelection-v0 flies any camera)",
            )
        self.action_space = spaces.Box(np.array(cam.velocity_min), np.array(cam.velocity_max), (2,), np.float64)

    def step(self, action: Any) -> tuple[dict[str, NDArray[Any]], float, bool, bool, dict[str, Any]]:
        """One closed-loop step at camera velocity ``action`` [m/s]: (observation, reward, terminated,
        truncated, info).

        ``action``: a real array (or list or tuple of real numbers) in the action space, within the bounds
        (16); anything else is an :class:`InvalidAction`."""
        x = _real_array(action)
        if x is None or not self.action_space.contains(x):
            raise InvalidAction(action, self.action_space)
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
