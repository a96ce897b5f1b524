"""Monte Carlo sweeps: cells (products of parameter values) × seeds, run on a pool or a Dask cluster.

A **cell** is one combination of parameter values (``horizon``, ``solver``, and any scenario fields
given with ``--set``); a **run** is a cell with a seed. Every cell runs every seed, and the same seed
gives the same noise in every cell (NOTES "common random numbers"), so cells are paired.

The sweep folder ``DIR`` holds:

- ``sweep.json``: the settings (base scenario, parameters and their values, seeds, steps). Running
  again into ``DIR`` resumes the sweep if the settings are the same and refuses (InputError, exit 2)
  if they differ. The engine and the number of workers are not settings: they do not change results.
- ``results.jsonl``: one JSON object per finished run, appended by the main process as the run
  finishes, flushed and fsynced. On resume, rows already there are skipped (key: cell and seed), a
  half-written last line (a kill during the write) is discarded, and no row is ever written twice.
  A row is ``{"cell", "seed", "horizon", "solver", "status": "ok"|"error", "error", "metrics", "timing"}``;
  ``metrics`` are :func:`vsmpc.results.metrics` without the wall-clock entries, which are in
  ``timing``. For a deterministic solver (``qp``) ``metrics`` are bit-identical whatever the engine
  or the number of workers. COBYLA stops at a wall-clock cap (40 ms a call), so its runs depend on
  the machine's speed and load, and are not reproducible even on one engine, unless the cap is
  off (``--set solver.cobyla_max_time=0``: evaluation cap only).
- ``summary.csv`` (and ``summary.parquet`` if pyarrow is installed) and ``rates.png``: see
  :mod:`vsmpc.stats`, rewritten at the end of every invocation from all rows.

A run that raises becomes an error row (its exception and message) and the sweep goes on; so does
a run that exceeds the optional time limit (its worker is killed) and a run whose worker process
died twice (:class:`LocalPool`). Error rows are done and are not retried on resume
(``retry_errors`` drops them first). On Dask, a run that kills its workers repeatedly is an error
row (``KilledWorker``); a lost cluster stops the sweep with :class:`SweepAborted`, keeping every
row already written, and the same command resumes it.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import multiprocessing
import os
import signal
import socket
import tempfile
import time
import tomllib
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from vsmpc.errors import InputError
from vsmpc.scenario import Scenario, from_dict

SETTINGS_FILE = "sweep.json"
RESULTS_FILE = "results.jsonl"
FORMAT = 1
SOLVERS = ("qp", "cobyla")
TIMING_KEYS = ("wall_time", "solve_time_median", "solve_time_p99", "solve_time_max")
"""Entries of :func:`vsmpc.results.metrics` measured with a clock; rows keep them apart in ``timing``."""


class SweepAborted(RuntimeError):
    """The engine failed (the Dask cluster went away); rows written so far are kept."""


# ----------------------------------------------------------------------------------------
# Parameters


def _tokens(option: str, text: str) -> list[str]:
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        raise InputError(option, text, "expected a comma-separated list of values, e.g. 1,5,10")
    return items


def _no_duplicates(option: str, values: Sequence[Any]) -> None:
    seen: list[Any] = []
    for v in values:
        if v in seen:
            raise InputError(option, v, "value given twice")
        seen.append(v)


def parse_seeds(text: str) -> tuple[int, ...]:
    """``0:500`` (start:stop, stop excluded), ``3``, ``0,4,9`` or a mix (``0:10,20:30``)."""
    seeds: list[int] = []
    for tok in _tokens("--seeds", text):
        try:
            bounds = [int(b) for b in tok.split(":")]
        except ValueError:
            raise InputError("--seeds", tok, "expected an integer or a range START:STOP") from None
        if len(bounds) == 1:
            seeds.append(bounds[0])
        elif len(bounds) == 2:
            if bounds[1] <= bounds[0]:
                raise InputError("--seeds", tok, "empty range: STOP must be > START (STOP is excluded)")
            seeds.extend(range(bounds[0], bounds[1]))
        else:
            raise InputError("--seeds", tok, "expected an integer or a range START:STOP")
    if any(s < 0 for s in seeds):
        raise InputError("--seeds", min(seeds), "seeds must be >= 0")
    _no_duplicates("--seeds", seeds)
    return tuple(seeds)


def parse_horizons(text: str) -> tuple[int | str, ...]:
    """``1,5,22`` or ``auto`` (eq. (27)); integers ≥ 1."""
    out: list[int | str] = []
    for tok in _tokens("--horizon", text):
        if tok == "auto":
            out.append("auto")
            continue
        try:
            n = int(tok)
        except ValueError:
            raise InputError("--horizon", tok, "expected an integer >= 1 or 'auto'") from None
        if n < 1:
            raise InputError("--horizon", n, "must be >= 1")
        out.append(n)
    _no_duplicates("--horizon", out)
    return tuple(out)


def parse_solvers(text: str) -> tuple[str, ...]:
    out = _tokens("--solver", text)
    for s in out:
        if s not in SOLVERS:
            raise InputError("--solver", s, f"unknown solver (known: {', '.join(SOLVERS)})")
    _no_duplicates("--solver", out)
    return tuple(out)


def _scalar(text: str) -> Any:
    """A value as TOML reads it (1 → int, 0.05 → float, true → bool, "x" → str), else the bare text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _locate(data: Any, parts: Sequence[str], field: str) -> tuple[Any, str | int]:
    """The container of the field ``parts`` in a scenario's ``to_dict()`` and the key in it."""
    node = data
    for depth, part in enumerate(parts):
        where = ".".join(parts[:depth]) or "the scenario"
        if isinstance(node, list):
            try:
                key: str | int = int(part)
            except ValueError:
                raise InputError(f"--set {field}", part, f"{where} is a list: expected an index") from None
            if not 0 <= int(key) < len(node):
                raise InputError(f"--set {field}", part, f"index out of range: {where} has {len(node)} entries")
        elif isinstance(node, dict):
            key = part
            if key not in node:
                known = ", ".join(sorted(node))
                raise InputError(f"--set {field}", part, f"unknown field in {where} (known: {known})")
        else:
            raise InputError(f"--set {field}", part, f"{where} is a value, not a table")
        if depth == len(parts) - 1:
            value = node[key]
            if isinstance(value, (dict, list)):
                raise InputError(f"--set {field}", field, "not a single value (set its entries one by one)")
            return node, key
        node = node[key]
    raise InputError("--set", field, "empty field name")


