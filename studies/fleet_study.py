"""Fleet runs over many seeds, every assignment, paired by seed (docs/results/fleets.md).

    python studies/fleet_study.py OUT.jsonl --scenario two-uavs --seeds 90000-90999 --workers 2
    python studies/fleet_study.py OUT.jsonl --scenario crowd --single --seeds 90000-90999

One JSON row per (scenario, assignment, seed): strict, held, success, each camera's path length, the closest
approach between cameras. Rows already in OUT are kept and not run again (an interrupted study resumes);
``--single`` runs the one-camera loop (look-ahead + search) on a single-camera scenario instead.
Tables: ``python studies/fleet_table.py OUT.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
from pathlib import Path
from typing import Any

ASSIGNMENTS = ("lookahead", "paper", "round-robin", "greedy")


def _seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def _fleet_row(task: tuple[str, str, int]) -> dict[str, Any]:
    from vsmpc.fleet.file import load
    from vsmpc.fleet.log import fleet_metrics
    from vsmpc.fleet.loop import FleetLoop

    name, assignment, seed = task
    m = fleet_metrics(FleetLoop(load(name), seed=seed, assignment=assignment).run())
    return {
        "scenario": name,
        "assignment": assignment,
        "seed": seed,
        "strict": m["strict"],
        "held": m["held"],
        "success": m["success"],
        "camera_distance": m["camera_distance"],
        "closest_approach": m["closest_approach"]["distance"],
        "max_ratio": max(m["max_uncertainty_ratio_cameras"] + m["max_uncertainty_ratio_robots"]),
    }


def _single_row(task: tuple[str, str, int]) -> dict[str, Any]:
    from vsmpc import simulate
    from vsmpc.results import metrics
    from vsmpc.scenario_file import load

    name, _, seed = task
    s = load(name)
    s = s.with_(controller=s.controller.__class__(selection="lookahead", search=True))
    m = metrics(simulate(s, seed=seed))
    return {
        "scenario": name,
        "assignment": "single-lookahead",
        "seed": seed,
        "strict": m["strict"],
        "held": m["held"],
        "success": m["success"],
        "camera_distance": [m["camera_distance"]],
        "closest_approach": None,
        "max_ratio": max(m["max_uncertainty_ratio"]),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--seeds", required=True, help="LO-HI, inclusive")
    ap.add_argument("--assignments", default=",".join(ASSIGNMENTS))
    ap.add_argument("--single", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    done = set()
    if args.out.exists():
        for line in args.out.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue  # a half-written last line: rerun it
            done.add((r["scenario"], r["assignment"], r["seed"]))
    names = ["single-lookahead"] if args.single else args.assignments.split(",")
    tasks = [(args.scenario, a, s) for s in _seeds(args.seeds) for a in names if (args.scenario, a, s) not in done]
    func = _single_row if args.single else _fleet_row
    with open(args.out, "a") as out, multiprocessing.get_context("fork").Pool(args.workers) as pool:
        for i, row in enumerate(pool.imap_unordered(func, tasks, chunksize=4)):
            out.write(json.dumps(row) + "\n")
            if i % 20 == 0:
                out.flush()
                os.fsync(out.fileno())
    print(f"{len(tasks)} runs written to {args.out}")


if __name__ == "__main__":
    main()
