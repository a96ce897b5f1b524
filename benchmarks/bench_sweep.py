"""``vsmpc sweep`` of the paper's scenario at N = 22, ``dp`` against ``qp``, and the dp backend's first compilation.

Sweep: ``vsmpc sweep --seeds 0:RUNS --horizon 22 --solver S --workers 2 --quiet`` into a fresh
temporary folder, as a user runs it (a new process: imports, worker start, every run, the summary
and ``rates.png``); wall time of the whole command, dp then qp then dp again (the dp figure is the
mean of its two). Compilation: a new process that runs 2 steps with ``dp``, once with an empty
numba cache folder (``NUMBA_CACHE_DIR``: what the first call after installation costs) and once
with the cache it has just written (what every later process, sweep workers included, pays).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import common

RUNS, QUICK_RUNS = 1000, 100
PROBE = "import vsmpc; vsmpc.simulate(vsmpc.paper_scenario(), steps=2)"


def _vsmpc() -> list[str]:
    exe = Path(sys.executable).with_name("vsmpc")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "vsmpc"]


def _wall(cmd: list[str], env: dict[str, str] | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, timeout=1800)
    return time.perf_counter() - t0


def run(quick: bool = False) -> dict[str, Any]:
    runs = QUICK_RUNS if quick else RUNS
    walls: dict[str, list[float]] = {"dp": [], "qp": []}
    with tempfile.TemporaryDirectory(prefix="vsmpc-bench-sweep-") as tmp:
        for i, solver in enumerate(("dp", "qp", "dp")):
            out = Path(tmp) / f"{solver}-{i}"
            walls[solver].append(_wall([*_vsmpc(), "sweep", "--seeds", f"0:{runs}", "--horizon", "22", "--solver",
                                        solver, "--workers", "2", "--quiet", "--out", str(out)]))
        cache = Path(tmp) / "numba-cache"
        env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
        cold = _wall([sys.executable, "-c", PROBE], env)
        warm = _wall([sys.executable, "-c", PROBE], env)
    dp = sum(walls["dp"]) / len(walls["dp"])
    return {"runs": runs, "dp_wall_s": walls["dp"], "qp_wall_s": walls["qp"], "dp_mean_s": dp,
            "qp_over_dp": walls["qp"][0] / dp, "dp_runs_per_s": runs / dp, "process_cold_cache_s": cold,
            "process_warm_cache_s": warm}


def report(res: dict[str, Any]) -> str:
    body = [[res["runs"], " / ".join(f"{w:.1f} s" for w in res["dp_wall_s"]), f"{res['qp_wall_s'][0]:.1f} s",
             f"{res['qp_over_dp']:.1f}x", f"{res['dp_runs_per_s']:.0f}"]]
    t1 = common.table(["runs", "dp wall (twice)", "qp wall", "qp/dp", "dp runs/s"], body,
                      "vsmpc sweep, paper scenario, N = 22, 2 workers (whole command)")
    body = [[f"{res['process_cold_cache_s']:.2f} s", f"{res['process_warm_cache_s']:.2f} s"]]
    t2 = common.table(["empty numba cache", "with its cache"], body,
                      "A new process running 2 dp steps (imports included)")
    return t1 + "\n\n" + t2


def main() -> None:
    common.main("bench_sweep", __doc__ or "bench_sweep", run, report)


if __name__ == "__main__":
    main()