def apply_set(scenario: Scenario, field_path: str, value: Any) -> Scenario:
    """The scenario with one field of its TOML tables (``robots.0.sigma``) changed, validated again."""
    data = scenario.to_dict()
    node, key = _locate(data, field_path.split("."), field_path)
    node[key] = value
    try:
        return from_dict(data, name=scenario.name)
    except InputError as exc:
        raise InputError(f"--set {field_path}", value, f"rejected: {exc.field}: {exc.problem}") from None


def parse_set(text: str, scenario: Scenario) -> tuple[str, tuple[Any, ...]]:
    """``FIELD=V1,V2,…`` → (field, values); the field and every value are checked on ``scenario``."""
    if "=" not in text:
        raise InputError("--set", text, "expected FIELD=V1,V2,... (e.g. robots.0.sigma=0.05,0.09)")
    name, _, values_text = text.partition("=")
    name = name.strip()
    parts = name.split(".")
    if not name or any(not p for p in parts):
        raise InputError("--set", text, "expected FIELD=V1,V2,... with a dotted field name")
    if name == "simulation.horizon":
        raise InputError("--set", name, "use --horizon to sweep the horizon")
    if name == "name":
        raise InputError("--set", name, "the scenario's name cannot be swept")
    values = tuple(_scalar(t) for t in _tokens(f"--set {name}", values_text))
    _no_duplicates(f"--set {name}", values)
    for v in values:
        apply_set(scenario, name, v)
    return name, values


