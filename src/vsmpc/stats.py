"""Statistics of a sweep: Wilson intervals, the summary table per cell, its files and the rates plot.

A cell's rates are counted over its runs that finished (error rows are counted apart, in
``errors``, and in neither numerator nor denominator). Intervals are the 95 % Wilson score
interval (Wilson 1927; Newcombe 1998, method 3), which stays inside [0, 1] and is not degenerate
at 0/n or n/n, unlike the normal (Wald) interval.

Columns of ``summary.csv`` (one row per cell, cells in sweep order):

- the cell's parameters (``horizon``, ``solver``, then each ``--set`` field);
- ``runs`` (rows recorded), ``errors`` (runs that raised), ``ok`` = runs − errors;
- ``success``, ``success_rate``, ``success_lo``, ``success_hi``; the same for ``strict``;
- ``held``, ``held_rate``, ``held_lo``, ``held_hi``, ``held_runs``: the same for ``held`` (the real
  relative errors within ``|δ⁻|`` throughout, :func:`vsmpc.results.held_ratio`), counted over the
  ``held_runs`` finished runs whose row records it. A row written by a vsmpc before ``held`` existed
  (a resumed sweep) has no ``held``: it is left out of this count, not taken as False, so
  ``held_runs`` < ``ok`` in such a sweep and the rate is empty when no row has it;
- ``track_median_m``, ``track_p95_m``, ``track_max_m``: over runs, of the run's largest distance
  of any robot from its nominal closed loop [m];
- ``ratio_median``, ``ratio_max``: over runs, of the run's largest p_j/p_max_j;
- ``camera_path_median_m``: median over runs of the camera's path length [m];
- ``visits_<target>``: mean number of separate corrections (visits) of each target per run;
  ``corrections_<target>``: mean number of steps at which it was corrected (seen) per run;
- ``solve_median_us``: median over runs of each run's median MPC solve time; ``solve_p99_us``:
  median over runs of each run's 99th percentile; ``solve_max_ms``: the largest solve; ``wall_mean_s``:
  mean wall time of a run. These four are wall-clock times: they depend on the machine and its load,
  and are the only columns that are not reproducible bit for bit.

A fleet sweep's summary has a fleet's columns (per camera and per robot): :mod:`vsmpc.fleet.sweep`.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from vsmpc.atomic import write_bytes, write_with
from vsmpc.layout import Layout

Z95 = 1.959963984540054
"""The 97.5 % quantile of the standard normal distribution (a two-sided 95 % interval)."""

TIMING_COLUMNS = ("solve_median_us", "solve_p99_us", "solve_max_ms", "wall_mean_s")
"""Columns measured with a clock: they are not expected to repeat between sweeps."""


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n; (nan, nan) when n = 0."""
    if n < 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def target_names(n_targets: int) -> list[str]:
    """``landmark``, ``robot1``, ``robot2``, …: the targets' names as column suffixes (:class:`vsmpc.layout.Layout`)."""
    return [name.replace(" ", "") for name in Layout(n_targets - 1).target_names()]


def state_names(n_states: int) -> list[str]:
    """``camera``, ``robot1``, ``robot2``, …: the estimated states' names as column values."""
    return [name.replace(" ", "") for name in Layout(n_states - 1).state_names()]


