"""The prediction horizon N, eqs (27)–(28), with d_max from the trajectories themselves.

(27): N ≥ d_max / (τ u_cmin), u_cmin = min(``|u_c⁻|``, ``|u_c⁺|``) over both axes; we take the smallest
such integer.

d_max, eq. (31), is the longest path the camera may have to fly to correct the models. The paper
derives it by hand for its two circles, (31)–(33): d_max = d_m + d_r, with d_m the largest distance
from the landmark to a robot's path and d_r the largest distance between the two robots' paths.
We compute the same two legs numerically for any trajectories and any number of robots:

- each robot's *reachable set* is its desired path sampled over one period (over the whole run,
  t ∈ [0, (K+N) τ], when it does not repeat);
- d_m = max_i max_{p on path i} ``|p − m|`` (the landmark's leg, to the farthest robot),
  d_r = max_{i<j} max_{p on i, q on j} ``|p − q|`` (the longest robot-to-robot leg; 0 for one robot);
- each leg departs from where the camera may be while it dwells on a target: within the box (21)
  of the selected target, a square of half-width w = max(``|s_min − δ⁻|``, ``|s_max + δ⁻|``) per axis,
  so each leg is widened by √2 w (w = 0 for the paper's δ⁻ = −s_max); when the MPC chooses the
  altitude, w is the widest over the altitude range (the box at h is s_min(h) − δ⁻ … s_max(h) + δ⁻);
- d_max = (d_m + √2 w) + (d_r + √2 w).

For the paper's circles this equals (31)–(33), 1.7403 m, N = 22, up to the sampling error
(≤ R (1 − cos(π/S)) per end with S samples per path; S = 1440 up to 3 robots: 5e-7 m for
R = 0.2 m, S = 360 beyond: 8e-6 m).

The camera model counts the steps of (27) (:meth:`~vsmpc.models.spec.CameraSpec.crossing`): d_max /
(τ u_cmin) for the paper's camera; a double-integrator camera (docs/interpretation.md §13), which
cannot fly at u_cmin at once, counts the least number of steps that carries it across d_max from
rest; ``n_ratio`` is that count.

(28) is printed as N ≥ min_j Nmin_j, which the paper's own N = 22 < 34.19 contradicts; its
argument needs the camera to arrive before the drift exceeds ``|δ⁻|``, i.e. **N ≤ min_j Nmin_j**
(docs/interpretation.md §6). We report both readings and check the corrected one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.layout import target_name
from vsmpc.models import CAMERA_MODELS
from vsmpc.models.camera import slowest_speed
from vsmpc.scenario import MAX_HORIZON, Scenario
from vsmpc.trajectories import Circle
from vsmpc.uncertainty import thresholds

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Leg:
    """A leg of d_max between targets ``a`` and ``b`` (0 the landmark, i robot i) [m]."""

    a: int
    b: int
    distance: float

    def describe(self) -> str:
        return f"{target_name(self.a)} -> {target_name(self.b)}"


@dataclass(frozen=True)
class HorizonReport:
    """Everything `vsmpc horizon` prints.

    Attributes:
        d_max: longest camera path d_max [m], eq. (31), computed numerically.
        d_m: the landmark's leg (33) [m]; d_r: the robots' leg (32) [m] (with the widening).
        leg_m, leg_r: which targets give d_m and d_r.
        d_max_closed_form: (31)–(33) by hand when every robot is on a circle, else None.
        u_cmin: slowest camera speed bound [m/s], eq. (27).
        n_ratio: d_max / (τ u_cmin), real-valued.
        n_auto: N from (27), the smallest integer ≥ n_ratio.
        n_min: Nmin_j, eqs (25)–(26); p_max: p_max_j, eq. (23).
        horizon: the N the scenario uses (n_auto when "auto").
        printed_check: (28) as printed, N ≥ min Nmin_j.
        corrected_check: (28) corrected, N ≤ min Nmin_j.
        span: the largest distance on one axis between two targets' positions [m]; above
            s_max + δ⁺ the δ⁺ boxes (21) of the non-selected targets cannot all hold while the
            camera looks at the selected one.
        widening: √2 w, how much each leg of d_max is widened by the box (21) [m], over the whole
            altitude range when the MPC chooses the altitude (:func:`widening`).
    """

    d_max: float
    d_m: float
    d_r: float
    leg_m: Leg
    leg_r: Leg | None
    d_max_closed_form: float | None
    u_cmin: float
    n_ratio: float
    n_auto: int
    n_min: tuple[float, ...]
    p_max: tuple[float, ...]
    horizon: int
    printed_check: bool
    corrected_check: bool
    span: float = 0.0
    widening: float = 0.0


def d_max_circles(s: Scenario) -> float | None:
    """(31)–(33) by hand, generalised to N_r circles; None if some robot is not on a circle."""
    circles = [r.trajectory for r in s.robots]
    if not all(isinstance(c, Circle) for c in circles):
        return None
    cs = [c for c in circles if isinstance(c, Circle)]
    d_r = max((a.radius + b.radius + math.dist(a.centre, b.centre) for a, b in combinations(cs, 2)), default=0.0)
    d_m = max(c.radius + math.dist(c.centre, s.landmark) for c in cs)
    return d_m + d_r


def reachable_sets(s: Scenario, horizon: int, samples: int | None = None) -> list[FloatArray]:
    """Each robot's desired path sampled over a period (or the run), (S, 2) per robot."""
    if samples is None:
        samples = 1440 if s.n_robots <= 3 else 360
    out = []
    for r in s.robots:
        period = r.trajectory.period
        if period is not None and period == 0:
            t = np.zeros(1)
        elif period is not None:
            t = np.linspace(0.0, period, samples, endpoint=False)
        else:
            t = np.linspace(0.0, (s.steps + horizon) * s.tau, samples)
        pts = r.trajectory.position(t)
        corners = getattr(r.trajectory, "points", None)  # a polyline's vertices, which sampling may miss
        out.append(pts if corners is None else np.vstack([pts, np.asarray(corners, dtype=float)]))
    return out


