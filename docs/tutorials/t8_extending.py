"""
Extending vsmpc: a plug-in of every kind
========================================

Every kind of plug-in has a registry (:mod:`vsmpc.plugins`, :mod:`vsmpc.models`) and a public
conformance check (:mod:`vsmpc.testing`): a member registered in code, in the package, or by
another distribution through the entry-point group ``vsmpc.plugins`` is valid wherever the
built-ins are (scenario files, ``--solver``, ``--selection``, ``--estimator``, sweeps) and is held to
the same checks. This page writes one of each kind, registers it and checks it:

- a **solver backend** (``BACKENDS``), an inexact one, held to the exact optimum by the check;
- an **estimator** (``ESTIMATORS``), the paper's with a safety factor on the drift;
- a **selection policy** (``SELECTIONS``), earliest deadline first;
- a **controller** (``CONTROLLERS``), that policy flown at full speed;
- a **robot model** (``ROBOT_MODELS``), point robots whose speed saturates; camera and sensor
  models follow the same pattern (``vsmpc/models/camera/double_integrator.py``,
  ``vsmpc/models/sensor/pinhole.py``).

In the package, a backend, estimator, policy or controller is one module and one line in
``src/vsmpc/plugins.py``; a model is one module in ``src/vsmpc/models/<kind>/`` named after its file,
plus one test scenario ``tests/models/<kind>-<name>.toml``. The ``per-axis`` robot model (point
robots whose noise differs per axis) was added to vsmpc as exactly those two files:

.. literalinclude:: ../../../src/vsmpc/models/robot/per_axis.py
   :language: python

From another package, the same objects are entry points, e.g. in its ``pyproject.toml``::

    [project.entry-points."vsmpc.plugins"]
    "solver.straight" = "mypkg.solver:straight"
    "robot.saturated" = "mypkg.robots:MODEL"
"""

# %%
# A solver backend
# ----------------
# A backend is built once per problem and called every step with that step's vectors
# (:class:`~vsmpc.problem.StepData`); it returns a :class:`~vsmpc.solution.Solution`, and
# :func:`~vsmpc.solution.finish` clips the plan to (16), evaluates it on the paper's formulation and
# sets its flags. This one does not optimise: it flies at full speed towards the centre of the
# selected target's box. It says so (``exact = False``): the check then holds it to never beating
# the exact optimum, and the MPC retries nothing on it. (The comparison below shows that on the
# paper's scenario it flies the exact MPC's plan: with the zero-width box of δ⁻ = −s_max, the
# optimum in transit is this full-speed flight; the velocities agree to 1e-14 m/s on seed 0.)
import dataclasses
import os
import time

import numpy as np

import vsmpc
from vsmpc import testing
from vsmpc.models.robot.point import PointRobots
from vsmpc.models.spec import BaseSpec, read_robot, write_robot
from vsmpc.plotting import RunView, top_view_figure
from vsmpc.results import metrics
from vsmpc.solution import Status, finish

SMOKE = bool(os.environ.get("VSMPC_SMOKE"))
SEEDS = range(3 if SMOKE else 20)
HORIZONS = (5,) if SMOKE else (1, 5, 22)


class Straight:
    name = "straight"
    exact = False

    def __init__(self, problem):
        self.problem = problem

    def reset(self):
        pass

    def solve(self, data, warm=None):
        p, start = self.problem, time.perf_counter()
        centre = 0.5 * (data.lower[data.selected] + data.upper[data.selected])  # (N, 2)
        c, u = data.camera_model.copy(), np.empty((p.horizon, 2))
        for n in range(p.horizon):
            u[n] = np.clip((centre[n] - c) / p.tau, p.u_min, p.u_max)
            c = c + p.tau * u[n]
        return finish(
            p, data, u, solve_time=time.perf_counter() - start, status=int(Status.OK), iterations=0, backend=self.name
        )


vsmpc.BACKENDS.register("straight", lambda problem, settings: Straight(problem), "full speed at the box's centre")
testing.check_backend("straight", horizons=HORIZONS, steps=30 if SMOKE else 90)

# %%
# An estimator
# ------------
# An estimator owns the models and their uncertainties: ``correct(measurement)``, ``predict(N)``,
# ``propagate(u_camera, u_robots)``. This one is the paper's estimator that looks further ahead:
# it predicts (19) over 1.5 N steps instead of N, so rule (20) asks for a correction sooner. Its
# uncertainties themselves stay the paper's, so its "strict" is the paper's criterion.
from vsmpc.estimators.paper import PaperEstimator  # noqa: E402


class Cautious(PaperEstimator):
    name = "cautious"

    def predict(self, horizon):
        return super().predict(round(1.5 * horizon))


vsmpc.ESTIMATORS.register("cautious", Cautious, "the paper's estimator, predicting 1.5 N steps ahead")
testing.check_estimator("cautious")