def _pct(values: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if len(values) else math.nan


def outcome_rates(metrics: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Success, strict and held over the runs' metrics: counts, rates and Wilson 95 % bounds (``held_runs``: rows
    of an earlier vsmpc have no ``held``), and the largest tracking error per run, its median, p95 and max [m]."""
    out: dict[str, Any] = {}
    for name in ("success", "strict", "held"):
        recorded = [m for m in metrics if name in m]
        k, n = sum(1 for m in recorded if m[name]), len(recorded)
        lo, hi = wilson(k, n)
        out[name], out[f"{name}_rate"], out[f"{name}_lo"], out[f"{name}_hi"] = k, (k / n if n else math.nan), lo, hi
    out["held_runs"] = sum(1 for m in metrics if "held" in m)
    track = [max(m["tracking_error_nominal"]) for m in metrics]
    out["track_median_m"], out["track_p95_m"] = _pct(track, 50), _pct(track, 95)
    out["track_max_m"] = max(track) if track else math.nan
    return out


def summarise_cell(cell: dict[str, Any], rows: Sequence[dict[str, Any]], n_targets: int) -> dict[str, Any]:
    """The summary row of one cell from its result rows (in a fixed order, so sums repeat exactly)."""
    ok = [r for r in rows if r["status"] == "ok"]
    n = len(ok)
    out: dict[str, Any] = dict(cell)
    out["runs"], out["errors"], out["ok"] = len(rows), len(rows) - n, n
    out.update(outcome_rates([r["metrics"] for r in ok]))
    ratio = [max(r["metrics"]["max_uncertainty_ratio"]) for r in ok]
    out["ratio_median"], out["ratio_max"] = _pct(ratio, 50), (max(ratio) if ratio else math.nan)
    path = [r["metrics"]["camera_distance"] for r in ok if "camera_distance" in r["metrics"]]
    out["camera_path_median_m"] = _pct(path, 50)
    names = target_names(n_targets)
    for j, name in enumerate(names):
        out[f"visits_{name}"] = float(np.mean([r["metrics"]["visits"][j] for r in ok])) if n else math.nan
    for j, name in enumerate(names):
        out[f"corrections_{name}"] = float(np.mean([r["metrics"]["steps_seen"][j] for r in ok])) if n else math.nan
    timing = [r.get("timing", {}) for r in ok]
    med = [t["solve_time_median"] for t in timing if "solve_time_median" in t]
    p99 = [t["solve_time_p99"] for t in timing if "solve_time_p99" in t]
    mx = [t["solve_time_max"] for t in timing if "solve_time_max" in t]
    wall = [t["wall_time"] for t in timing if "wall_time" in t]
    out["solve_median_us"] = _pct(med, 50) * 1e6
    out["solve_p99_us"] = _pct(p99, 50) * 1e6
    out["solve_max_ms"] = max(mx) * 1e3 if mx else math.nan
    out["wall_mean_s"] = float(np.mean(wall)) if wall else math.nan
    resolved = sorted({int(r["horizon"]) for r in rows if isinstance(r.get("horizon"), int)})
    out["horizon_resolved"] = "/".join(str(v) for v in resolved)  # N of a horizon "auto", as run
    return out


def _csv_value(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return v


def write_csv(table: Sequence[dict[str, Any]], path: Path) -> None:
    """``summary.csv``: one row per cell, full float precision, empty for NaN."""
    buf = io.StringIO()
    if table:
        w = csv.DictWriter(buf, fieldnames=list(table[0]), lineterminator="\n")
        w.writeheader()
        for row in table:
            w.writerow({k: _csv_value(v) for k, v in row.items()})
    write_bytes(path, buf.getvalue().encode())


def write_parquet(table: Sequence[dict[str, Any]], path: Path) -> bool:
    """``summary.parquet`` if pyarrow is importable; returns whether it was written."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    cols = {k: [row[k] for row in table] for k in (table[0] if table else {})}
    # a parameter column may mix types ('auto' and integers): store such a column as text
    for k, vals in cols.items():
        if len({type(v) for v in vals}) > 1:
            cols[k] = [str(v) for v in vals]
    write_with(path, lambda tmp: pq.write_table(pa.table(cols), tmp))
    return True


def _fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _param_value(r: dict[str, Any], p: str) -> str:
    """A cell's parameter as the table prints it; a horizon ``auto`` with the N it ran at (``auto (24)``)."""
    text = _fmt_value(r[p])
    if p == "horizon" and r[p] == "auto" and r.get("horizon_resolved"):
        text += f" ({r['horizon_resolved']})"
    return text


def format_table(table: Sequence[dict[str, Any]], params: Sequence[str], n_targets: int) -> str:
    """The summary as aligned text (the most useful columns; the CSV has all of them)."""
    names = target_names(n_targets)
    head = [
        *params,
        "runs",
        "err",
        "success [95% CI]",
        "strict [95% CI]",
        "held [95% CI]",
        "track med/p95/max [mm]",
        "max p/pmax med",
        "visits " + "/".join(names),
        "solve med/p99 [us]",
    ]
    lines = []
    for r in table:
        rate = partial(rate_text, r)
        track = (
            f"{r['track_median_m'] * 1e3:.1f}/{r['track_p95_m'] * 1e3:.1f}/{r['track_max_m'] * 1e3:.1f}"
            if r["ok"]
            else "-"
        )
        visits = "/".join(f"{r[f'visits_{t}']:.1f}" for t in names) if r["ok"] else "-"
        solve = f"{r['solve_median_us']:.0f}/{r['solve_p99_us']:.0f}" if r["ok"] else "-"
        ratio = f"{r['ratio_median']:.2f}" if r["ok"] else "-"
        lines.append(
            [
                *(_param_value(r, p) for p in params),
                str(r["runs"]),
                str(r["errors"]),
                rate("success"),
                rate("strict"),
                rate("held"),
                track,
                ratio,
                visits,
                solve,
            ]
        )
    return aligned(head, lines)


def rate_text(r: dict[str, Any], name: str) -> str:
    """A summary row's rate ``name`` with its 95 % interval, ``-`` when it has none (and "of M" when fewer rows
    recorded it: ``held`` of an earlier vsmpc)."""
    if not r["ok"] or math.isnan(r[f"{name}_rate"]):
        return "-"
    text = f"{r[f'{name}_rate']:.3f} [{r[f'{name}_lo']:.3f}, {r[f'{name}_hi']:.3f}]"
    runs = r.get(f"{name}_runs", r["ok"])  # held: fewer when rows of an earlier vsmpc lack it
    return text if runs == r["ok"] else f"{text} of {runs}"


def aligned(head: Sequence[str], lines: Sequence[Sequence[str]]) -> str:
    """A table as text, every column right-aligned to its widest cell."""
    widths = [max(len(h), *(len(line[i]) for line in lines)) if lines else len(h) for i, h in enumerate(head)]
    out = ["  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True))]
    out += ["  ".join(c.rjust(w) for c, w in zip(line, widths, strict=True)) for line in lines]
    return "\n".join(out)


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def rates_figure(table: Sequence[dict[str, Any]], axes: Sequence[tuple[str, Sequence[Any]]], title: str) -> Any:
    """Success, strict and held rate against the swept parameter, with 95 % Wilson interval bars.

    Held (the real relative errors within ``|δ⁻|``, :func:`vsmpc.results.held_ratio`) is drawn beside
    strict because it is the same criterion for every estimator, where strict is each estimator's own.
    The x axis is the first parameter with more than one value (``horizon`` if none has); each
    combination of the other swept parameters is one series.
    """
    from matplotlib.figure import Figure

    swept = [name for name, values in axes if len(values) > 1]
    x_name = swept[0] if swept else axes[0][0]
    x_values = list(dict(axes)[x_name])
    group_names = [name for name in swept if name != x_name]
    numeric = _numeric(x_values)
    fig = Figure(figsize=(14, 4.2), layout="constrained")
    panels = fig.subplots(1, 3, sharey=True)
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for row in table:
        groups.setdefault(tuple(row[g] for g in group_names), []).append(row)
    n_groups = len(groups)
    for ax, name, label in zip(
        panels,
        ("success", "strict", "held"),
        (
            "success (tracking ≤ 0.1 m, p/p_max < 3)",
            "strict (moreover p_j ≤ p_max_j, the estimator's own)",
            "held (real relative errors ≤ |δ⁻| throughout)",
        ),
        strict=True,
    ):
        for gi, (gkey, rows) in enumerate(groups.items()):
            rows = [r for r in rows if r["ok"]]
            xs_raw = [r[x_name] for r in rows]
            if numeric:
                span = (max(x_values) - min(x_values)) if len(x_values) > 1 else 1.0
                xs = [float(v) + (gi - (n_groups - 1) / 2) * 0.012 * span for v in xs_raw]
            else:
                xs = [x_values.index(v) + (gi - (n_groups - 1) / 2) * 0.08 for v in xs_raw]
            y = np.array([r[f"{name}_rate"] for r in rows])
            lo = np.array([r[f"{name}_lo"] for r in rows])
            hi = np.array([r[f"{name}_hi"] for r in rows])
            legend = ", ".join(f"{g} = {v}" for g, v in zip(group_names, gkey, strict=True)) or None
            ax.errorbar(xs, y, yerr=[y - lo, hi - y], marker="o", capsize=4, linestyle="-", label=legend)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel(x_name)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(True, alpha=0.3)
        if numeric:
            ax.set_xticks([float(v) for v in x_values])
        else:
            ax.set_xticks(range(len(x_values)), [str(v) for v in x_values])
        if group_names:
            ax.legend(fontsize=8)
    panels[0].set_ylabel("rate (95 % Wilson interval)")
    fig.suptitle(title, fontsize=11)
    return fig


def write_rates_png(
    table: Sequence[dict[str, Any]], axes: Sequence[tuple[str, Sequence[Any]]], title: str, path: Path
) -> None:
    """``rates.png`` (matplotlib's Agg canvas; written atomically)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = rates_figure(table, axes, title)
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    write_bytes(path, buf.getvalue())