# ----------------------------------------------------------------------------------------
# The sweep: settings, cells, tasks


@dataclass(frozen=True)
class Task:
    """One run: a cell's scenario, horizon and solver, with a seed."""

    cell: dict[str, Any]
    seed: int
    scenario: Scenario
    horizon: int
    solver: str
    steps: int | None

    @property
    def key(self) -> tuple[str, int]:
        return cell_key(self.cell), self.seed


def cell_key(cell: dict[str, Any]) -> str:
    return json.dumps(cell, separators=(",", ":"))


@dataclass(frozen=True)
class Sweep:
    """What to run: a base scenario, the parameters with their values, the seeds, the steps."""

    scenario: Scenario
    seeds: tuple[int, ...]
    horizons: tuple[int | str, ...] = ()
    solvers: tuple[str, ...] = ("qp",)
    sets: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    steps: int | None = None

    def __post_init__(self) -> None:
        if not self.seeds:
            raise InputError("--seeds", "", "no seeds")
        if self.steps is not None and self.steps < 1:
            raise InputError("--steps", self.steps, "must be >= 1")
        names = [name for name, _ in self.sets]
        for name in names:
            if names.count(name) > 1:
                raise InputError("--set", name, "field given twice (give all its values at once: F=V1,V2)")

    @property
    def axes(self) -> list[tuple[str, tuple[Any, ...]]]:
        horizons = self.horizons or (self.scenario.horizon,)
        return [("horizon", tuple(horizons)), ("solver", tuple(self.solvers)), *self.sets]

    def cells(self) -> list[dict[str, Any]]:
        names = [n for n, _ in self.axes]
        return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(v for _, v in self.axes))]

    def settings(self) -> dict[str, Any]:
        """What ``sweep.json`` records and a resume must match (JSON-normalised)."""
        raw = {
            "scenario": self.scenario.to_dict(),
            "parameters": [[n, list(v)] for n, v in self.axes],
            "seeds": list(self.seeds),
            "steps": self.steps,
        }
        out: dict[str, Any] = json.loads(json.dumps(raw))
        return out

    def tasks(self) -> list[Task]:
        """Every run, cells in order and seeds in order within each (all cells validated first)."""
        from vsmpc.horizon import resolve

        out: list[Task] = []
        for cell in self.cells():
            s = self.scenario
            for name, value in cell.items():
                if name not in ("horizon", "solver"):
                    s = apply_set(s, name, value)
            s = s.with_(horizon=cell["horizon"])
            n = resolve(s)
            out.extend(Task(cell, seed, s, n, cell["solver"], self.steps) for seed in self.seeds)
        return out


# ----------------------------------------------------------------------------------------
# One run (in a worker)


def run_metrics(task: Task) -> dict[str, Any]:
    """Simulate one run and return :func:`vsmpc.results.metrics` (the default run function)."""
    from vsmpc.results import metrics
    from vsmpc.simulation import simulate

    log = simulate(task.scenario, horizon=task.horizon, solver=task.solver, seed=task.seed, steps=task.steps)
    return metrics(log)


RunFunction = Callable[[Task], dict[str, Any]]


def _base_row(task: Task) -> dict[str, Any]:
    return {"cell": task.cell, "seed": task.seed, "horizon": task.horizon, "solver": task.solver}


def error_row(task: Task, exc: BaseException, elapsed: float | None = None) -> dict[str, Any]:
    tb = traceback.extract_tb(exc.__traceback__)
    where = f"{Path(tb[-1].filename).name}:{tb[-1].lineno} in {tb[-1].name}" if tb else None
    row = _base_row(task) | {"status": "error", "error": f"{type(exc).__name__}: {exc}", "where": where}
    row["timing"] = {"wall_time": elapsed, "worker": _worker_name()}
    return row


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_row(task: Task, run: RunFunction = run_metrics) -> dict[str, Any]:
    """The row of one run: ``run(task)``'s metrics, or an error row if it raises (never raises)."""
    start = time.perf_counter()
    try:
        m = dict(run(task))
    except Exception as exc:
        return error_row(task, exc, time.perf_counter() - start)
    timing = {k: m.pop(k) for k in TIMING_KEYS if k in m}
    timing["worker"] = _worker_name()
    return _base_row(task) | {"status": "ok", "error": None, "metrics": m, "timing": timing}


