"""Schedulability: can the camera see every target again before its uncertainty crosses its threshold?

A run is strict when no p_j passes p_max_j, i.e. when every target is seen again at most D_j steps after
its last sighting (its *revisit deadline*), while the camera needs steps to fly between targets.
:func:`check` gives two conditions (docs/interpretation.md §17 derives them):

- a **necessary** one, from *lower* bounds of the legs (the speed bounds (16), the widest view, the robots
  anywhere within the success distance of their nominal closed loop) and an *upper* bound of D_j: (a)
  the pairwise bound, a round trip L(i,j) + L(j,i) ≤ min(D_i, D_j), and (b) the utilisation bound
  Σ_j m_j/D_j ≤ 1, m_j the least leg into j, each in the form that binds a run of K steps. If it fails,
  no policy has a strict run.
- a **sufficient** one, in an abstract model: every sighting happens when the camera arrives, the camera
  flies the legs' *upper* bounds (the camera model's ``leg_steps`` plus the look-ahead's settle, in whole
  steps) and the deadlines are *lower* bounds. A schedule (a short tour repeated, or the earliest
  deadline or the least laxity first) is flown from c(t0) and p_j(t0) with each leg's bound over the
  run until its state (current target, steps left to every deadline) repeats: the cycle then keeps
  every deadline for ever. Else it is flown over the K steps with the legs of each departure (robots on
  their nominal loops). A deadline missed by all is "not shown schedulable", not a proof of infeasibility.

D_j = ⌊(p_max_j − p_after_j)/g_j⌋ + 1 from the scenario's estimator: its ``thresholds``, its per-step
``growth`` g_j and its value p_after_j right after a sighting; exact for the paper's estimator.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.layout import target_name
from vsmpc.scenario import Scenario
from vsmpc.schedules import RULES, motion, sufficient
from vsmpc.schedules import deadline as revisit_deadline

__all__ = ["RULES", "WINDOW", "Schedulability", "check", "warning"]

FloatArray = NDArray[np.float64]
_EPS = 1e-9
_PAD = 400
"""Steps of the paths beyond the run, for the legs of its last departures."""
WINDOW = 5000
"""At most this many steps of a run are analysed (a strict run's first steps are a strict run too)."""


@dataclass(frozen=True)
class Schedulability:
    """What :func:`check` found (targets j = 0 the landmark, i robot i; legs and deadlines in steps).

    Attributes:
        estimator: the estimator whose uncertainties and thresholds define strict; steps: K (at most
            :data:`WINDOW`: the first steps of a longer run).
        thresholds: its p_max_j [m²]; growth: its g_j per unseen step [m²].
        after_sighting: (least, largest) p_j right after a sighting [m²].
        deadline: D_j, an upper bound of the steps between two sightings in a strict run (necessary).
        deadline_low: a lower bound of it (sufficient); first_deadline_low: of the first sighting, from p_j(t0).
        leg_min: lower bounds L(i, j) from a sighting of i to one of j (real-valued).
        leg_max: upper bounds over the run (whole steps, settle included); first_leg_max: from c(t0).
        utilisation: Σ_j min(m_j/D_j, 1); utilisation_limit: what K steps allow, 1 + (2 Σ_j m_j − 1)/K.
        necessary_holds: no bound refuses a run of K steps; long_run_holds: nor a run of any length.
        violated: the violated bound in words ("" when both hold).
        sufficient_holds: a schedule keeps every deadline: ``periodic`` a cycle for ever (``cycle`` its
            targets once round, ``period`` [steps], ``lead_in`` the visits before it, ``gaps`` each target's
            longest gap in it, 0 when not in it), else ``schedule``, the (target, step) visits of the run.
        sensor_state: the sensor state held for the schedule (an altitude; empty for a fixed view).
        reason: why it is not shown schedulable ("" when it is).
    """

    estimator: str
    steps: int
    thresholds: tuple[float, ...]
    growth: tuple[float, ...]
    after_sighting: tuple[tuple[float, ...], tuple[float, ...]]
    deadline: tuple[float, ...]
    deadline_low: tuple[float, ...]
    first_deadline_low: tuple[float, ...]
    leg_min: tuple[tuple[float, ...], ...]
    leg_max: tuple[tuple[int, ...], ...]
    first_leg_max: tuple[int, ...]
    utilisation: float
    utilisation_limit: float
    necessary_holds: bool
    long_run_holds: bool
    violated: str
    sufficient_holds: bool
    periodic: bool
    cycle: tuple[int, ...]
    period: int
    lead_in: int
    gaps: tuple[int, ...]
    schedule: tuple[tuple[int, int], ...]
    sensor_state: tuple[tuple[str, float], ...]
    reason: str


def _estimator(s: Scenario, sigma_s: float, steps: int) -> tuple[str, FloatArray, FloatArray, FloatArray, FloatArray]:
    """(name, p_max_j, g_j (lower; upper), p_j(t0), the least p_j after a sighting) of the scenario's estimator."""
    from vsmpc.estimators import make_estimator
    from vsmpc.estimators.kalman_joint import JointKalmanEstimator
    from vsmpc.messages import Measurement
    from vsmpc.models import camera_model, robot_model
    from vsmpc.uncertainty import sigmas

    cam, rob = camera_model(s), robot_model(s)
    est = make_estimator(s.estimator.kind, s, cam, rob)
    est.reset()
    p0 = np.array(est.uncertainty, dtype=float)
    growth = np.asarray(getattr(est, "growth", s.tau**2 * sigmas(s) ** 2), dtype=float)
    low = growth.copy()
    if isinstance(est, JointKalmanEstimator):  # its λ_max of P + Q grows by at least λ_min(Q) (Weyl)
        low[1:] = est.process[0, 0] + np.linalg.eigvalsh(est.robots.process_covariance(est.known))[:, 0]
    # every target seen at every step at the least σ_s: the most a run can know (the covariance is monotone)
    n = s.n_robots + 1
    values = np.concatenate([(cam.start - np.asarray(s.landmark))[None], rob.start - cam.start])
    truth = {"camera": cam.start.copy(), "robots": rob.start.copy()}
    best = np.full(n, np.inf)
    for _ in range(steps):
        est.correct(Measurement(values.copy(), np.ones(n, dtype=bool), sigma_s, {}, truth))
        now = np.asarray(est.uncertainty, dtype=float)
        if np.all(now >= best * (1 - 1e-12)):
            break
        best = np.minimum(best, now)
        est.propagate(np.zeros(2), np.zeros((n - 1, 2)))
    return est.name, np.asarray(est.thresholds, dtype=float), np.vstack([low, growth]), p0, best


def _views(s: Scenario) -> list[tuple[dict[str, float], FloatArray, FloatArray, float]]:
    """At each end of the sensor's range (:func:`vsmpc.horizon.view_states`): (the state, half the view h,
    h less the half-width |h + δ⁻| of the box (21) the camera dwells in, σ_s)."""
    from vsmpc.horizon import view_states
    from vsmpc.models import sensor_model

    sensor, out = sensor_model(s), []
    for state in view_states(s):
        lo, hi = sensor.fov(state) if state else (s.sensor.fov_min, s.sensor.fov_max)
        half = (np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)) / 2
        m = sensor.measure(np.zeros(2), np.zeros((s.n_robots, 2)), np.zeros((s.n_robots + 1, 2)), state)
        box = half - np.abs(half + s.tolerance.delta_minus)
        out.append((state, half, box, s.sensor.sigma if m.sigma is None else float(m.sigma)))
    return out


