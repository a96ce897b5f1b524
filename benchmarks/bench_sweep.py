"""``vsmpc sweep`` of the paper's scenario at N = 22 on 2 workers: the compiled loop against ``--engine python``.

Each measurement is the whole command as a user runs it, in a new process into a fresh temporary
folder: ``vsmpc sweep --seeds 0:RUNS --horizon 22 --workers 2 --quiet`` (the default engine, which is
the compiled loop for this scenario) and the same with ``--engine python`` (imports, the workers'
start, every run, the rows written, the summary and ``rates.png``). Order: compiled, python,
compiled, python, compiled; the figures are the medians of each engine's runs (all printed, so that
a drift of the machine's load shows), the ratio that of the medians. The rows of the two engines are
compared too (metrics equal, bit for bit).

vsmpc's bytecode is compiled first (``compileall`` on the installed package, as ``pip install`` does
for a wheel): this machine sets ``PYTHONDONTWRITEBYTECODE=1``, under which every new process of an
editable install compiles vsmpc's sources again (0.3-0.5 s of each command's start).

Targets (issue "Performance II"): 1000 runs ≥ 5× faster than ``--engine python`` and ≤ 6 s on an idle
machine.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import common

RUNS, QUICK_RUNS = 1000, 100
TARGET_RATIO, TARGET_WALL = 5.0, 6.0


def _vsmpc() -> list[str]:
    exe = Path(sys.executable).with_name("vsmpc")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "vsmpc"]


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, timeout=3600)
    return time.perf_counter() - t0


def _metrics(folder: Path) -> list[tuple[str, int, str]]:
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    return sorted((json.dumps(r["cell"]), r["seed"], json.dumps(r["metrics"])) for r in rows)


def run(quick: bool = False) -> dict[str, Any]:
    import compileall

    import vsmpc

    compileall.compile_dir(str(Path(vsmpc.__file__).parent), quiet=1)
    runs = QUICK_RUNS if quick else RUNS
    walls: dict[str, list[float]] = {"compiled": [], "python": []}
    same = True
    with tempfile.TemporaryDirectory(prefix="vsmpc-bench-sweep-") as tmp:
        folders = {}
        for i, engine in enumerate(("compiled", "python", "compiled", "python", "compiled")):
            out = Path(tmp) / f"{engine}-{i}"
            flag = ["--engine", "python"] if engine == "python" else []
            walls[engine].append(
                _wall(
                    [
                        *_vsmpc(),
                        "sweep",
                        "--seeds",
                        f"0:{runs}",
                        "--horizon",
                        "22",
                        "--workers",
                        "2",
                        "--quiet",
                        *flag,
                        "--out",
                        str(out),
                    ]
                )
            )
            folders.setdefault(engine, out)
        same = _metrics(folders["compiled"]) == _metrics(folders["python"])
    compiled, python = statistics.median(walls["compiled"]), statistics.median(walls["python"])
    return {
        "runs": runs,
        "compiled_wall_s": walls["compiled"],
        "python_wall_s": walls["python"],
        "compiled_median_s": compiled,
        "python_median_s": python,
        "python_over_compiled": python / compiled,
        "runs_per_s": runs / compiled,
        "rows_equal": same,
    }


def report(res: dict[str, Any]) -> str:
    ratio, wall = res["python_over_compiled"], res["compiled_median_s"]
    full = res["runs"] == RUNS  # the targets are for 1000 runs (a quick run is mostly the processes' start)
    verdict = ("ok" if ratio >= TARGET_RATIO and wall <= TARGET_WALL else "MISSED") if full else "(quick)"
    body = [
        [
            res["runs"],
            " / ".join(f"{w:.2f}" for w in res["compiled_wall_s"]) + " s",
            " / ".join(f"{w:.2f}" for w in res["python_wall_s"]) + " s",
            f"{wall:.2f} s",
            f"{res['python_median_s']:.2f} s",
            f"{ratio:.1f}x",
            f"{res['runs_per_s']:.0f}",
            "yes" if res["rows_equal"] else "NO",
            verdict,
        ]
    ]
    return common.table(
        [
            "runs",
            "compiled walls",
            "python walls",
            "compiled median",
            "python median",
            "python/compiled",
            "runs/s",
            "rows equal",
            f"≥{TARGET_RATIO:g}x, ≤{TARGET_WALL:g} s",
        ],
        body,
        "vsmpc sweep, paper scenario, N = 22, dp, 2 workers (whole command)",
    )


def main() -> None:
    common.main("bench_sweep", __doc__ or "bench_sweep", run, report)


if __name__ == "__main__":
    main()
