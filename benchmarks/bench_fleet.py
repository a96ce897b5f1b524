"""A fleet's whole step (every camera's measurement, the estimator, the assignment, every camera's MPC) over N_c.

    python benchmarks/bench_fleet.py            # the step: N_c = 1, 2, 4, 8 cameras, 100 robots, N = 22
    python benchmarks/bench_fleet.py --sweep    # also 1000-run sweeps: `fleet` against `paper`, 2 workers

The step is timed on both engines: :meth:`vsmpc.fleet.loop.FleetLoop.step` (the Python fleet loop, ``dp`` per
camera), and the compiled fleet loop (:mod:`vsmpc.fleet.engine`, what ``run()`` and sweeps use) called one step at a
time, on a scenario of
100 point robots on circles spread over the packaged ``fleet``'s 20 m square, its landmarks, and N_c of its
cameras placed along the square, timed step by step after 10 warm-up steps (median and p90 over 200 steps), for
each assignment; the cameras' count is the only thing that changes between rows. The growth exponent is the
least-squares slope of log(median) on log(N_c). The sweep part times whole ``vsmpc sweep`` commands side by side
(``farm-bench`` style: the same machine, the same run), each a fresh process, ``--reps`` times alternated.

Targets (issue "Fleets"): 8 cameras, 100 robots, N = 22: median ≤ 1 ms, growing no faster than linearly in N_c
(exponent ≤ 1); a 1000-run sweep of ``fleet`` on 2 workers within 3× of a 1000-run sweep of ``paper``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from vsmpc.fleet.file import load
from vsmpc.fleet.loop import FleetLoop
from vsmpc.fleet.scenario import FleetScenario
from vsmpc.scenario import Robot
from vsmpc.trajectories import Circle

CAMERAS = (1, 2, 4, 8)
ROBOTS = 100
HORIZON = 22


def scenario(n_cameras: int, n_robots: int = ROBOTS) -> FleetScenario:
    """``fleet``'s square, landmarks and camera settings with ``n_robots`` robots on circles and ``n_cameras``."""
    base = load("fleet")
    assert isinstance(base, FleetScenario)
    rng = np.random.default_rng(1)
    robots = tuple(
        Robot(
            position=(float(x) + 0.5, float(y)),
            sigma=0.02,
            gain=1.0,
            trajectory=Circle(centre=(float(x), float(y)), radius=0.5, angular_speed=0.2, phase=0.0),
        )
        for x, y in rng.uniform(1.0, 19.0, (n_robots, 2))
    )
    cam = base.cameras[0]
    cams = tuple(
        type(cam)(**{**cam.__dict__, "position": (2.0 + 2.2 * c + 0.3, 10.0 + 0.1 * c)}) for c in range(n_cameras)
    )
    return FleetScenario(
        base.base.with_(robots=robots, horizon=HORIZON), cams, (base.sensors[0],) * n_cameras, base.landmarks
    )


def step_times(fleet: FleetScenario, assignment: str, steps: int = 210) -> np.ndarray:
    loop = FleetLoop(fleet, seed=0, steps=steps, assignment=assignment)
    out = []
    while not loop.done:
        t = time.perf_counter()
        loop.step()
        out.append(time.perf_counter() - t)
    return np.array(out[10:])


def compiled_step_times(fleet: FleetScenario, assignment: str, steps: int = 210) -> np.ndarray:
    """The compiled fleet loop's steps (:mod:`vsmpc.fleet.engine`), one kernel call a step, each timed from the
    call's start to its return (so the Python call's overhead is in it), the first 10 left out."""
    from vsmpc.fleet.engine import CompiledFleet

    loop = FleetLoop(fleet, seed=0, steps=steps, assignment=assignment)
    assert loop.engine == "compiled"
    engine = CompiledFleet(loop)
    engine.run(chunk=steps)  # compile or load the kernels: the timed run below starts from a new reset
    loop.reset(seed=0)
    stamps = [time.perf_counter()]
    assert engine.run(progress=lambda k: stamps.append(time.perf_counter()), chunk=1)
    return np.diff(np.array(stamps))[10:]


def bench_steps() -> None:
    print(f"load {os.getloadavg()[0]:.2f}; {ROBOTS} robots, N = {HORIZON}, dp; step = FleetLoop.step (ms)")
    print(
        f"{'assignment':<12}"
        + "".join(f"{f'N_c={n} med/p90':>18}" for n in CAMERAS)
        + f"{'growth':>9}{'per camera @8':>15}"
    )
    for engine, times in (("python", step_times), ("compiled", compiled_step_times)):
        print(f"engine {engine}")
        _bench_rows(times)
    print(f"load {os.getloadavg()[0]:.2f}")


def _bench_rows(times: Any) -> None:
    for assignment in ("paper", "lookahead", "round-robin", "greedy"):
        med = []
        cells = []
        for n in CAMERAS:
            t = times(scenario(n), assignment)
            med.append(float(np.median(t)))
            cells.append(f"{1e3 * med[-1]:.3f}/{1e3 * np.percentile(t, 90):.3f}")
        slope = float(np.polyfit(np.log(CAMERAS), np.log(med), 1)[0])
        print(f"{assignment:<12}" + "".join(f"{c:>18}" for c in cells) + f"{slope:>9.2f}{1e3 * med[-1] / 8:>15.3f}")


def bench_sweeps(runs: int = 1000, workers: int = 2, reps: int = 1) -> None:
    """Whole ``vsmpc sweep`` commands, ``paper`` then ``fleet``, ``runs`` seeds each, ``reps`` times alternated; the
    best of each and the ratio of each pair (a fleet sweep over the paper sweep just before it)."""
    times: dict[str, list[float]] = {"paper": [], "fleet": []}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(reps):
            for name in ("paper", "fleet"):
                out = Path(tmp) / f"{name}-{rep}"
                cmd = [sys.executable, "-m", "vsmpc", "sweep", name, "--seeds", f"0:{runs}", "--workers", str(workers)]
                start = time.perf_counter()
                subprocess.run([*cmd, "--out", str(out)], check=True, capture_output=True)
                times[name].append(time.perf_counter() - start)
                print(f"  {name}: {times[name][-1]:.1f} s (load {os.getloadavg()[0]:.2f})", flush=True)
    p, f = min(times["paper"]), min(times["fleet"])
    pairs = sorted(b / a for a, b in zip(times["paper"], times["fleet"], strict=True))
    print(
        f"{runs}-run sweeps on {workers} workers (best of {reps}): paper {p:.1f} s, fleet {f:.1f} s, "
        f"ratio {f / p:.1f}x; pairs {pairs[0]:.2f}-{pairs[-1]:.2f}x (median {float(np.median(pairs)):.2f}x)"
    )


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--sweep", action="store_true", help="also time 1000-run sweeps of fleet and paper")
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--reps", type=int, default=1, help="sweep pairs to time (the best is reported)")
    args = ap.parse_args()
    bench_steps()
    if args.sweep:
        bench_sweeps(args.runs, reps=args.reps)