def _positions(s: Scenario, length: int) -> list[FloatArray]:
    """Each target's viewpoint at steps 0 … length−1 ((1, 2) for the landmark), a robot's on its nominal loop."""
    from vsmpc.controllers.base import Viewpoints
    from vsmpc.dynamics import desired_table
    from vsmpc.models import robot_model

    v = Viewpoints.from_scenario(s)
    nominal = robot_model(s).nominal(desired_table(tuple(r.trajectory for r in s.robots), s.tau, length))
    return [v.landmark[None].copy(), *(nominal[:, i] - v.centre for i in range(s.n_robots))]


def _least_legs(points: list[FloatArray], reach: FloatArray, margin: FloatArray, step: FloatArray) -> FloatArray:
    """L(i, j), the least over the run's steps t of max_a (|gap_a(t)| − reach_a − margins)⁺ / (step_a + δ_j,a):
    from a sighting of i at t, the camera covers at most step_a a step while j moves at most δ_j,a."""
    n, move = len(points), motion(points)
    full = [np.broadcast_to(p, points[-1].shape) for p in points]
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i != j:
                gap = np.maximum(np.abs(full[j] - full[i]) - (reach + margin[i] + margin[j]), 0.0)
                out[i, j] = float((gap / (step + move[j])).max(axis=1).min())
    return out


