"""Run every benchmark in one process, print their tables, write benchmarks/results/latest.json and a
timestamped copy (``results/bench-<UTC time>.json``) so that later changes can be compared with this run.

``python benchmarks/run_all.py [--quick]``; ``make bench`` runs it in full (a few minutes on 2 cores).
"""

from __future__ import annotations

import time
from typing import Any

import bench_engine
import bench_first_run
import bench_gap
import bench_loop
import bench_models
import bench_scaling
import bench_selection
import bench_step
import bench_sweep
import common

BENCHES = {
    "bench_step": bench_step,
    "bench_engine": bench_engine,
    "bench_gap": bench_gap,
    "bench_loop": bench_loop,
    "bench_scaling": bench_scaling,
    "bench_selection": bench_selection,
    "bench_models": bench_models,
    "bench_sweep": bench_sweep,
    "bench_first_run": bench_first_run,
}


def main() -> None:
    args = common.parser(__doc__.splitlines()[0]).parse_args()
    started = common.now_utc()
    payload: dict[str, Any] = {"started": started, "quick": args.quick, "machine": common.machine(), "wall_s": {}}
    total = time.perf_counter()
    print(common.load_line("start"), flush=True)
    for name, mod in BENCHES.items():
        t0 = time.perf_counter()
        res = mod.run(args.quick)
        payload[name] = res
        payload["wall_s"][name] = time.perf_counter() - t0
        print(mod.report(res))
        print(f"({name}: {payload['wall_s'][name]:.1f} s)\n", flush=True)
    payload["wall_s"]["total"] = time.perf_counter() - total
    print(common.load_line("end"))
    print(f"total benchmark time {payload['wall_s']['total']:.1f} s")
    stamp = started.replace(":", "").replace("-", "")
    paths = [args.json] if args.json else [common.RESULTS / "latest.json", common.RESULTS / f"bench-{stamp}.json"]
    if args.quick and not args.json:
        paths = [common.RESULTS / "quick.json"]
    for path in paths:
        common.write_json(path, payload)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