def _farthest(a: FloatArray, b: FloatArray) -> float:
    """max_{p ∈ a, q ∈ b} ``|p − q|``."""
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return float(math.sqrt(max(float(d2.max()), 0.0)))


def view_states(s: Scenario) -> list[dict[str, float]]:
    """The sensor's states at the ends of their ranges: ``[{}]`` for a fixed field of view; for a camera
    whose altitude the MPC chooses, the altitudes h_min, h(t0) and h_max (a state ``x`` of the sensor
    model ranges over its ``x_min`` … ``x_max``)."""
    from vsmpc.models import sensor_model

    sensor = sensor_model(s)
    start = sensor.start_state()
    out = [dict(start)]
    for name in start:
        for end in ("min", "max"):
            value = getattr(sensor, f"{name}_{end}", None)
            if value is not None:
                out.append({**start, name: float(value)})
    return out


def views(s: Scenario) -> tuple[tuple[tuple[float, float], tuple[float, float]], ...]:
    """(s_min, s_max) [m] at each of :func:`view_states` (the scenario's own for a fixed view)."""
    from vsmpc.models import sensor_model

    sensor = sensor_model(s)
    out = []
    for state in view_states(s):
        lo, hi = sensor.fov(state) if state else (s.sensor.fov_min, s.sensor.fov_max)
        out.append(((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))))
    return tuple(out)


def box_half_width(s: Scenario) -> float:
    """w, the half-width of the selected target's box (21) per axis, the widest over the sensor's states
    (:func:`view_states`): the box at altitude h is s_min(h) − δ⁻ … s_max(h) + δ⁻ (0 when δ⁻ = −s_max)."""
    dm = s.tolerance.delta_minus
    return max(max(abs(a - dm), abs(b + dm)) for lo, hi in views(s) for a, b in zip(lo, hi, strict=True))


def widening(s: Scenario) -> float:
    """√2 w, w the half-width of the selected target's box (21) (:func:`box_half_width`), over the whole
    altitude range when the MPC chooses the altitude."""
    return math.sqrt(2.0) * box_half_width(s)


_D_MAX: dict[tuple[object, ...], tuple[float, Leg, Leg | None]] = {}
"""d_max by what it depends on (the paths, the run's length, the landmark, the box (21)): the cells of a
sweep that differ in other fields (noise, gains, settings) share it; at most 4096 entries."""


