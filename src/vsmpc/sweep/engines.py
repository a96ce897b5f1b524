"""Where runs execute: one run as a row, the local pool of worker processes, a Dask cluster."""

from __future__ import annotations

import contextlib
import functools
import itertools
import math
import multiprocessing
import os
import signal
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vsmpc.errors import InputError
from vsmpc.sweep.spec import TIMING_KEYS, SweepAborted, Task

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
    """
    from vsmpc.results import metrics

    return metrics(run_log(task))


def run_log(task: Task) -> RunLog:
    """The run log of one task (the run :func:`run_metrics` summarises)."""
    loop = _closed_loop(task.scenario, task.horizon, task.solver, task.steps, task.controller, threading.get_ident())
    loop.reset(seed=task.seed)
    while not loop.done:
        loop.step()
    return loop.log()


@functools.lru_cache(maxsize=8)
def _closed_loop(
    scenario: Scenario, horizon: int, solver: str, steps: int | None, controller: str, thread: int
) -> ClosedLoop:
    """The cell's loop of this thread (a Dask worker runs several tasks at once in threads: a loop is
    never shared between two of them)."""
    from vsmpc.closed_loop import ClosedLoop

    return ClosedLoop(scenario, horizon=horizon, solver=solver, steps=steps, controller=controller)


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
    signal.signal(signal.SIGTERM, _quiet_exit)  # a terminated sweep: no traceback from its workers
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        row = fn(task)
        try:
            conn.send(row)
        except (BrokenPipeError, EOFError, OSError):  # the parent is gone
            return


def _quiet_exit(signum: int, frame: Any) -> None:
    os._exit(128 + signum)


@dataclass
class _Slot:
    proc: Any
    conn: Any
    task: Task | None = None
    started: float = 0.0


MAX_TIMEOUT = 7 * 24 * 3600.0
"""Longest ``--timeout`` [s]: a week."""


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
        if timeout is not None and not (timeout > 0 and math.isfinite(timeout) and timeout <= MAX_TIMEOUT):
            raise InputError("--timeout", timeout, f"must be > 0 and at most {MAX_TIMEOUT:g} seconds")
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
            # not daemonic, so that a COBYLA run may start its watchdog child; finally below stops workers
            proc = ctx.Process(target=_worker_main, args=(child, fn), daemon=False, name="vsmpc-sweep-worker")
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
                        assign(slot)  # the worker starts its next run while this row is written
                        yield row
                    elif not slot.proc.is_alive() or slot.conn.closed:
                        code = slot.proc.exitcode
                        crashes[task.key] = crashes.get(task.key, 0) + 1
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
