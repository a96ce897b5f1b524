"""Where runs execute: one run as a row, the local pool of worker processes, a Dask cluster."""

from __future__ import annotations

import contextlib
import functools
import itertools
import math
import os
import signal
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vsmpc.errors import InputError
from vsmpc.fleet.scenario import FleetScenario
from vsmpc.sweep.spec import TIMING_KEYS, SweepAborted, Task
from vsmpc.workers import main_not_imported, worker_context

if TYPE_CHECKING:
    from vsmpc.closed_loop import ClosedLoop
    from vsmpc.runlog import RunLog
    from vsmpc.scenario import Scenario


def run_metrics(task: Task) -> dict[str, Any]:
    """Simulate one run and return :func:`vsmpc.results.metrics` (the default run function).

    A worker keeps the closed loops of its last few cells (:func:`_closed_loop`) and starts each
    run with ``reset(seed=...)``, which gives the run :func:`vsmpc.simulation.simulate` would (a
    test holds the two equal): a cell's problem, backend workspaces and desired paths are built
    once per worker, not once per run.

    A fleet's task runs its :class:`~vsmpc.fleet.loop.FleetLoop` the same way and returns
    :func:`vsmpc.fleet.log.fleet_metrics` (:func:`vsmpc.fleet.sweep.run_fleet_metrics`).
    """
    if isinstance(task.scenario, FleetScenario):
        from vsmpc.fleet.loop import run_fleet_metrics

        return run_fleet_metrics(task)
    from vsmpc.results import metrics

    return metrics(run_log(task))


def run_log(task: Task) -> RunLog:
    """The run log of one task (the run :func:`run_metrics` summarises); one camera's only (a fleet's log:
    :func:`vsmpc.fleet.sweep.run_fleet_log`)."""
    if isinstance(task.scenario, FleetScenario):
        raise InputError(
            "scenario",
            task.scenario.name,
            "a fleet: run_log (and vsmpc consistency) replays one camera's runs; a fleet run's log is "
            "vsmpc.fleet.sweep.run_fleet_log's",
        )
    loop = _closed_loop(
        task.scenario, task.horizon, task.solver, task.steps, task.controller, task.engine, threading.get_ident()
    )
    loop.reset(seed=task.seed)
    loop.run()
    return loop.log()


@functools.lru_cache(maxsize=8)
def _closed_loop(
    scenario: Scenario, horizon: int, solver: str, steps: int | None, controller: str, engine: str, thread: int
) -> ClosedLoop:
    """The cell's loop of this thread (a Dask worker runs several tasks at once in threads: a loop is
    never shared between two of them)."""
    from vsmpc.closed_loop import ClosedLoop

    return ClosedLoop(scenario, horizon=horizon, solver=solver, steps=steps, controller=controller, engine=engine)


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
    """A local worker: receive a batch of tasks, send each one's row as it finishes, until told to stop or
    the parent goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the process group; the parent handles it
    signal.signal(signal.SIGTERM, _quiet_exit)  # a terminated sweep: no traceback from its workers
    while True:
        try:
            batch = conn.recv()
        except (EOFError, OSError):
            return
        if batch is None:
            conn.close()
            os._exit(0)  # nothing to flush: skip the interpreter's teardown (0.3 s with numba loaded)
        for task in batch:
            row = fn(task)
            try:
                conn.send(row)
            except (BrokenPipeError, EOFError, OSError):  # the parent is gone
                return


def batch_size(runs: int, workers: int) -> int:
    """Runs handed to a worker at a time: about an eighth of its share, between 1 and :data:`MAX_BATCH`
    (few calls, and the last batches still spread over the workers)."""
    return max(1, min(MAX_BATCH, runs // (8 * max(workers, 1))))


MAX_BATCH = 32
"""Most runs in one worker call."""


def _quiet_exit(signum: int, frame: Any) -> None:
    os._exit(128 + signum)


@dataclass
class _Slot:
    proc: Any
    conn: Any
    batch: list[Task] = field(default_factory=list)  # sent, rows not yet received; the first is running
    started: float = 0.0  # when the running one started (the previous row's arrival)

    @property
    def task(self) -> Task | None:
        return self.batch[0] if self.batch else None


MAX_TIMEOUT = 7 * 24 * 3600.0
"""Longest ``--timeout`` [s]: a week."""


class LocalPool:
    """A pool of ``workers`` local processes (:func:`worker_context`: no inherited threads or state).

    Each worker is handed a batch of runs (:func:`batch_size`) and sends each run's row as it
    finishes, so the pool knows which run each worker is on: a run that exceeds ``timeout`` seconds
    has its worker killed and becomes an error row (``TimeoutError``); a worker that dies is replaced
    and its run tried once more, then recorded as an error row (:class:`WorkerDied`); the rest of
    the batch goes back to the queue. Either way the sweep goes on. (NLopt's COBYLA can loop inside one call,
    ignoring its time and evaluation caps, where only killing the process stops it.)
    """

    RETRIES = 1

    def __init__(self, workers: int | None = None, timeout: float | None = None) -> None:
        if workers is None:  # one per core, as many as the available memory holds (vsmpc.validation.max_workers)
            from vsmpc.validation import max_workers

            workers = min(os.cpu_count() or 1, max_workers()[0])
        self.workers = workers
        if self.workers < 1:
            raise InputError("--workers", self.workers, "must be >= 1")
        if timeout is not None and not (timeout > 0 and math.isfinite(timeout) and timeout <= MAX_TIMEOUT):
            raise InputError("--timeout", timeout, f"must be > 0 and at most {MAX_TIMEOUT:g} seconds")
        self.timeout = timeout

    def close(self) -> None:
        pass

    def rows(self, fn: Callable[[Task], dict[str, Any]], tasks: Sequence[Task]) -> Iterator[dict[str, Any]]:
        from collections import deque
        from multiprocessing.connection import wait as wait_ready

        ctx = worker_context(fleet=any(isinstance(t.scenario, FleetScenario) for t in tasks))
        queue = deque(tasks)
        size = batch_size(len(queue), self.workers)
        crashes: dict[tuple[str, int], int] = {}
        slots: list[_Slot] = []

        def start() -> _Slot:
            parent, child = ctx.Pipe()
            # not daemonic, so that a COBYLA run may start its watchdog child; finally below stops workers
            proc = ctx.Process(target=_worker_main, args=(child, fn), daemon=False, name="vsmpc-sweep-worker")
            with main_not_imported(getattr(fn, "__module__", None) == "__main__"):
                proc.start()
            child.close()
            return _Slot(proc, parent)

        def assign(slot: _Slot) -> None:
            """Send the worker its next batch (queued behind the run it is on, if any)."""
            batch = [queue.popleft() for _ in range(min(size, len(queue)))]
            if batch:
                if not slot.batch:
                    slot.started = time.monotonic()
                slot.batch.extend(batch)
                slot.conn.send(batch)

        def requeue(slot: _Slot) -> None:
            """The batch's runs after the running one go back to the front of the queue."""
            queue.extendleft(reversed(slot.batch[1:]))
            slot.batch = slot.batch[:1]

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
                        slot.batch.pop(0)
                        slot.started = now
                        if len(slot.batch) <= 1:
                            assign(slot)  # the next batch waits in the pipe: the worker never idles
                        yield row
                    elif not slot.proc.is_alive() or slot.conn.closed:
                        code = slot.proc.exitcode
                        crashes[task.key] = crashes.get(task.key, 0) + 1
                        requeue(slot)
                        new = replace(slot)
                        if crashes[task.key] > self.RETRIES:
                            yield error_row(
                                task,
                                WorkerDied(
                                    f"the worker process died running this run (exit code {code}), "
                                    f"{crashes[task.key]} times"
                                ),
                            )
                        else:
                            queue.appendleft(task)
                        assign(new)
                    elif self.timeout is not None and now - slot.started >= self.timeout:
                        requeue(slot)
                        new = replace(slot)
                        yield error_row(
                            task,
                            TimeoutError(
                                f"the run took more than {self.timeout:g} s (--timeout); its worker was stopped"
                            ),
                            now - slot.started,
                        )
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