def d_max_numeric(s: Scenario, horizon: int) -> tuple[float, Leg, Leg | None]:
    """d_max (31) for any trajectories, with the legs that give it (see module docstring)."""
    key = (
        tuple(r.trajectory for r in s.robots),
        s.steps,
        s.tau,
        horizon,
        s.landmark,
        views(s),
        s.tolerance.delta_minus,
    )
    hit = _D_MAX.get(key)
    if hit is None:
        if len(_D_MAX) >= 4096:
            _D_MAX.clear()
        hit = _D_MAX[key] = _d_max_numeric(s, horizon)
    return hit


def _span(s: Scenario, horizon: int) -> float:
    """The largest distance on one axis between the landmark and the paths [m] (shared as d_max is)."""
    key = ("span", tuple(r.trajectory for r in s.robots), s.steps, s.tau, horizon, s.landmark)
    hit = _SPAN.get(key)
    if hit is None:
        if len(_SPAN) >= 4096:
            _SPAN.clear()
        pts = np.vstack([np.asarray(s.landmark, dtype=float)[None], *reachable_sets(s, horizon)])
        hit = _SPAN[key] = float(np.max(pts.max(axis=0) - pts.min(axis=0)))
    return hit


_SPAN: dict[tuple[object, ...], float] = {}


def _d_max_numeric(s: Scenario, horizon: int) -> tuple[float, Leg, Leg | None]:
    sets = reachable_sets(s, horizon)
    m = np.asarray(s.landmark, dtype=float)[None]
    wide = widening(s)
    leg_m = max((Leg(0, i + 1, _farthest(m, p) + wide) for i, p in enumerate(sets)), key=lambda g: g.distance)
    leg_r = max(
        (Leg(i + 1, j + 1, _farthest(sets[i], sets[j]) + wide) for i, j in combinations(range(len(sets)), 2)),
        key=lambda g: g.distance,
        default=None,
    )
    return leg_m.distance + (leg_r.distance if leg_r else 0.0), leg_m, leg_r


def u_cmin(s: Scenario) -> float:
    """min(``|u_cx⁻|``, ``|u_cy⁻|``, ``|u_cx⁺|``, ``|u_cy⁺|``) [m/s], eq. (27)."""
    return slowest_speed(s.camera)


@lru_cache(maxsize=128)
def report(s: Scenario) -> HorizonReport:
    """The horizon analysis of a scenario (cached: scenarios are immutable)."""
    speed = u_cmin(s)
    if speed <= 0:
        raise InputError("camera.velocity_min", s.camera.velocity_min, "(27) needs a non-zero speed bound")
    # the run length enters only for paths that do not repeat; use the scenario's horizon or a guess
    guess = s.horizon if isinstance(s.horizon, int) else 0
    d_max, leg_m, leg_r = d_max_numeric(s, guess)
    span = _span(s, guess)
    ratio = CAMERA_MODELS.get(s.camera.model).crossing(s.camera, s.tau, d_max)
    if not (math.isfinite(d_max) and math.isfinite(ratio) and math.isfinite(span)):
        raise InputError(
            "scenario", f"d_max = {d_max}", "the horizon rule (27) is not finite: positions, speeds or tau out of scale"
        )
    n_auto = max(1, math.ceil(ratio - 1e-9))
    if s.horizon == "auto" and n_auto > MAX_HORIZON:
        raise InputError("simulation.horizon", "auto", f"(27) gives N = {n_auto}, more than {MAX_HORIZON}")
    th = thresholds(s)
    horizon = n_auto if s.horizon == "auto" else int(s.horizon)
    smallest = float(th.n_min.min())
    return HorizonReport(
        d_max=d_max,
        d_m=leg_m.distance,
        d_r=leg_r.distance if leg_r else 0.0,
        leg_m=leg_m,
        leg_r=leg_r,
        d_max_closed_form=d_max_circles(s),
        u_cmin=speed,
        n_ratio=ratio,
        n_auto=n_auto,
        n_min=tuple(float(v) for v in th.n_min),
        p_max=tuple(float(v) for v in th.p_max),
        horizon=horizon,
        printed_check=horizon >= smallest,
        corrected_check=horizon <= smallest,
        span=span,
        widening=widening(s),
    )


def resolve(s: Scenario) -> int:
    """The horizon N a run uses: the scenario's, or (27) when it is "auto"."""
    return report(s).n_auto if s.horizon == "auto" else int(s.horizon)
