"""The environments of :mod:`vsmpc.envs`: the steppable closed loop behind Gymnasium's interface."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from vsmpc.backends import default_solver
from vsmpc.closed_loop import ClosedLoop
from vsmpc.controllers import Observation
from vsmpc.errors import InputError
from vsmpc.results import SUCCESS_DISTANCE
from vsmpc.scenario import MAX_LENGTH, Scenario, paper_scenario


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
        scenario: Scenario | None = None,
        horizon: int | None = None,
        solver: str | None = None,
        steps: int | None = None,
    ) -> None:
        self.scenario = scenario if scenario is not None else paper_scenario()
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
        """One closed-loop step towards target ``action``: (observation, reward, terminated, truncated, info)."""
        return self._step(int(action), None)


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
        truncated, info)."""
        return self._step(None, np.asarray(action, dtype=np.float64))