def check_address(address: str) -> None:
    """A scheduler address ``tcp://HOST:PORT`` (or ``tls://``, ``inproc://``), checked before connecting."""
    import re

    m = re.fullmatch(r"(tcp|tls)://([A-Za-z0-9.\-]+|\[[0-9a-fA-F:]+\]):(\d{1,5})", address)
    if address.startswith("inproc://"):
        return
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise InputError("--scheduler", address, "expected tcp://HOST:PORT (PORT 1-65535)")


class DaskEngine:
    """An existing Dask distributed cluster (``vsmpc[dask]``): connects on creation."""

    def __init__(self, address: Any) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise InputError("--scheduler", address, "needs Dask: pip install 'vsmpc[dask]'") from None
        if isinstance(address, str):
            check_address(address)
        try:
            self.client = Client(address, timeout="10s", set_as_default=False)
        except Exception as exc:  # distributed raises many kinds; any of them means no cluster
            raise InputError("--scheduler", address, f"cannot connect: {type(exc).__name__}: {exc}") from None

    def close(self) -> None:
        self.client.close()

    def rows(self, fn: Callable[[Task], dict[str, Any]], tasks: Sequence[Task]) -> Iterator[dict[str, Any]]:
        """Rows in the order batches finish (:func:`batch_size` runs per Dask task); at most a few batches
        per worker thread are queued at a time. A batch whose worker was killed repeatedly runs again one
        run per Dask task, so that only the run at fault becomes an error row (``KilledWorker``)."""
        from distributed import KilledWorker, as_completed

        client = self.client
        threads = max(1, sum(client.nthreads().values()))
        window = max(4, 4 * threads)
        size = batch_size(len(tasks), threads)
        todo = iter([list(tasks[i : i + size]) for i in range(0, len(tasks), size)])
        batch_of: dict[Any, list[Task]] = {}
        queue = as_completed(loop=client.loop)

        def submit(batch: list[Task]) -> None:
            fut = client.submit(run_batch, fn, batch, pure=False)
            batch_of[fut.key] = batch
            queue.add(fut)

        try:
            for b in itertools.islice(todo, window):
                submit(b)
            for fut in queue:
                batch = batch_of.pop(fut.key)
                try:
                    rows = fut.result()
                except KilledWorker as exc:  # a run killed every worker Dask tried it on: its own fault
                    if len(batch) > 1:
                        for t in batch:
                            submit([t])
                        fut.release()
                        continue
                    rows = [error_row(batch[0], exc)]
                except Exception as exc:  # cancelled, or the cluster went away: not the run's fault
                    raise SweepAborted(f"the Dask cluster failed ({type(exc).__name__}: {exc})") from exc
                fut.release()
                yield from rows
                nxt = next(todo, None)
                if nxt is not None:
                    submit(nxt)
        finally:
            left = list(queue.futures)
            if left:
                with contextlib.suppress(Exception):
                    client.cancel(left)


def run_batch(fn: Callable[[Task], dict[str, Any]], batch: Sequence[Task]) -> list[dict[str, Any]]:
    """The rows of a batch of runs, in order (one Dask task)."""
    return [fn(t) for t in batch]


# ----------------------------------------------------------------------------------------
# The sweep folder