# %%
# A selection policy and a controller
# -----------------------------------
# A policy is ``name``, ``reset()`` and ``select(observation) -> target``. Earliest deadline first:
# the target whose uncertainty reaches its threshold soonest, kept until it is seen. Registered, it
# is a valid ``[controller] selection`` of a scenario file. A controller is a policy and a way to
# fly (``select`` and ``plan``); the baselines' full-speed flight takes any policy, so the
# controller ``edf`` is one line.
from vsmpc.controllers.full_speed import FullSpeedController  # noqa: E402


class EarliestDeadline:
    name = "edf"

    def reset(self):
        self.target = None

    def select(self, obs):
        if self.target is None or obs.seen[self.target]:
            deadline = (obs.thresholds - obs.uncertainty) / obs.uncertainty_growth
            self.target = int(np.argmin(deadline))
        return self.target


vsmpc.SELECTIONS.register("edf", lambda scenario: EarliestDeadline(), "earliest deadline first")
vsmpc.CONTROLLERS.register(
    "edf",
    lambda s, horizon, solver, sel: FullSpeedController(s, sel or EarliestDeadline()),
    "earliest deadline first at full speed",
)
testing.check_selection("edf")
testing.check_controller("edf")

# %%
# A robot model
# -------------
# A model is a description (:class:`~vsmpc.models.spec.ModelSpec`): its table (``read``,
# ``write``), its checks, its noise bound for (18) and (25), its log arrays, and ``build``, which
# gives the runtime object the world, the agent and the MPC use
# (:class:`~vsmpc.models.vehicle.RobotModel`). These point robots cannot drive faster than
# ``speed_max`` per axis: their law (8) saturates, and so must the MPC's prediction of them.


@dataclasses.dataclass(frozen=True)
class Saturated:
    speed_max: float


class SaturatedRobots(PointRobots):
    def control(self, desired, models, state=None):
        return np.clip(super().control(desired, models, state), -self.speed_max, self.speed_max)

    def predictor(self, horizon):
        def predict(robots_model, window, out=None, state=None):
            out = np.empty((horizon, *robots_model.shape)) if out is None else out
            r = robots_model
            for n in range(horizon):
                r = self.step(r, self.control(window[n], r))
                out[n] = r
            return out

        return predict


class _SaturatedSpec(BaseSpec):
    def read(self, table, *, trajectory, position, **common):
        return read_robot(table, self.name, trajectory, position, Saturated(table.number("speed_max", positive=True)))

    def write(self, record):
        return {**write_robot(record), "speed_max": record.settings.speed_max}

    def check(self, record, field, scenario):
        if not isinstance(record.settings, Saturated) or not record.settings.speed_max > 0:
            raise vsmpc.InputError(f"{field}.speed_max", getattr(record.settings, "speed_max", None), "must be > 0")

    def build(self, scenario):
        rs = scenario.robots
        robots = SaturatedRobots(
            scenario.tau,
            np.array([r.gain for r in rs]),
            np.array([r.position for r in rs], dtype=float),
            np.array([r.sigma for r in rs]),
            name="saturated",
        )
        object.__setattr__(robots, "speed_max", rs[0].settings.speed_max)
        return robots


vsmpc.ROBOT_MODELS.register(
    "saturated",
    _SaturatedSpec(kind="robot", name="saturated", summary="point robots whose speed saturates", keys=("speed_max",)),
)
paper = vsmpc.paper_scenario()
slow = paper.with_(
    robots=tuple(dataclasses.replace(r, model="saturated", settings=Saturated(0.25)) for r in paper.robots)
)
testing.check_model("robot", "saturated", slow)

# %%
# All of them together
# --------------------
# Each is now a name like the built-ins: the MPC with the new backend, the estimator and the policy,
# the new controller, and the paper's scenario with saturated robots.
runs = {
    "paper (dp)": dict(),
    "straight backend": dict(solver="straight"),
    "cautious estimator": dict(estimator="cautious"),
    "edf selection": dict(selection="edf"),
    "edf controller": dict(controller="edf"),
}
for label, options in runs.items():
    ms = [metrics(vsmpc.simulate(paper, seed=seed, **options)) for seed in SEEDS]
    print(
        f"{label:>20}: strict {sum(m['strict'] for m in ms)}/{len(ms)}, "
        f"median camera path {np.median([m['camera_distance'] for m in ms]):.1f} m"
    )
ms = [metrics(vsmpc.simulate(slow, seed=seed)) for seed in SEEDS]
print(
    f"{'saturated robots':>20}: strict {sum(m['strict'] for m in ms)}/{len(ms)}, median tracking error "
    f"{np.median([max(m['tracking_error_nominal']) for m in ms]):.3f} m"
)

# %%
# The saturated robots, seed 0: they lag behind their desired trajectories (dashed).
fig = top_view_figure(RunView.from_log(vsmpc.simulate(slow, seed=0)))
fig  # noqa: B018 (the value of a notebook cell is shown: this figure)