# ----------------------------------------------------------------------------------------
# Engines: each yields rows in the order runs finish


class WorkerDied(RuntimeError):
    """A worker process died while running a run (twice: the run is recorded as an error row)."""


def _worker_main(conn: Any, fn: Callable[[Task], dict[str, Any]]) -> None:
    """A local worker: receive a task, send its row, until told to stop or the parent goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the process group; the parent handles it
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(fn(task))


@dataclass
class _Slot:
    proc: Any
    conn: Any
    task: Task | None = None
    started: float = 0.0


class LocalPool:
    """A pool of ``workers`` local processes (spawned: no inherited threads or state).

    Each worker runs one task at a time, so the pool knows which run each worker is on: a run that
    exceeds ``timeout`` seconds has its worker killed and becomes an error row (``TimeoutError``);
    a worker that dies is replaced and its run tried once more, then recorded as an error row
    (:class:`WorkerDied`). Either way the sweep goes on. (NLopt's COBYLA can loop inside one call,
    ignoring its time and evaluation caps, where only killing the process stops it.)
    """

    RETRIES = 1

    def __init__(self, workers: int | None = None, timeout: float | None = None) -> None:
        self.workers = (os.cpu_count() or 1) if workers is None else workers
        if self.workers < 1:
            raise InputError("--workers", self.workers, "must be >= 1")
        if timeout is not None and not timeout > 0:
            raise InputError("--timeout", timeout, "must be > 0 seconds")
        self.timeout = timeout

    def close(self) -> None:
        pass

    def rows(self, fn: Callable[[Task], dict[str, Any]], tasks: Sequence[Task]) -> Iterator[dict[str, Any]]:
        from collections import deque
        from multiprocessing.connection import wait as wait_ready

        ctx = multiprocessing.get_context("spawn")
        queue = deque(tasks)
        crashes: dict[tuple[str, int], int] = {}
        slots: list[_Slot] = []

        def start() -> _Slot:
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker_main, args=(child, fn), daemon=True, name="vsmpc-sweep-worker")
            proc.start()
            child.close()
            return _Slot(proc, parent)

        def assign(slot: _Slot) -> None:
            slot.task = queue.popleft() if queue else None
            if slot.task is not None:
                slot.started = time.monotonic()
                slot.conn.send(slot.task)

        def replace(slot: _Slot) -> _Slot:
            with contextlib.suppress(Exception):
                slot.proc.kill()
            slot.proc.join(5)
            slot.conn.close()
            new = start()
            slots[slots.index(slot)] = new
            return new

        clean = False
        try:
            for _ in range(min(self.workers, len(queue))):
                slots.append(start())
            for slot in slots:
                assign(slot)
            while True:
                busy = [sl for sl in slots if sl.task is not None]
                if not busy:
                    break
                wait_for = None
                if self.timeout is not None:
                    wait_for = max(0.0, min(sl.started for sl in busy) + self.timeout - time.monotonic())
                wait_ready([sl.conn for sl in busy] + [sl.proc.sentinel for sl in busy], timeout=wait_for)
                now = time.monotonic()
                for slot in busy:
                    task = slot.task
                    assert task is not None
                    row = None
                    if slot.conn.poll():
                        try:
                            row = slot.conn.recv()
                        except (EOFError, OSError):
                            row = None
                    if row is not None:
                        yield row
                        assign(slot)
                    elif not slot.proc.is_alive() or slot.conn.closed:
                        code = slot.proc.exitcode
                        crashes[task.key] = crashes.get(task.key, 0) + 1
                        new = replace(slot)
                        if crashes[task.key] > self.RETRIES:
                            yield error_row(task, WorkerDied(
                                f"the worker process died running this run (exit code {code}), "
                                f"{crashes[task.key]} times"))
                        else:
                            queue.appendleft(task)
                        assign(new)
                    elif self.timeout is not None and now - slot.started >= self.timeout:
                        new = replace(slot)
                        yield error_row(task, TimeoutError(
                            f"the run took more than {self.timeout:g} s (--timeout); its worker was stopped"),
                            now - slot.started)
                        assign(new)
            clean = True
        finally:
            for slot in slots:
                if clean:
                    with contextlib.suppress(Exception):
                        slot.conn.send(None)
                else:  # interrupted: do not wait for the runs in progress
                    with contextlib.suppress(Exception):
                        slot.proc.kill()
            for slot in slots:
                slot.proc.join(5)
                if slot.proc.is_alive():
                    slot.proc.kill()
                    slot.proc.join()
                slot.conn.close()


class DaskEngine:
    """An existing Dask distributed cluster (``vsmpc[dask]``): connects on creation."""

    def __init__(self, address: Any) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise InputError("--scheduler", address, "needs Dask: pip install 'vsmpc[dask]'") from None
        try:
            self.client = Client(address, timeout="10s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError("--scheduler", address, f"cannot connect: {type(exc).__name__}: {exc}") from None

    def close(self) -> None:
        self.client.close()

    def rows(self, fn: Callable[[Task], dict[str, Any]], tasks: Sequence[Task]) -> Iterator[dict[str, Any]]:
        """Rows in the order runs finish; at most a few runs per worker thread are queued at a time."""
        from distributed import KilledWorker, as_completed

        client = self.client
        window = max(4, 4 * sum(client.nthreads().values()))
        todo = iter(tasks)
        task_of: dict[Any, Task] = {}
        queue = as_completed(loop=client.loop)

        def submit(t: Task) -> None:
            fut = client.submit(fn, t, pure=False)
            task_of[fut.key] = t
            queue.add(fut)

        try:
            for t in itertools.islice(todo, window):
                submit(t)
            for fut in queue:
                task = task_of.pop(fut.key)
                try:
                    row = fut.result()
                except KilledWorker as exc:  # the run killed every worker Dask tried it on: its own fault
                    row = error_row(task, exc)
                except Exception as exc:  # cancelled, or the cluster went away: not the run's fault
                    raise SweepAborted(f"the Dask cluster failed ({type(exc).__name__}: {exc})") from exc
                fut.release()
                yield row
                nxt = next(todo, None)
                if nxt is not None:
                    submit(nxt)
        finally:
            left = list(queue.futures)
            if left:
                with contextlib.suppress(Exception):
                    client.cancel(left)


# ----------------------------------------------------------------------------------------
# The sweep folder


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _first_difference(old: dict[str, Any], new: dict[str, Any]) -> str:
    for k in sorted(set(old) | set(new)):
        if old.get(k) != new.get(k):
            return k
    return "?"


def prepare(out: Path, sweep: Sweep) -> None:
    """Create ``out`` with ``sweep.json``, or check that its settings are ``sweep``'s."""
    settings = sweep.settings()
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "exists and is not a folder")
    path = out / SETTINGS_FILE
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))["settings"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError("--out", str(out), f"cannot read {SETTINGS_FILE}: {type(exc).__name__}") from None
        if old != settings:
            raise InputError(
                "--out", str(out),
                f"holds a sweep with different settings ({_first_difference(old, settings)} differ); "
                "run the same command to resume it, or use another folder",
            )
        return
    if out.exists() and any(not f.name.startswith(".") for f in out.iterdir()):  # our temporary files are hidden
        raise InputError("--out", str(out), f"folder is not empty and has no {SETTINGS_FILE}: not a sweep folder")
    out.mkdir(parents=True, exist_ok=True)
    from vsmpc.results import versions

    doc = {"format": FORMAT, "settings": settings, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "versions": versions()}
    fd, tmp = tempfile.mkstemp(prefix=f".{SETTINGS_FILE}.", dir=out)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(json.dumps(doc, indent=1) + "\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(out)


def _row_key(row: dict[str, Any]) -> tuple[str, int]:
    return cell_key(row["cell"]), int(row["seed"])


def load_rows(out: Path, *, repair: bool = True) -> list[dict[str, Any]]:
    """The rows of ``results.jsonl`` (first of each key); a half-written last line is cut off."""
    path = out / RESULTS_FILE
    if not path.exists():
        return []
    data = path.read_bytes()
    cut = data.rfind(b"\n") + 1
    if cut < len(data) and repair:  # a kill during a write: discard the partial line
        os.truncate(path, cut)
    rows, keys = [], set()
    for lineno, line in enumerate(data[:cut].splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            key = _row_key(row)
        except (ValueError, KeyError, TypeError):
            raise InputError(f"{path}", f"line {lineno}", "corrupt row (not the last line: not a "
                             "partial write); move the folder aside and start again") from None
        if key not in keys:
            keys.add(key)
            rows.append(row)
    return rows


class _Appender:
    """Appends rows durably: one line each, flushed and fsynced before the next."""

    def __init__(self, path: Path) -> None:
        self.f = open(path, "ab")  # closed by close()

    def append(self, row: dict[str, Any]) -> None:
        self.f.write(json.dumps(row, separators=(",", ":")).encode() + b"\n")
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self) -> None:
        self.f.close()


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """One sweep at a time writes to a folder (advisory lock on ``DIR/.lock``)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    with open(out / ".lock", "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError("--out", str(out), "another sweep is writing to this folder") from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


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
) -> Outcome:
    """Run (or resume) ``sweep`` into ``out``; returns every row and the summary.

    ``run`` is the function a worker calls for each task (the injection point of tests; it must be
    picklable, i.e. defined at module level). ``progress(done, total, row)`` is called once with
    ``row=None`` before the first run and after each run. ``scheduler`` (an address or a
    ``distributed`` cluster object) selects Dask; otherwise a local pool of ``workers`` processes
    (default ``os.cpu_count()``), where a run longer than ``timeout`` seconds becomes an error row.
    """
    out = Path(out)
    tasks = sweep.tasks()  # validates every cell before anything is written
    if scheduler is not None and timeout is not None:
        raise InputError("--timeout", timeout, "works with the local pool only (Dask cannot stop a running task)")
    engine: LocalPool | DaskEngine = (DaskEngine(scheduler) if scheduler is not None
                                      else LocalPool(workers, timeout))
    try:
        prepare(out, sweep)
        with _locked(out):
            return _run_locked(sweep, out, tasks, engine, run, progress, retry_errors, summarise)
    finally:
        engine.close()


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
    finally:
        appender.close()
        close = getattr(rows_iter, "close", None)
        if close is not None:
            close()
    order = {t.key: i for i, t in enumerate(tasks)}
    rows.sort(key=lambda r: order.get(_row_key(r), len(order)))
    outcome = Outcome(rows=rows, ran=ran, skipped=total - len(todo))
    if summarise:
        outcome.table = write_summary(sweep, out, rows)
    return outcome


def _rewrite(out: Path, rows: list[dict[str, Any]]) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{RESULTS_FILE}.", dir=out)
    with os.fdopen(fd, "wb") as f:
        for row in rows:
            f.write(json.dumps(row, separators=(",", ":")).encode() + b"\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, out / RESULTS_FILE)
    _fsync_dir(out)


def summary_table(sweep: Sweep, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary row per cell (cells in sweep order, each cell's rows in seed order)."""
    from vsmpc.stats import summarise_cell

    by_cell: dict[str, list[dict[str, Any]]] = {}
    seed_index = {s: i for i, s in enumerate(sweep.seeds)}
    for r in rows:
        by_cell.setdefault(cell_key(r["cell"]), []).append(r)
    table = []
    for cell in sweep.cells():
        cell_rows = sorted(by_cell.get(cell_key(cell), []), key=lambda r: seed_index.get(r["seed"], -1))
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
