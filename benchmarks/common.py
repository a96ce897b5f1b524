"""Shared helpers of the benchmarks: recorded closed-loop states, timing, statistics, tables, JSON.

States are recorded from a real closed loop: :func:`record` runs :func:`vsmpc.simulation.simulate`
with the default ``dp`` backend (seed 0 unless told; its loop is the ``qp`` loop to 1e-9 m/s)
through a controller that keeps, per step, the arguments of :meth:`MPCController.plan` (k, c_m,
r_im, selected target, desired window) and the plan it returned. Every benchmark replays those
states, so dp, qp and cobyla see the same inputs.

Timings use ``time.perf_counter_ns`` around one call; figures are medians and 99th percentiles
over all (state, repetition) samples, taken side by side in one process run (the machine is
shared: only ratios and comparisons within a run are meaningful).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.controllers import MPCController, Observation, shift
from vsmpc.scenario import Scenario, paper_scenario
from vsmpc.simulation import simulate
from vsmpc.solution import Solution
from vsmpc.trajectories import Circle

FloatArray = NDArray[np.float64]
RESULTS = Path(__file__).resolve().parent / "results"
SEED = 0


# ---------------------------------------------------------------------------------------- states
@dataclass(frozen=True)
class State:
    """The inputs of one MPC step of a recorded closed loop (copied), and the plan the loop applied."""

    obs: Observation
    target: int
    plan: FloatArray


class RecordingController(MPCController):
    """An :class:`MPCController` that keeps the arguments and the plan of every step."""

    def __init__(self, scenario: Scenario, horizon: int, solver: str = "dp", selection: Any = None) -> None:
        super().__init__(scenario, horizon, solver, selection=selection)
        self.states: list[State] = []

    def plan(self, obs: Observation, target: int) -> Solution:
        sol = super().plan(obs, target)
        copy = Observation(
            obs.k,
            np.array(obs.camera_model),
            np.array(obs.robots_model),
            np.array(obs.uncertainty),
            np.array(obs.uncertainty_predicted),
            np.array(obs.thresholds),
            np.array(obs.seen),
            np.array(obs.desired_window),
        )
        self.states.append(State(copy, int(target), np.array(sol.u)))
        return sol


class _Budget(Exception):
    """Raised from the progress callback to end a recording early."""


def record(
    scenario: Scenario,
    horizon: int,
    seed: int = SEED,
    steps: int | None = None,
    budget: float | None = None,
    min_states: int = 3,
    solver: str = "dp",
    selection: Any = None,
) -> list[State]:
    """The states of a real closed loop of ``scenario`` at horizon N (one per step), with ``solver``.

    With ``budget`` [s] the loop is cut after the first step (at least ``min_states``) that ends past
    the budget; the first steps are kept.
    """
    ctrl = RecordingController(scenario, horizon, solver, selection)
    start = time.perf_counter()

    def progress(k: int) -> None:
        if budget is not None and k + 1 >= min_states and time.perf_counter() - start > budget:
            raise _Budget

    try:
        simulate(scenario, horizon=horizon, seed=seed, steps=steps, controller=ctrl, progress=progress)
    except _Budget:
        pass
    return ctrl.states


def warm_of(states: Sequence[State], i: int) -> FloatArray | None:
    """The warm start the closed loop gave step ``i``: the previous plan shifted by one step."""
    return None if i == 0 else shift(states[i - 1].plan)


def plan_state(ctrl: MPCController, states: Sequence[State], i: int) -> Solution:
    """One controller step (update + solve + checks) on the recorded state ``i``, with its warm start."""
    st = states[i]
    ctrl.previous = None if i == 0 else states[i - 1].plan
    return ctrl.plan(st.obs, st.target)


def subset(n_states: int, count: int) -> list[int]:
    """``count`` evenly spaced state indices out of ``n_states`` (all of them if fewer)."""
    if count >= n_states:
        return list(range(n_states))
    return sorted({round(float(x)) for x in np.linspace(0, n_states - 1, count)})


# ---------------------------------------------------------------------------------------- scenarios
def spread_scenario(n_robots: int, spacing: float = 0.6) -> Scenario:
    """The paper's scenario with ``n_robots`` copies of its two circles, pair p shifted on a grid.

    Robot 2p+q is the paper's robot q (same σ, gain, circle) shifted by ``spacing`` · (column, row)
    of pair p on a square grid, so that the copies are distinct targets spread over the plane.
    """
    base = paper_scenario()
    pairs = math.ceil(n_robots / 2)
    cols = math.ceil(math.sqrt(pairs))
    robots = []
    for i in range(n_robots):
        p, q = divmod(i, 2)
        dx, dy = spacing * (p % cols), spacing * (p // cols)
        r = base.robots[q]
        traj = r.trajectory
        assert isinstance(traj, Circle)
        circle = Circle(
            centre=(traj.centre[0] + dx, traj.centre[1] + dy),
            radius=traj.radius,
            angular_speed=traj.angular_speed,
            direction=traj.direction,
            phase=traj.phase,
        )
        robots.append(
            type(r)(position=(r.position[0] + dx, r.position[1] + dy), sigma=r.sigma, gain=r.gain, trajectory=circle)
        )
    return base.with_(name=f"paper-x{n_robots}", robots=tuple(robots))


# ---------------------------------------------------------------------------------------- timing
def timed(fn: Callable[..., Any], *args: Any) -> tuple[float, Any]:
    """(seconds, result) of one call ``fn(*args)``."""
    t0 = time.perf_counter_ns()
    out = fn(*args)
    return (time.perf_counter_ns() - t0) * 1e-9, out


@dataclass
class Stats:
    """Median, p99, min and count of a sample of times [s]."""

    median: float
    p99: float
    minimum: float
    count: int
    samples: list[float] = field(default_factory=list, repr=False)

    @classmethod
    def of(cls, samples: Sequence[float] | FloatArray) -> Stats:
        a = np.asarray(samples, dtype=float)
        return cls(float(np.median(a)), float(np.percentile(a, 99)), float(a.min()), int(a.size))

    def to_dict(self) -> dict[str, float | int]:
        return {"median_s": self.median, "p99_s": self.p99, "min_s": self.minimum, "count": self.count}


def fit_exponent(x: Sequence[float], y: Sequence[float]) -> float:
    """Slope of log y against log x (least squares): y ~ x^slope."""
    lx, ly = np.log(np.asarray(x, dtype=float)), np.log(np.asarray(y, dtype=float))
    return float(np.polyfit(lx, ly, 1)[0])


def fmt_time(seconds: float) -> str:
    """A time with a unit that keeps 3 significant digits (µs, ms or s)."""
    if not math.isfinite(seconds):
        return "-"
    if seconds < 1e-3:
        return f"{seconds * 1e6:.1f} µs"
    if seconds < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]], title: str = "") -> str:
    """A plain-text table, columns right-aligned except the first."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]

    def line(r: list[str]) -> str:
        cols = (c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))
        return "  ".join(cols).rstrip()

    out = [title] if title else []
    out += [line(cells[0]), "  ".join("-" * w for w in widths)]
    out += [line(r) for r in cells[1:]]
    return "\n".join(out)


