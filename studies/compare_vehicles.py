"""The vehicle and sensor models of docs/interpretation.md §13 against the paper's, on paired runs (same seeds).

Usage::

    python studies/compare_vehicles.py [--seeds 0:200] [--jobs 2]

runs, for each seed in ``--seeds`` (A:B, B excluded) and on ``--jobs`` processes, the MPC (its default
selection, ``solver="qp"`` for all, the scenario's own horizon) on six configurations: ``paper``
(the reference), ``agile-uav``, ``unicycles``, ``altitude`` (the MPC chooses the altitude between
h_min = 1 m and h_max = 2 m) and ``altitude`` with the altitude fixed at h_min and at h_max. It prints
one Markdown table: success and strict rates with 95 % Wilson intervals; the tracking error (per
run, the largest over robots of max_k |r_i − r_i,nominal|) median with a distribution-free 95 %
interval (order statistics of the binomial); the median camera path; the mean number of visits per
target. Then, paired on the same seeds between the chosen altitude and each fixed one: McNemar's
exact test on success and on strict, Wilcoxon's signed-rank test on the tracking error; the mean
altitude and the share of steps above h_min of the chosen-altitude runs; and, per configuration,
the number of runs with each solver status flag set at least once.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from concurrent.futures import ProcessPoolExecutor
from functools import cache
from typing import Any

import numpy as np
from compare_estimators import mcnemar, quantile_ci
from scipy.stats import wilcoxon

import vsmpc
from vsmpc.horizon import resolve
from vsmpc.results import metrics
from vsmpc.scenario import Scenario
from vsmpc.stats import wilson

CONFIGS = ("paper", "agile-uav", "unicycles", "altitude", "altitude h=1.0 fixed", "altitude h=2.0 fixed")
CHOSEN = "altitude"
FIXED = ("altitude h=1.0 fixed", "altitude h=2.0 fixed")
ABOVE = 1.001
"""An altitude above this [m] counts as above h_min (1 m)."""


def _fixed_altitude(s: Scenario, h: float) -> Scenario:
    pin = s.sensor.settings
    assert pin is not None
    fixed = dataclasses.replace(  # without altitude_control its limits, climb rate and weight mean nothing
        pin, altitude=h, altitude_control=False, altitude_min=0.0, altitude_max=0.0, climb_rate=0.0, altitude_weight=1.0
    )
    return s.with_(sensor=fixed.sensor())


@cache
def scenario(config: str) -> Scenario:
    """The scenario of a configuration name of ``CONFIGS``."""
    if config in FIXED:
        return _fixed_altitude(vsmpc.load(CHOSEN), float(config.split("=")[1].split()[0]))
    return vsmpc.load(config)


def run(config: str, seed: int) -> dict[str, Any]:
    """One run, reduced to what the table and the tests need."""
    s = scenario(config)
    log = vsmpc.simulate(s, horizon=resolve(s), solver="qp", seed=seed)
    m = metrics(log)
    a = log.arrays
    out: dict[str, Any] = {
        "success": bool(m["success"]),
        "strict": bool(m["strict"]),
        "path": float(np.linalg.norm(np.diff(a["camera"], axis=0), axis=1).sum()),
        "error": float(max(m["tracking_error_nominal"])),
        "visits": float(np.mean(m["visits"])),
        "status": {k: int(v) for k, v in m["status_counts"].items()},
        "horizon": int(log.horizon),
    }
    if "altitude" in a:
        h = np.asarray(a["altitude"], dtype=float)
        out["altitude_mean"] = float(h.mean())
        out["above"] = float(np.mean(h > ABOVE))
    return out


def _task(job: tuple[str, int]) -> tuple[str, int, dict[str, Any]]:
    config, seed = job
    return config, seed, run(config, seed)


def fmt_rate(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k / n:.3f} [{lo:.3f}, {hi:.3f}]"


def table(data: dict[str, dict[int, dict[str, Any]]]) -> str:
    head = (
        "| configuration | N | runs | success [95 % CI] | strict [95 % CI] | track. err. median [CI] (m) "
        "| camera path median (m) | visits/target |"
    )
    lines = [head, "|" + "---|" * 8]
    for c in CONFIGS:
        rows = [data[c][s] for s in sorted(data[c])]
        k = len(rows)
        succ = sum(r["success"] for r in rows)
        strict = sum(r["strict"] for r in rows)
        med, lo, hi = quantile_ci(np.array([r["error"] for r in rows]), 0.5)
        path = float(np.median([r["path"] for r in rows]))
        vis = float(np.mean([r["visits"] for r in rows]))
        horizons = sorted({r["horizon"] for r in rows})
        lines.append(
            f"| {c} | {','.join(map(str, horizons))} | {k} | {fmt_rate(succ, k)} | {fmt_rate(strict, k)} "
            f"| {med:.3f} [{lo:.3f}, {hi:.3f}] | {path:.2f} | {vis:.1f} |"
        )
    return "\n".join(lines)


def tests(data: dict[str, dict[int, dict[str, Any]]]) -> str:
    lines = [
        "",
        f"Paired tests, {CHOSEN} (altitude chosen by the MPC) against each fixed altitude, same seeds:",
        "",
        "| against | pairs | success: chosen / fixed, McNemar p | strict: chosen / fixed, McNemar p "
        "| track. err. median diff. chosen − fixed (m), Wilcoxon p |",
        "|" + "---|" * 5,
    ]
    for f in FIXED:
        seeds = sorted(set(data[CHOSEN]) & set(data[f]))
        a = [data[CHOSEN][s] for s in seeds]
        b = [data[f][s] for s in seeds]
        sa, sb = np.array([r["success"] for r in a]), np.array([r["success"] for r in b])
        ta, tb = np.array([r["strict"] for r in a]), np.array([r["strict"] for r in b])
        ea, eb = np.array([r["error"] for r in a]), np.array([r["error"] for r in b])
        p_err = float(wilcoxon(ea, eb).pvalue) if np.any(ea != eb) else 1.0
        lines.append(
            f"| {f} | {len(seeds)} | {int(sa.sum())} / {int(sb.sum())}, p = {mcnemar(sa, sb):.3g} "
            f"| {int(ta.sum())} / {int(tb.sum())}, p = {mcnemar(ta, tb):.3g} "
            f"| {float(np.median(ea - eb)):+.4f}, p = {p_err:.3g} |"
        )
    rows = list(data[CHOSEN].values())
    h = np.array([r["altitude_mean"] for r in rows])
    up = np.array([r["above"] for r in rows])
    lines += [
        "",
        f"{CHOSEN}, altitude chosen ({len(rows)} runs): mean altitude {h.mean():.4f} m "
        f"(per run min {h.min():.4f}, median {np.median(h):.4f}, max {h.max():.4f}); share of steps above "
        f"{ABOVE} m: mean {up.mean():.4f} (per run min {up.min():.4f}, median {np.median(up):.4f}, "
        f"max {up.max():.4f})",
    ]
    return "\n".join(lines)


def statuses(data: dict[str, dict[int, dict[str, Any]]]) -> str:
    flags = sorted({f for c in CONFIGS for r in data[c].values() for f in r["status"]})
    lines = [
        "",
        "Runs with each solver status flag set on at least one step (total flagged steps in brackets):",
        "",
        "| configuration | " + " | ".join(flags) + " |",
        "|" + "---|" * (len(flags) + 1),
    ]
    for c in CONFIGS:
        rows = list(data[c].values())
        cells = [
            f"{sum(r['status'].get(f, 0) > 0 for r in rows)} ({sum(r['status'].get(f, 0) for r in rows)})"
            for f in flags
        ]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def seeds_arg(text: str) -> range:
    a, sep, b = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected A:B, got {text!r}")
    lo, hi = int(a), int(b)
    if hi <= lo:
        raise argparse.ArgumentTypeError(f"need A < B, got {text!r}")
    return range(lo, hi)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=seeds_arg, default=range(0, 200), help="seeds A:B, B excluded (default 0:200)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    args = p.parse_args(argv)
    jobs = [(c, s) for c in CONFIGS for s in args.seeds]
    data: dict[str, dict[int, dict[str, Any]]] = {c: {} for c in CONFIGS}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        for c, s, r in pool.map(_task, jobs, chunksize=4):
            data[c][s] = r
    wall = time.perf_counter() - t0
    print(table(data))
    print(tests(data))
    print(statuses(data))
    print(f"\n{len(jobs)} runs on {args.jobs} processes in {wall:.1f} s wall time")


if __name__ == "__main__":
    main()