def _necessary(leg_min: FloatArray, deadline: FloatArray, k: int) -> dict[str, Any]:
    """The bounds (a) and (b) in K steps and in a long run, and the violated one in words."""
    n = len(deadline)
    least = np.array([min((leg_min[i, j] for i in range(n) if i != j), default=0.0) for j in range(n)])
    with np.errstate(divide="ignore", invalid="ignore"):
        util = float(np.where(np.isfinite(deadline), np.minimum(least / deadline, 1.0), 0.0).sum())
    limit = 1.0 + (2 * float(least.sum()) - 1) / k
    pairs = []
    for i in range(n):
        for j in range(n):
            trip = leg_min[i, j] + leg_min[j, i]
            if i != j and trip > deadline[i]:
                needs = 2 * deadline[i] + deadline[j] - 1  # the run length from which it binds
                text = (
                    f"pairwise bound: {target_name(i)} and {target_name(j)} are at least {leg_min[i, j]:.1f} + "
                    f"{leg_min[j, i]:.1f} = {trip:.1f} steps of flight apart both ways, more than "
                    f"{target_name(i)}'s revisit deadline D = {deadline[i]:.0f} steps"
                )
                pairs.append(
                    (k >= needs, trip / deadline[i], text + ("" if k >= needs else f" (binds from {needs:.0f} steps)"))
                )
    binding = max(pairs, default=(False, 0.0, ""))
    words = f"utilisation bound: the legs into the targets alone take sum_j m_j/D_j = {util:.3f} of the camera's time"
    if binding[0]:
        words = binding[2]
    elif util > limit:
        words += f", more than {limit:.3f} in {k} steps"
    elif pairs:
        words = binding[2]
    elif util > 1.0:
        words += f", more than 1 in a long run (not in {k} steps)"
    else:
        words = ""
    return {
        "utilisation": util,
        "utilisation_limit": limit,
        "necessary_holds": not binding[0] and util <= limit,
        "long_run_holds": not pairs and util <= 1.0,
        "violated": words,
    }


@lru_cache(maxsize=64)
def check(s: Scenario, steps: int | None = None) -> Schedulability:
    """Both conditions for a run of ``steps`` K (the scenario's by default; at most its first :data:`WINDOW`
    steps are analysed, and the paths are taken to repeat beyond); cached, scenarios are immutable."""
    from vsmpc.results import SUCCESS_DISTANCE

    k = min(s.steps if steps is None else int(steps), WINDOW)
    views = _views(s)
    sig = [v[3] for v in views]
    name, p_max, growth, p0, after_low = _estimator(s, min(sig), k)
    deadline = revisit_deadline(p_max, after_low, growth[0], up=True)
    points = _positions(s, k + _PAD)
    speed = np.maximum(-np.asarray(s.camera.velocity_min, dtype=float), np.asarray(s.camera.velocity_max, dtype=float))
    margin = np.array([0.0] + [SUCCESS_DISTANCE] * s.n_robots)  # a strict run is a success: robots that near
    reach = 2 * (np.max([v[1] for v in views], axis=0) + 4 * max(sig))  # the widest view, at both ends, + 4σ_s
    leg_min = _least_legs([p[:k] for p in points], reach, margin, s.tau * speed)
    found = None
    for view in views:  # each end of the sensor's range held for the run, the start state first
        attempt = sufficient(s, points, k, (p_max, p0, growth[1]), view)
        found = found or attempt
        if attempt["sufficient_holds"]:
            found = attempt
            break
    assert found is not None
    return Schedulability(
        estimator=name,
        steps=k,
        thresholds=tuple(float(v) for v in p_max),
        growth=tuple(float(v) for v in growth[1]),
        deadline=tuple(float(v) for v in deadline),
        leg_min=tuple(tuple(float(v) for v in row) for row in leg_min),
        **{**found, "after_sighting": (tuple(float(v) for v in after_low), found["after_sighting"])},
        **_necessary(leg_min, deadline, k),
    )


def warning(s: Scenario, steps: int | None = None) -> str | None:
    """The line ``vsmpc run`` and ``vsmpc sweep`` print when the necessary condition fails, else None (never
    an error: a test that cannot run says so in the line)."""
    try:
        r = check(s, steps)
    except Exception as exc:  # the test must not stop a run
        return f"the schedulability test could not run ({type(exc).__name__}: {exc})"
    if r.necessary_holds:
        return None
    return f"no schedule can keep every target within its threshold (docs/interpretation.md §17): {r.violated}"
