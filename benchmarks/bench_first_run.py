"""A fresh installation's first ``vsmpc run paper``, against a warm one and against a wheel without shipped kernels.

What a new user pays: the wheel is built (``python -m build --wheel``, whose build backend compiles the
kernels into the wheel: ``build_backend/vsmpc_build.py``) and installed into a new virtual
environment; each command then runs in a new process with an empty user cache (``XDG_CACHE_HOME``
a fresh folder), from a fresh folder:

- ``vsmpc --help`` (median of 3);
- the first ``vsmpc run paper --out r1`` (figures included, as a user runs it), then a second one
  (warm: what every later run costs); whole command wall times, the first step's ``solve_time``
  from ``run.npz`` and the number of kernel entries each run had to compile into the user cache;
- the same first run from a wheel built with ``VSMPC_BUILD_KERNELS=0`` (no shipped kernels: what the
  first run cost before), installed into a second environment.

Targets (issue "Performance II"): the first run's first step < 10 ms, its whole command within 2 s of
the warm run, ``vsmpc --help`` ≤ 0.5 s.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import common

ROOT = Path(__file__).resolve().parents[1]
TARGET_FIRST_STEP, TARGET_GAP, TARGET_HELP = 10e-3, 2.0, 0.5


def _install(tmp: Path, name: str, build_kernels: bool) -> Path:
    dist, venv = tmp / f"dist-{name}", tmp / f"venv-{name}"
    env = dict(os.environ, VSMPC_BUILD_KERNELS="1" if build_kernels else "0")
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "-o", str(dist), str(ROOT)],
        check=True,
        env=env,
        capture_output=True,
        timeout=1800,
    )
    (wheel,) = dist.glob("vsmpc-*.whl")
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", str(wheel)],
        check=True,
        capture_output=True,
        timeout=1800,
    )
    return venv


def _timed(cmd: list[str], cwd: Path, env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        cmd, check=True, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=1800
    )
    return time.perf_counter() - t0


def _first_runs(venv: Path, tmp: Path, name: str) -> dict[str, Any]:
    home = tmp / f"home-{name}"
    work = tmp / f"work-{name}"
    work.mkdir()
    env = dict(os.environ, XDG_CACHE_HOME=str(home / ".cache"), HOME=str(home))
    env.pop("VSMPC_CACHE_DIR", None)
    exe = str(venv / "bin" / "vsmpc")
    user_cache = home / ".cache" / "vsmpc" / "kernels"
    out: dict[str, Any] = {}
    for run in ("first", "warm"):
        before = len(list(user_cache.glob("*.nbc"))) if user_cache.exists() else 0
        wall = _timed([exe, "run", "paper", "--out", run], work, env)
        compiled = len(list(user_cache.glob("*.nbc"))) - before if user_cache.exists() else 0
        with np.load(work / run / "run.npz") as z:
            out[run] = {
                "wall_s": wall,
                "compiled_entries": compiled,
                "first_step_s": float(z["solve_time"][0]),
                "max_step_s": float(np.max(z["solve_time"])),
            }
    out["help_s"] = statistics.median(_timed([exe, "--help"], work, env) for _ in range(3))
    return out


def run(quick: bool = False) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="vsmpc-bench-first-") as d:
        tmp = Path(d)
        shipped = _first_runs(_install(tmp, "shipped", True), tmp, "shipped")
        bare = _first_runs(_install(tmp, "bare", False), tmp, "bare")
    return {"shipped": shipped, "bare": bare}


def report(res: dict[str, Any]) -> str:
    rows = []
    for name, label in (("shipped", "wheel with its kernels"), ("bare", "wheel without kernels")):
        r = res[name]
        first, warm = r["first"], r["warm"]
        rows.append(
            [
                label,
                f"{first['wall_s']:.2f} s",
                f"{warm['wall_s']:.2f} s",
                f"{first['wall_s'] - warm['wall_s']:+.2f} s",
                common.fmt_time(first["first_step_s"]),
                common.fmt_time(first["max_step_s"]),
                first["compiled_entries"],
                f"{r['help_s']:.2f} s",
            ]
        )
    s = res["shipped"]
    ok = (
        s["first"]["first_step_s"] < TARGET_FIRST_STEP
        and s["first"]["wall_s"] - s["warm"]["wall_s"] <= TARGET_GAP
        and s["help_s"] <= TARGET_HELP
    )
    out = common.table(
        [
            "installation",
            "first run",
            "warm run",
            "first − warm",
            "first step",
            "max step",
            "kernels compiled",
            "--help",
        ],
        rows,
        "A fresh installation's first `vsmpc run paper` (whole command, new process)",
    )
    return out + (
        f"\ntargets (first step < 10 ms, first − warm ≤ 2 s, --help ≤ 0.5 s, with the shipped kernels): "
        f"{'ok' if ok else 'MISSED'}"
    )


if __name__ == "__main__":
    common.main("bench_first_run", __doc__, run, report)
