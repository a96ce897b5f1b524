"""``vsmpc consistency SWEEP_DIR``: the estimators' NEES over the runs of a sweep (:mod:`vsmpc.consistency`).

The sweep's rows hold metrics, not trajectories, so the command runs each finished run of the
folder again (same cell, same seed: the same run for the deterministic ``dp`` and ``qp`` solvers,
and for ``cobyla`` with its wall-clock cap off, solver.cobyla_max_time = 0; with the cap, a COBYLA
re-run is another run of the cell, and the command says so in one warning line) and computes its
NEES series. It prints a table per cell and target, and writes
``SWEEP_DIR/consistency.csv`` and ``SWEEP_DIR/nees.png`` (one panel per cell).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

EPILOG = """examples:
  vsmpc sweep --seeds 0:50 --horizon 22 --estimator paper,kalman --out runs/sweep-estimators
  vsmpc consistency runs/sweep-estimators
"""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    p = sub.add_parser(
        "consistency",
        help="NEES of the estimators over a sweep's runs, with its 95%% chi-square band",
        description=__doc__.split("\n\n")[1] if __doc__ else None,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("sweep_dir", type=Path, metavar="SWEEP_DIR", help="a folder written by vsmpc sweep")
    p.add_argument(
        "--runs", type=int, default=None, metavar="M", help="use the first M finished seeds of each cell (default: all)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    p.set_defaults(func=cmd_consistency)


def cmd_consistency(args: argparse.Namespace) -> int:
    from vsmpc import consistency
    from vsmpc.errors import InputError
    from vsmpc.outputs import check_output, write_output
    from vsmpc.progress import progress
    from vsmpc.stats import state_names, write_csv
    from vsmpc.sweep import Sweep, cell_key, load_rows
    from vsmpc.sweep.engines import run_log
    from vsmpc.sweep.store import read_settings

    folder: Path = args.sweep_dir
    if args.runs is not None and args.runs < 1:
        raise InputError("--runs", args.runs, "must be >= 1")
    if not folder.is_dir():
        raise InputError("SWEEP_DIR", str(folder), "not a sweep folder (not a folder)")
    try:
        settings = read_settings(folder, "SWEEP_DIR")  # bounded, nesting checked, vsmpc's format
    except InputError as exc:
        raise InputError(
            "SWEEP_DIR", str(folder), f"not a sweep folder (sweep.json: {exc.problem.removeprefix('sweep.json: ')})"
        ) from None
    try:
        sweep = Sweep.from_settings(settings["settings"])
    except InputError as exc:
        raise InputError("SWEEP_DIR", str(folder), f"not a sweep folder: sweep.json: {exc}") from None
    except (ValueError, KeyError, TypeError, RecursionError) as exc:
        raise InputError(
            "SWEEP_DIR", str(folder), f"not a sweep folder (sweep.json: {exc.__class__.__name__})"
        ) from None
    outputs = (folder / "consistency.csv", folder / "nees.png")
    for path in outputs:  # before the runs: a file there that vsmpc did not write is refused
        check_output(path, "SWEEP_DIR", force=False, own=True)
    done = {
        (cell_key(r["cell"]), int(r["seed"]))
        for r in load_rows(folder, repair=False, option="SWEEP_DIR")
        if r.get("status") == "ok"
    }
    by_cell: dict[str, list[Any]] = {}
    for task in sweep.tasks():
        if (cell_key(task.cell), task.seed) in done:
            group = by_cell.setdefault(cell_key(task.cell), [])
            if args.runs is None or len(group) < args.runs:
                group.append(task)
    if not by_cell:
        raise InputError("SWEEP_DIR", str(folder), "has no finished runs")
    capped = _wall_clock_cells(by_cell.values())
    if capped:
        print(
            f"warning: {capped} cell{'s' if capped > 1 else ''} solved by COBYLA with its wall-clock cap "
            "(solver.cobyla_max_time > 0): the re-runs are not the recorded runs (they depend on the "
            "machine's speed and load); sweep with --set solver.cobyla_max_time=0 to re-run them exactly",
            file=sys.stderr,
        )
    from vsmpc.fleet.scenario import FleetScenario

    fleet = isinstance(sweep.scenario, FleetScenario)
    if isinstance(sweep.scenario, FleetScenario):  # each camera's state, then each robot's (fleet_nees)
        from vsmpc.fleet.log import fleet_nees
        from vsmpc.fleet.loop import run_fleet_log

        nc = sweep.scenario.n_cameras
        names = [f"camera {c + 1}" for c in range(nc)] + [f"robot {i + 1}" for i in range(sweep.scenario.n_robots)]
    else:
        names = state_names(sweep.scenario.n_robots + 1)  # the NEES is of each estimated state
    results = []
    with progress(sum(len(g) for g in by_cell.values()), "consistency", "run", enabled=not args.quiet) as bar:
        for tasks in by_cell.values():
            series = []
            for task in tasks:
                series.append(
                    fleet_nees(run_fleet_log(task).arrays) if fleet else consistency.nees(run_log(task).arrays)
                )
                bar.update(1)
            results.append(consistency.of_runs(tasks[0].cell, series))
    table = [row for res in results for row in res.rows(names)]
    write_output(outputs[0], lambda tmp: write_csv(table, tmp), "SWEEP_DIR", own=True)
    write_output(outputs[1], lambda tmp: _figure(results, names, sweep.scenario.tau, tmp), "SWEEP_DIR", own=True)
    if not args.quiet:
        print(_format(table))
        print(f"wrote {folder}/consistency.csv, {folder}/nees.png")
    return 0


def _wall_clock_cells(groups: Iterable[list[Any]]) -> int:
    """How many cells (their tasks) are COBYLA runs stopped by its wall-clock cap: their re-runs are not
    the recorded runs (:mod:`vsmpc.backends.cobyla`; the cap off, ``cobyla_max_time = 0``, they are)."""
    return sum(
        1
        for tasks in groups
        if tasks
        and tasks[0].controller == "mpc"
        and tasks[0].solver == "cobyla"
        and tasks[0].scenario.solver.cobyla_max_time > 0
    )


def _figure(results: list[Any], names: list[str], tau: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vsmpc.consistency import plot_nees

    fig, axes = plt.subplots(len(results), 1, figsize=(8, 2.6 * len(results)), squeeze=False, sharex=True)
    for res, ax in zip(results, axes[:, 0], strict=True):
        plot_nees(res, names, tau, ax=ax)
        ax.set_title(", ".join(f"{k}={v}" for k, v in res.cell.items()), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=110)
    plt.close(fig)


def _format(table: list[dict[str, Any]]) -> str:
    keys = [
        k
        for k in table[0]
        if k not in ("target", "runs", "mean_nees", "band_lo", "band_hi", "steps_in_band", "verdict")
    ]
    lines = []
    for r in table:
        cell = " ".join(f"{k}={r[k]}" for k in keys)
        lines.append(
            f"{cell:<40} {r['target']:<9} runs {r['runs']:>4}  mean NEES {r['mean_nees']:8.3f}  "
            f"band [{r['band_lo']:.3f}, {r['band_hi']:.3f}]  steps in band {r['steps_in_band']:.0%}  "
            f"{r['verdict']}"
        )
    return "\n".join(lines)
