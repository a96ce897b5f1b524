"""Monte Carlo sweeps: cells (products of parameter values) × seeds, run on a pool or a Dask cluster.

A **cell** is one combination of parameter values (``horizon``, ``solver``, and any scenario fields
given with ``--set``); a **run** is a cell with a seed. Every cell runs every seed, and the same seed
gives the same noise in every cell (docs/interpretation.md §10), so cells are paired: ``vsmpc stats
DIR --pair CELL_A CELL_B`` (:mod:`vsmpc.paired`) compares two cells on the seeds both ran.

The sweep folder ``DIR`` holds:

- ``sweep.json``: the settings (base scenario, parameters and their values, seeds, steps). Running
  again into ``DIR`` resumes the sweep if the settings are the same, extends it if only seeds were
  added (the old rows stay, the new seeds run), and refuses (InputError, exit 2) any other change.
  The engine and the number of workers are not settings: they do not change results.
- ``results.jsonl``: one JSON object per finished run, appended by the main process as the run
  finishes, written at once (an interrupted or killed sweep keeps every row) and fsynced every
  half second and at the end. On resume, rows already there are skipped (key: cell and seed), a
  half-written last line (a kill during the write) is discarded, and no row is ever written twice.
  A row is ``{"cell", "seed", "horizon", "solver", "status": "ok"|"error", "error", "metrics", "timing"}``;
  ``metrics`` are :func:`vsmpc.results.metrics` without the wall-clock entries, which are in
  ``timing``. For a deterministic solver (``qp``) ``metrics`` are bit-identical whatever the engine
  or the number of workers. COBYLA stops at a wall-clock cap (40 ms a call), so its runs depend on
  the machine's speed and load, and are not reproducible even on one engine, unless the cap is
  off (``--set solver.cobyla_max_time=0``: evaluation cap only).
- ``summary.csv`` (and ``summary.parquet`` if pyarrow is installed) and ``rates.png``: see
  :mod:`vsmpc.stats`, rewritten at the end of every invocation from all rows.

The base scenario may be a fleet (:class:`~vsmpc.fleet.scenario.FleetScenario`, ``vsmpc sweep two-uavs``):
its runs are :class:`~vsmpc.fleet.loop.FleetLoop`'s, its rows' ``metrics``
:func:`vsmpc.fleet.log.fleet_metrics`'s and its summary columns a fleet's (:mod:`vsmpc.fleet.sweep`).

A run that raises becomes an error row (its exception and message) and the sweep goes on; so does
a run that exceeds the optional time limit (its worker is killed) and a run whose worker process
died twice (:class:`LocalPool`). Error rows are done and are not retried on resume
(``retry_errors`` drops them first). On Dask, a run that kills its workers repeatedly is an error
row (``KilledWorker``); a lost cluster stops the sweep with :class:`SweepAborted`, keeping every
row already written, and the same command resumes it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from vsmpc.errors import InputError
from vsmpc.fleet.scenario import FleetScenario
from vsmpc.sweep.engines import (
    DaskEngine,
    LocalPool,
    RunFunction,
    WorkerDied,
    error_row,
    run_metrics,
    run_row,
)
from vsmpc.sweep.spec import (
    FORMAT,
    RESULTS_FILE,
    SETTINGS_FILE,
    TIMING_KEYS,
    Sweep,
    SweepAborted,
    Task,
    apply_set,
    cell_key,
    parse_controllers,
    parse_horizons,
    parse_seeds,
    parse_set,
    parse_solvers,
)
from vsmpc.sweep.store import _Appender, _locked, _rewrite, _row_key, check_folder, load_rows, prepare
from vsmpc.workers import start_worker_server

__all__ = [
    "FORMAT",
    "RESULTS_FILE",
    "SETTINGS_FILE",
    "TIMING_KEYS",
    "DaskEngine",
    "LocalPool",
    "Outcome",
    "RunFunction",
    "Sweep",
    "SweepAborted",
    "Task",
    "WorkerDied",
    "apply_set",
    "cell_key",
    "error_row",
    "load_rows",
    "parse_controllers",
    "parse_horizons",
    "parse_seeds",
    "parse_set",
    "parse_solvers",
    "prepare",
    "rows_frame",
    "run_metrics",
    "run_row",
    "run_sweep",
    "summary_table",
    "write_summary",
]


def rows_frame(folder: str | Path) -> Any:
    """The rows of the sweep folder ``folder`` (``results.jsonl``) as a pandas DataFrame, one row per run:
    ``cell`` (its key), ``cell.<parameter>``, ``seed``, ``horizon``, ``solver``, ``status``, ``error``, then
    the metrics and timings flattened into columns (``success``, ``visits_robot1``,
    ``tracking_error_nominal_robot2``, ``status_counts_VIOLATION``, ``wall_time``; :mod:`vsmpc.frames`),
    ``attrs["units"]`` the unit of each column that has one. The folder is only read. Needs
    ``pip install 'vsmpc[frames]'``."""
    from vsmpc.fleet.sweep import is_fleet_metrics
    from vsmpc.fleet.sweep import metric_columns as fleet_columns
    from vsmpc.frames import METRIC_UNITS, metric_columns, need

    pd = need("pandas", "vsmpc.sweep.rows_frame()")
    out = Path(folder)
    if not out.is_dir() or out.is_symlink():
        raise InputError("SWEEP_DIR", str(out), "not a folder")
    records, units = [], {}
    for row in load_rows(out, repair=False, option="SWEEP_DIR"):  # only read: a partial last row is left out
        cell = row.get("cell") or {}
        rec: dict[str, Any] = {"cell": cell_key(cell), **{f"cell.{k}": v for k, v in cell.items()}}
        for key in ("seed", "horizon", "solver", "status", "error"):
            rec[key] = row.get(key)
        metrics = row.get("metrics") or {}
        n_targets = len(metrics["visits"]) if isinstance(metrics.get("visits"), list) else None
        fleet = is_fleet_metrics(metrics)  # per camera and per robot (vsmpc.fleet.sweep)
        for group in (metrics, row.get("timing") or {}):
            for name, value in group.items():
                cols = fleet_columns(name, value) if fleet else metric_columns(name, value, n_targets)
                rec.update(cols)
                if name in METRIC_UNITS:
                    units.update(dict.fromkeys(cols, METRIC_UNITS[name]))
        records.append(rec)
    frame = pd.DataFrame.from_records(records)
    frame.attrs["units"] = units
    return frame


@dataclass
class Outcome:
    """What :func:`run_sweep` did: the rows (in task order), how many it ran now, the summary table."""

    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    table: list[dict[str, Any]] = field(default_factory=list)


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    run: RunFunction = run_metrics,
    progress: Callable[[int, int, dict[str, Any] | None], None] | None = None,
    retry_errors: bool = False,
    summarise: bool = True,
    timeout: float | None = None,
    engine: str = "auto",
) -> Outcome:
    """Run (or resume) ``sweep`` into ``out``; returns every row and the summary.

    ``run`` is the function a worker calls for each task (the injection point of tests; it must be
    picklable, i.e. defined at module level). ``progress(done, total, row)`` is called once with
    ``row=None`` before the first run and after each run. ``scheduler`` (an address or a
    ``distributed`` cluster object) selects Dask; otherwise a local pool of ``workers`` processes
    (default ``os.cpu_count()``, fewer if the available memory holds fewer; at most 4 per core and what
    the available memory holds at about 165 MB each, :func:`vsmpc.validation.check_workers`), where a run
    longer than ``timeout`` seconds becomes an error row.
    ``engine`` is the closed loop's (:mod:`vsmpc.engine`: ``auto``, ``compiled``, ``python``); it is not a
    setting of the sweep (the rows are the same bit for bit), and ``compiled`` is refused before anything
    is written for a cell the compiled loop cannot run.
    """
    out = Path(out)
    if scheduler is None:
        from vsmpc.validation import check_workers

        check_workers(workers)  # at most 4 per core and what the memory holds, before any process starts
        start_worker_server(fleet=isinstance(sweep.scenario, FleetScenario))
    tasks = sweep.tasks()  # validates every cell before anything is written
    if engine != "auto":
        tasks = [dataclasses.replace(t, engine=engine) for t in tasks]
        _check_engine(tasks)
    if scheduler is not None and timeout is not None:
        raise InputError("--timeout", timeout, "works with the local pool only (Dask cannot stop a running task)")
    pool: LocalPool | DaskEngine = DaskEngine(scheduler) if scheduler is not None else LocalPool(workers, timeout)
    try:
        check_folder(out)
        out.mkdir(parents=True, exist_ok=True)
        with _locked(out):  # before sweep.json is written: two sweeps started together cannot mix
            prepare(out, sweep)
            return _run_locked(sweep, out, tasks, pool, run, progress, retry_errors, summarise)
    finally:
        pool.close()


def _run_locked(
    sweep: Sweep,
    out: Path,
    tasks: list[Task],
    engine: LocalPool | DaskEngine,
    run: RunFunction,
    progress: Callable[[int, int, dict[str, Any] | None], None] | None,
    retry_errors: bool,
    summarise: bool,
) -> Outcome:
    rows = load_rows(out)
    if retry_errors and any(r["status"] == "error" for r in rows):
        rows = [r for r in rows if r["status"] != "error"]
        _rewrite(out, rows)
    done = {_row_key(r) for r in rows}
    todo = [t for t in tasks if t.key not in done]
    total = len(tasks)
    if progress is not None:
        progress(total - len(todo), total, None)
    fn = partial(run_row, run=run)
    if summarise and todo:  # the figure's imports (0.5 s) while the workers start, not after the last run
        threading.Thread(target=_import_figure_code, daemon=True).start()
    rows_iter: Iterator[dict[str, Any]] = engine.rows(fn, todo) if todo else iter(())
    appender = _Appender(out / RESULTS_FILE)
    ran = 0
    try:
        for row in rows_iter:
            key = _row_key(row)
            if key in done:  # cannot happen with the engines above; never write a row twice
                continue
            appender.append(row)
            done.add(key)
            rows.append(row)
            ran += 1
            if progress is not None:
                progress(total - len(todo) + ran, total, row)
    finally:  # stop the engine first: a writer error (a full disk) must not leave workers running
        close = getattr(rows_iter, "close", None)
        try:
            if close is not None:
                close()
        finally:
            appender.close()
    order = {t.key: i for i, t in enumerate(tasks)}
    rows.sort(key=lambda r: order.get(_row_key(r), len(order)))
    outcome = Outcome(rows=rows, ran=ran, skipped=total - len(todo))
    if summarise:
        outcome.table = write_summary(sweep, out, rows)
    return outcome


def _import_figure_code() -> None:
    with contextlib.suppress(Exception):  # only a head start: write_summary imports them anyway
        import matplotlib.backends.backend_agg
        import matplotlib.figure  # noqa: F401


def _check_engine(tasks: Sequence[Task]) -> None:
    """Build one closed loop per cell with the tasks' engine: an unknown engine, or ``compiled`` for a cell it
    cannot run, is an InputError before the sweep starts."""
    from vsmpc.closed_loop import ClosedLoop
    from vsmpc.fleet.sweep import check_fleet_engine

    seen: set[str] = set()
    for t in tasks:
        key = cell_key(t.cell)
        if key in seen:
            continue
        seen.add(key)
        if isinstance(t.scenario, FleetScenario):
            check_fleet_engine(t)
        else:
            ClosedLoop(
                t.scenario, horizon=t.horizon, solver=t.solver, steps=1, controller=t.controller, engine=t.engine
            )


def summary_table(sweep: Sweep, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary row per cell (cells in sweep order, each cell's rows in seed order)."""
    from vsmpc.fleet.sweep import summarise_fleet_cell
    from vsmpc.stats import summarise_cell

    by_cell: dict[str, list[dict[str, Any]]] = {}
    seed_index = {s: i for i, s in enumerate(sweep.seeds)}
    for r in rows:
        by_cell.setdefault(cell_key(r["cell"]), []).append(r)
    table = []
    for cell in sweep.cells():
        cell_rows = sorted(by_cell.get(cell_key(cell), []), key=lambda r: seed_index.get(r["seed"], -1))
        if isinstance(sweep.scenario, FleetScenario):
            table.append(summarise_fleet_cell(cell, cell_rows, sweep.scenario))
        else:
            table.append(summarise_cell(cell, cell_rows, sweep.scenario.n_robots + 1))
    return table


def write_summary(sweep: Sweep, out: Path, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Write ``summary.csv``, ``summary.parquet`` (if pyarrow) and ``rates.png``; return the table."""
    from vsmpc import stats

    table = summary_table(sweep, rows)
    stats.write_csv(table, out / "summary.csv")
    stats.write_parquet(table, out / "summary.parquet")
    n = len(sweep.seeds)
    title = f"{sweep.scenario.name}: {n} seed{'s' if n != 1 else ''} per cell, 95 % Wilson intervals"
    stats.write_rates_png(table, sweep.axes, title, out / "rates.png")
    return table
