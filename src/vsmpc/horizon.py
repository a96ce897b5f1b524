"""The prediction horizon N, eqs (27)–(28), with d_max from (31)–(33).

(27): N ≥ d_max / (τ u_cmin), u_cmin = min(|u_c⁻|, |u_c⁺|) over both axes; we take the smallest
such integer. d_max is (31)–(33) generalised to any number of circles: d_r is the largest
R_i + R_j + |C_i − C_j| over pairs of robots (0 for one robot), d_m the largest R_i + |C_i − m|,
d_max = d_m + d_r. For the paper's two circles this is exactly (31)–(33): 1.7403 m, N = 22.

(28) is printed as N ≥ min_j Nmin_j, which the paper's own N = 22 < 34.19 contradicts; its
argument needs the camera to arrive before the drift exceeds |δ⁻|, i.e. **N ≤ min_j Nmin_j**
(NOTES). We report both readings and check the corrected one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

from vsmpc.errors import InputError
from vsmpc.scenario import Scenario
from vsmpc.trajectories import Circle
from vsmpc.uncertainty import thresholds


@dataclass(frozen=True)
class HorizonReport:
    """Everything `vsmpc horizon` prints.

    Attributes:
        d_max: longest camera path d_max [m], eq. (31).
        d_r: eq. (32) [m]; d_m: eq. (33) [m].
        u_cmin: slowest camera speed bound [m/s], eq. (27).
        n_ratio: d_max / (τ u_cmin), real-valued.
        n_auto: N from (27), the smallest integer ≥ n_ratio.
        n_min: Nmin_j, eqs (25)–(26); p_max: p_max_j, eq. (23).
        horizon: the N the scenario uses (n_auto when "auto").
        printed_check: (28) as printed, N ≥ min Nmin_j.
        corrected_check: (28) corrected, N ≤ min Nmin_j.
    """

    d_max: float
    d_r: float
    d_m: float
    u_cmin: float
    n_ratio: float
    n_auto: int
    n_min: tuple[float, ...]
    p_max: tuple[float, ...]
    horizon: int
    printed_check: bool
    corrected_check: bool


def d_max_circles(s: Scenario) -> tuple[float, float, float]:
    """(d_max, d_r, d_m) by (31)–(33) for robots on circles."""
    circles = []
    for i, r in enumerate(s.robots):
        if not isinstance(r.trajectory, Circle):
            raise InputError(f"robots[{i}].trajectory.kind", r.trajectory.kind, "(31)-(33) need circles")
        circles.append(r.trajectory)
    d_r = max(
        (a.radius + b.radius + math.dist(a.centre, b.centre) for a, b in combinations(circles, 2)),
        default=0.0,
    )
    d_m = max(c.radius + math.dist(c.centre, s.landmark) for c in circles)
    return d_m + d_r, d_r, d_m


def u_cmin(s: Scenario) -> float:
    """min(|u_cx⁻|, |u_cy⁻|, |u_cx⁺|, |u_cy⁺|) [m/s], eq. (27)."""
    return min(abs(v) for v in (*s.camera.velocity_min, *s.camera.velocity_max))


def report(s: Scenario) -> HorizonReport:
    d_max, d_r, d_m = d_max_circles(s)
    speed = u_cmin(s)
    if speed <= 0:
        raise InputError("camera.velocity_min", s.camera.velocity_min, "(27) needs a non-zero speed bound")
    ratio = d_max / (s.tau * speed)
    n_auto = max(1, math.ceil(ratio - 1e-9))
    th = thresholds(s)
    horizon = n_auto if s.horizon == "auto" else s.horizon
    smallest = float(th.n_min.min())
    return HorizonReport(
        d_max=d_max,
        d_r=d_r,
        d_m=d_m,
        u_cmin=speed,
        n_ratio=ratio,
        n_auto=n_auto,
        n_min=tuple(float(v) for v in th.n_min),
        p_max=tuple(float(v) for v in th.p_max),
        horizon=horizon,
        printed_check=horizon >= smallest,
        corrected_check=horizon <= smallest,
    )


def resolve(s: Scenario) -> int:
    """The horizon N a run uses: the scenario's, or (27) when it is "auto"."""
    return report(s).n_auto if s.horizon == "auto" else int(s.horizon)
