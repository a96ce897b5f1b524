"""The agent: what runs on board, apart from the world that gives it measurements.

An :class:`Agent` is the estimator, the controller (with its selection policy) and the robots' law
(8), stepped three times per step (docs/interpretation.md §1):

1. :meth:`Agent.observe` ``(k, measurement) -> Observation``: the estimator corrects the models in
   view (12), (17) and predicts the uncertainties N steps ahead (19);
2. :meth:`Agent.act` ``(observation) -> Command``: the controller selects a target ((20) for the
   paper's MPC) and plans the camera's commands for it ((13)–(16), (21), (22)); the robots' law
   gives their inputs from the corrected models; the models' actuators clip what is applied;
3. :meth:`Agent.propagate` ``(command)``: the estimator moves its models (3) and grows the
   uncertainties (18).

It reads nothing but its measurements (:class:`~vsmpc.messages.Measurement`, which carry what is
known on board), so anything that produces measurements and takes commands drives it: the
simulated :class:`~vsmpc.world.World` (:class:`~vsmpc.closed_loop.ClosedLoop`), a run's log
(:func:`vsmpc.replay`), or real hardware (docs, "Driving the agent").
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.builtin_parts import SUPPORTED, kind
from vsmpc.controllers import Controller, Observation, SelectionPolicy, make_controller
from vsmpc.errors import InputError
from vsmpc.estimators import Estimator, make_estimator
from vsmpc.messages import Command, Measurement
from vsmpc.models import camera_model, robot_model, sensor_model
from vsmpc.models.vehicle import CameraModel, RobotModel, SensorModel
from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]

NO_TARGET = -1
"""The target of a step whose velocity was given with no target."""

_OWN = frozenset(SUPPORTED["controller"] + SUPPORTED["selection policy"])
"""The built-in controllers and selection policies, by exact class (those the compiled engine runs): they
edit nothing of the observation they are given, so they are given the observation itself; any other
(a subclass included) is given :meth:`Observation.read_only`."""

_PARTS: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    "estimator": (
        "an estimator name (paper, kalman, oracle) or an Estimator object",
        ("reset", "correct", "predict", "propagate"),
        ("camera_model", "robots_model", "uncertainty", "thresholds", "n_min"),
    ),
    "controller": (
        "a controller name (mpc, round-robin, greedy) or a Controller object",
        ("reset", "select", "plan"),
        ("name", "solver"),
    ),
    "selection": (
        "a selection policy name (paper, lookahead, round-robin, greedy) or an object",
        ("reset", "select"),
        (),
    ),
}
"""What each part given to an agent must be: the expected kind, the methods and attributes an object needs."""


def check_parts(controller: Any = None, selection: Any = None, estimator: Any = None) -> None:
    """Refuse, in one :class:`~vsmpc.errors.InputError` naming the argument, a controller, selection policy or
    estimator that is neither None, a name, nor an object with the methods (and attributes) of its protocol
    (:class:`~vsmpc.controllers.Controller`, :class:`~vsmpc.controllers.SelectionPolicy`,
    :class:`~vsmpc.estimators.Estimator`); a class given for an object; a selection policy given with a
    controller object (which has its own). Names are checked by their registries when the parts are built."""
    for field, value in (("controller", controller), ("selection", selection), ("estimator", estimator)):
        if value is None or isinstance(value, str):
            continue
        expected, methods, attributes = _PARTS[field]
        if isinstance(value, type):
            raise InputError(field, value, f"expected {expected}, not a class (give an instance)")
        missing = [f"{m}()" for m in methods if not callable(getattr(value, m, None))]
        if len(missing) == len(methods):  # not an object of the kind at all
            raise InputError(field, value, f"expected {expected}")
        missing += [a for a in attributes if not hasattr(value, a)]
        if missing:
            raise InputError(field, value, f"expected {expected}: this one has no {', '.join(missing)}")
    if selection is not None and controller is not None and not isinstance(controller, str):
        raise InputError(
            "selection",
            selection,
            "a controller object has its own selection policy: give the policy to the controller",
        )


def check_target(value: Any, n_targets: int, field: str = "target", policy: str | None = None) -> int:
    """``value`` as a target 0 … ``n_targets`` − 1 (0 the landmark, i robot i), an ``int``.

    Accepted: an integer-valued number (``int``, a NumPy integer or 0-d integer array, a float such as 2.0);
    refused, in one :class:`~vsmpc.errors.InputError` naming ``field`` and the value: bools, NaN, other
    types, and an integer that is not a target. ``policy`` names the selection policy that returned it.
    """
    j = _integer(value)
    if j is not None and 0 <= j < n_targets:
        return j
    last = n_targets - 1
    expected = f"an integer from 0 (landmark) to {last} (robot {last})"
    if policy is None:
        problem = f"must be an integer from 0 (landmark) to {last}"
    else:
        what = "no target" if j is None else "a target that does not exist"
        problem = f"the selection policy {policy!r} returned {what}: expected {expected}"
    if value is None:
        problem += " (got None)"
    raise InputError(field, value, problem)


def _integer(value: Any) -> int | None:
    """``value`` as an ``int`` when it is an integer-valued number (not a bool), else None."""
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf":
        value = value[()]
    if isinstance(value, (bool, np.bool_)):
        return None
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer():
        return int(value)
    return None


def _policy_name(controller: Any) -> str:
    """The name of the selection policy of ``controller`` (its own name when it has no ``selection``)."""
    owner = getattr(controller, "selection", controller)
    name = getattr(owner, "name", None)
    return name if isinstance(name, str) else type(owner).__name__


class Agent:
    """Estimator, controller and the robots' law of one scenario at one horizon.

    Args:
        scenario: the scenario (its plan: the desired paths; its models and settings).
        horizon: the prediction horizon N.
        desired: r_i*(t_k) for k = 0 … K+N−1 [m], (K+N, N_r, 2), sampled once
            (:func:`vsmpc.dynamics.desired_table`); its length bounds the steps the agent can run.
        solver: the MPC backend, for the ``mpc`` controller.
        controller: a controller name (``mpc``, ``round-robin``, ``greedy``) or object.
        selection: a selection policy name or object replacing the controller's own.
        estimator: an estimator name or object (default: the scenario's ``[estimator] kind``).
        models: the runtime camera, robot and sensor models (default: built from the scenario).
    """

    def __init__(
        self,
        scenario: Scenario,
        horizon: int,
        desired: FloatArray,
        *,
        solver: str | None = None,
        controller: Controller | str | None = None,
        selection: SelectionPolicy | str | None = None,
        estimator: Estimator | str | None = None,
        models: tuple[CameraModel, RobotModel, SensorModel] | None = None,
    ) -> None:
        s = scenario
        check_parts(controller, selection, estimator)
        if solver is None:  # dp, or qp for models dp cannot fly (vsmpc.backends.default_solver)
            from vsmpc.models import default_solver

            solver = default_solver(s)
        self.scenario = s
        self.horizon = int(horizon)
        self.desired = desired
        self._trusted: tuple[Any, Any, tuple[bool, bool, str]] | None = None  # (controller, policy, _trust's answer)
        if models is None:
            models = (camera_model(s), robot_model(s), sensor_model(s))
        self.camera, self.robots, self.sensor = models
        if estimator is None or isinstance(estimator, str):
            name = s.estimator.kind if estimator is None else estimator
            self.estimator: Estimator = make_estimator(name, s, self.camera, self.robots)
        else:
            self.estimator = estimator
        if controller is None or isinstance(controller, str):
            self.controller: Controller = make_controller(controller or "mpc", s, self.horizon, solver, selection)
        else:
            self.controller = controller
        self.reset()

    def prepare(self) -> None:
        """Load (or compile) the compiled code of the controller now: call it before the first step of a
        real-time loop, so that the first step does not pay for it (:class:`~vsmpc.closed_loop.ClosedLoop`
        does, on its Python engine)."""
        prepare = getattr(self.controller, "prepare", None)
        if prepare is not None:
            prepare()

    def reset(self) -> None:
        """Forget the run: the estimator's models back to t_0, the controller's state cleared."""
        self.estimator.reset()
        self.controller.reset()

    # ------------------------------------------------------------------ the three calls
    def observe(self, k: int, measurement: Measurement) -> Observation:
        """Correct the models with the measurement of t_k and predict (19): the observation of step k."""
        est = self.estimator
        seen = est.correct(measurement)
        predicted = est.predict(self.horizon)
        return Observation(
            k,
            est.camera_model,
            est.robots_model,
            est.uncertainty,
            predicted,
            est.thresholds,
            seen,
            self.desired[k : k + self.horizon],
            getattr(est, "growth", None),
            measurement.known,
        )

    def act(self, obs: Observation, *, target: int | None = None, velocity: Any = None) -> Command:
        """The command of step ``obs.k``: the controller's target and plan (``target`` flies to that target
        instead of the policy's; ``velocity`` applies that camera velocity [m/s], clipped to (16), without
        asking the controller), the robots' law (8), each clipped by its model's actuator.

        The target, given or the policy's answer, is checked (:func:`check_target`: a target that does not
        exist is an :class:`~vsmpc.errors.InputError` naming the policy and the value). A selection policy or
        a controller other than the built-in ones is given :meth:`Observation.read_only` (an in-place edit
        raises instead of changing the estimator), and a controller object's plan is checked."""
        k, known = obs.k, obs.known
        n_targets = obs.n_targets
        if target is not None:
            target = check_target(target, n_targets)
        solution = None
        if velocity is None:
            ctrl = self.controller
            own, own_policy, policy_name = self._trust(ctrl)
            guarded = obs if own_policy else obs.read_only()
            if target is None:
                j = check_target(ctrl.select(guarded), n_targets, "selection", policy_name)
            else:
                j = target
            solution = ctrl.plan(obs if own else guarded, j)
            if not own:
                self._check_plan(solution)
            command = solution.u[0]
            first = {name: plan[0] for name, plan in solution.inputs.items()}
        else:
            j = NO_TARGET if target is None else target
            if not self.camera.velocity_input:
                raise InputError(
                    "velocity",
                    velocity,
                    f"the {self.camera.name} camera takes its plan's commands, not "
                    "a velocity; step(target=...) flies to a target",
                )
            command = self._check_velocity(velocity)
            first = {}
        mean, _, applied = self.camera.actuate(known, command)
        robots = self.robots.control(self.desired[k], obs.robots_model, known)  # law (8)
        _, inputs = self.sensor.advance(known, first)
        return Command(
            k,
            j,
            applied,
            robots,
            mean,
            inputs,
            solution,
            solution is not None and bool(getattr(self.controller, "searching", False)),
        )

    def input_arrays(self, command: Command) -> dict[str, Any]:
        """The command's entries of the models' input log arrays, by name (a double integrator's
        accelerations, unicycles' (v, ω), a climb rate; none for the paper's models)."""
        out: dict[str, Any] = dict(command.inputs)
        if self.camera.input_array is not None:
            out[self.camera.input_array] = command.camera
        if self.robots.input_array is not None:
            out[self.robots.input_array] = command.robots
        return out

    def propagate(self, command: Command) -> None:
        """Move the estimator's models with the step's commands (3) and grow the uncertainties (18)."""
        self.estimator.propagate(command.velocity, command.robots)

    def _trust(self, ctrl: Any) -> tuple[bool, bool, str]:
        """(the controller is a built-in one, so is its selection policy, the policy's name), worked out once
        per controller and policy object (a step only compares the two references): a user's controller is
        given read-only views and its plan is checked, a user's policy read-only views."""
        policy = getattr(ctrl, "selection", None)
        cached = self._trusted
        if cached is None or cached[0] is not ctrl or cached[1] is not policy:
            own = kind(ctrl) in _OWN
            own_policy = own and (policy is None or kind(policy) in _OWN)
            cached = self._trusted = (ctrl, policy, (own, own_policy, _policy_name(ctrl)))
        return cached[2]

    def _check_plan(self, solution: Any) -> None:
        """A controller object's plan: a :class:`~vsmpc.solution.Solution` whose first command is finite."""
        from vsmpc.solution import Solution

        u = getattr(solution, "u", None)
        ok = isinstance(solution, Solution) and isinstance(u, np.ndarray) and u.ndim >= 1 and u.shape[0] >= 1
        if not ok or not np.all(np.isfinite(u[0])):  # type: ignore[index]
            name = getattr(self.controller, "name", type(self.controller).__name__)
            raise InputError(
                "controller", solution, f"the controller {name!r} planned no finite first command (a Solution's u)"
            )

    def _check_velocity(self, velocity: Any) -> FloatArray:
        try:
            u = np.asarray(velocity, dtype=float)
        except (TypeError, ValueError):
            u = np.full(1, np.nan)
        if u.shape != (2,) or not np.all(np.isfinite(u)):
            raise InputError("velocity", velocity, "expected a finite pair [u_x, u_y] in m/s")
        return np.clip(u, self.camera.velocity_min, self.camera.velocity_max)
