"""One scenario's runs on two revisions of vsmpc, side by side: how much a change made a run faster.

    python benchmarks/bench_revisions.py REV [REV2] [--scenario fleet] [--runs 10] [--samples 30]

REV (and REV2, default: this working tree) are checked out with ``git worktree`` into a temporary folder; each
revision gets a worker process of its own (its own kernel cache, ``VSMPC_CACHE_DIR``), started once, which times
batches of ``--runs`` runs the way a sweep's worker runs them (:func:`vsmpc.sweep.engines.run_row`: the loop of
the cell kept, reset to each seed, the metrics, the row pickled). The two processes are asked for a batch in
turn, ``--samples`` times, on the same seeds, so that a shared machine's load falls on both alike. Printed: each
side's best and median batch (ms a run) and the ratios, new over old, of the bests and of the pairs' medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r"""
import pickle, sys, time
from vsmpc.sweep.engines import run_row
from vsmpc.sweep.spec import Task
name, runs = sys.argv[1], int(sys.argv[2])
try:
    from vsmpc.fleet.file import load
    from vsmpc.fleet.scenario import FleetScenario, fleet_horizon
    scenario = load(name)
    horizon = fleet_horizon(scenario) if isinstance(scenario, FleetScenario) else scenario.horizon
except ImportError:  # a revision before fleets
    import vsmpc
    scenario = vsmpc.load(name)
    horizon = scenario.horizon
def task(seed):
    return Task(cell={}, seed=seed, scenario=scenario, horizon=horizon, solver="dp", steps=None)
pickle.dumps(run_row(task(0)))
print("ready", flush=True)
for line in sys.stdin:
    first = int(line)
    start = time.perf_counter()
    for seed in range(first, first + runs):
        pickle.dumps(run_row(task(seed)))
    print((time.perf_counter() - start) / runs * 1e3, flush=True)
"""


def _worker(src: Path, cache: Path, scenario: str, runs: int) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(src), VSMPC_CACHE_DIR=str(cache))
    proc = subprocess.Popen(
        [sys.executable, "-c", WORKER, scenario, str(runs)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    if proc.stdout.readline().strip() != "ready":
        raise SystemExit(f"the worker of {src} did not start")
    return proc


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("old", help="the revision to compare with (a commit, tag or branch)")
    ap.add_argument("new", nargs="?", default=None, help="the other revision (default: this working tree)")
    ap.add_argument("--scenario", default="fleet")
    ap.add_argument("--runs", type=int, default=10, help="runs a batch")
    ap.add_argument("--samples", type=int, default=30, help="batches a side")
    args = ap.parse_args()
    print(f"load {os.getloadavg()[0]:.2f}; {args.scenario}, {args.runs} runs a batch, {args.samples} batches a side")
    with tempfile.TemporaryDirectory() as tmp:
        trees = []
        for i, rev in enumerate((args.old, args.new)):
            if rev is None:
                trees.append(ROOT / "src")
                continue
            tree = Path(tmp) / f"tree{i}"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-f", "--detach", str(tree), rev], check=True,
                           capture_output=True)  # fmt: skip
            trees.append(tree / "src")
        try:
            procs = [_worker(src, Path(tmp) / f"cache{i}", args.scenario, args.runs) for i, src in enumerate(trees)]
            times: list[list[float]] = [[], []]
            for sample in range(args.samples):
                for proc, out in zip(procs, times, strict=True):
                    assert proc.stdin is not None and proc.stdout is not None
                    proc.stdin.write(f"{1 + sample * args.runs}\n")
                    proc.stdin.flush()
                    out.append(float(proc.stdout.readline()))
            for proc in procs:
                assert proc.stdin is not None
                proc.stdin.close()
                proc.wait()
        finally:
            for i, rev in enumerate((args.old, args.new)):
                if rev is not None:
                    tree = Path(tmp) / f"tree{i}"
                    remove = ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)]
                    subprocess.run(remove, capture_output=True)
    old, new = times
    pairs = [b / a for a, b in zip(old, new, strict=True)]
    print(f"old ({args.old}): best {min(old):.2f} ms a run, median {statistics.median(old):.2f}")
    print(f"new ({args.new or 'working tree'}): best {min(new):.2f} ms a run, median {statistics.median(new):.2f}")
    print(f"new/old: bests {min(new) / min(old):.3f}, median of the pairs {statistics.median(pairs):.3f}")
    print(f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
