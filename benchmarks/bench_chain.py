"""The chain solver alone (``dp_axis``): the heap form against the former sorted-array form, side by side.

Problems: (a) *paper* — per-axis problems of real closed loops of the paper's scenario (``dp``,
seed 0, ``STEPS`` steps recorded per horizon, benchmarks/common.py), built by
:meth:`MPCProblem.update` exactly as the backend sees them (both axes, the non-selected boxes
when ``others_active`` says so); (b) *synthetic* — h = 2(N_r+1) with N_r = 2, W = 1e3·h, targets
moving by a random walk of 1 m/s, the selected box 0.5 m wide around one, the others' box
(inverted when they conflict) around the other two, d = ±τ u_max with τ = 0.04, u_max = 3 m/s.
Each problem is solved ``REPS`` times by each solver, alternating; the figure is the median over
all (problem, repetition) samples, per call. The old solver is the copy kept as the tests' oracle
(tests/chain_reference.py). The growth exponent is the least-squares slope of log(median) on
log(N) over N ≥ 200. Run: ``.venv/bin/python benchmarks/bench_chain.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import common
from vsmpc.backends import chain
from vsmpc.controllers import MPCController
from vsmpc.scenario import paper_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import chain_reference  # the former solver, the tests' oracle

HORIZONS = (22, 200, 400, 1600)
STEPS, REPS, SYNTHETIC = 30, 20, 30
QUICK = {"steps": 8, "reps": 5, "synthetic": 8}
TAU, U_MAX = 0.04, 3.0


def paper_problems(horizon: int, steps: int) -> list[tuple[Any, ...]]:
    """The per-axis argument tuples of ``dp_axis`` (without workspace and output) of a recorded loop."""
    s = paper_scenario()
    p = MPCController(s, horizon, "dp").problem
    out = []
    for st in common.record(s, horizon, steps=steps):
        o = st.obs
        d = p.update(o.k, o.camera_model, o.robots_model, st.target, o.desired_window, state=o.known)
        for ax in (0, 1):
            out.append(
                (
                    float(p.hessian),
                    np.ascontiguousarray(d.linear[:, ax]),
                    float(p.weight),
                    np.ascontiguousarray(d.lower[d.selected][:, ax]),
                    np.ascontiguousarray(d.upper[d.selected][:, ax]),
                    np.ascontiguousarray(d.others_lower[:, ax]),
                    np.ascontiguousarray(d.others_upper[:, ax]),
                    bool(d.others_active[ax]),
                    float(d.camera_model[ax]),
                    p.tau * float(p.u_min[ax]),
                    p.tau * float(p.u_max[ax]),
                )
            )
    return out


def synthetic_problems(horizon: int, count: int, seed: int = 0) -> list[tuple[Any, ...]]:
    """Random problems of realistic magnitudes (see the module docstring)."""
    rng = np.random.default_rng(seed)
    n_r, h = 2, 6.0
    w = 1e3 * h
    out = []
    for _ in range(count):
        start = rng.uniform(-3.0, 3.0, n_r + 1)
        targets = start + np.cumsum(rng.normal(0.0, 1.0 * TAU, (horizon, n_r + 1)), axis=0)
        f = -2.0 * targets.sum(axis=1)
        sel = int(rng.integers(n_r + 1))
        lo, hi = targets[:, sel] - 0.25, targets[:, sel] + 0.25
        others = np.delete(targets, sel, axis=1)
        olo, ohi = others.max(axis=1) - 0.5, others.min(axis=1) + 0.5
        c0 = float(targets[0].mean())
        out.append((h, f, w, lo, hi, olo, ohi, bool(rng.random() < 0.5), c0, -TAU * U_MAX, TAU * U_MAX))
    return out


def time_both(problems: list[tuple[Any, ...]], reps: int) -> tuple[float, float, float]:
    """(median new [s], median old [s], largest |Δc| [m]) over all (problem, repetition) samples."""
    n = problems[0][1].size
    work_new, work_old = np.empty(chain.workspace_size(n)), np.empty(chain_reference.workspace_size(n))
    c_new, c_old = np.empty(n), np.empty(n)
    heap_form: Any = chain.dp_axis
    sorted_form: Any = chain_reference.dp_axis
    new, old, diff = [], [], 0.0
    for args in problems:
        for _ in range(reps):
            t0 = time.perf_counter_ns()
            heap_form(*args, work_new, c_new)
            t1 = time.perf_counter_ns()
            sorted_form(*args, work_old, c_old)
            t2 = time.perf_counter_ns()
            new.append(t1 - t0)
            old.append(t2 - t1)
        diff = max(diff, float(np.max(np.abs(c_new - c_old))))
    return float(np.median(new)) * 1e-9, float(np.median(old)) * 1e-9, diff


def exponent(horizons: list[int], times: list[float]) -> float:
    """Least-squares slope of log(time) on log(N)."""
    return float(np.polyfit(np.log(horizons), np.log(times), 1)[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer states and repetitions")
    args = parser.parse_args()
    steps = QUICK["steps"] if args.quick else STEPS
    reps = QUICK["reps"] if args.quick else REPS
    n_syn = QUICK["synthetic"] if args.quick else SYNTHETIC
    print(f"load average at start: {os.getloadavg()}")
    warm = synthetic_problems(5, 1)  # compile both before timing
    time_both(warm, 1)
    results: dict[str, list[tuple[int, float, float, float]]] = {"paper": [], "synthetic": []}
    for n in HORIZONS:
        for kind, problems in (("paper", paper_problems(n, steps)), ("synthetic", synthetic_problems(n, n_syn))):
            results[kind].append((n, *time_both(problems, reps)))
    print(f"{'problems':<10} {'N':>5} {'heap [µs]':>10} {'sorted [µs]':>12} {'sorted/heap':>12} {'max |Δc| [m]':>13}")
    for kind, rows in results.items():
        for n, t_new, t_old, diff in rows:
            print(f"{kind:<10} {n:>5} {t_new * 1e6:>10.2f} {t_old * 1e6:>12.2f} {t_old / t_new:>12.2f} {diff:>13.1e}")
    for kind, rows in results.items():
        big = [(n, t_new, t_old) for n, t_new, t_old, _ in rows if n >= 200]
        ns = [r[0] for r in big]
        print(
            f"{kind}: growth exponent over N = {ns}: heap {exponent(ns, [r[1] for r in big]):.2f}, "
            f"sorted {exponent(ns, [r[2] for r in big]):.2f}; heap 200 -> 1600: "
            f"{np.log(big[-1][1] / big[0][1]) / np.log(ns[-1] / ns[0]):.2f}"
        )
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