# ---------------------------------------------------------------------------------------- CLI, JSON
def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--quick", action="store_true", help="a fast smoke run (fewer states and repetitions)")
    p.add_argument("--json", type=Path, default=None, help="also write the results to this JSON file")
    return p


def main(name: str, doc: str, run: Callable[[bool], Any], report: Callable[[Any], str]) -> None:
    """The command line of one benchmark script: ``--quick``, ``--json FILE``; prints its tables."""
    args = parser(doc.splitlines()[0]).parse_args()
    print(load_line("start"), flush=True)
    res = run(args.quick)
    print(report(res))
    print(load_line("end"))
    if args.json:
        write_json(args.json, {"machine": machine(), name: res})


def load_line(when: str) -> str:
    """The machine's load averages (1, 5, 15 min) and core count, printed with every benchmark's figures."""
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:
        return f"load at {when}: unknown"
    return f"load at {when}: {one:.2f} {five:.2f} {fifteen:.2f} (1/5/15 min) on {os.cpu_count()} cores"


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    try:
        load = list(os.getloadavg())
    except OSError:
        load = []
    return {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "load_average_at_start": load,
        "note": "2 cores, shared with other jobs: compare figures within one run only",
    }


def write_json(path: Path, payload: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, default=_default) + "\n", encoding="utf-8")


def _default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Stats):
        return obj.to_dict()
    raise TypeError(f"not JSON serialisable: {type(obj)}")


def now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
