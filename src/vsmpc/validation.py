"""The checks every command makes before anything runs: derived quantities and resource bounds.

:func:`vsmpc.scenario.validate` checks each field of a scenario (types, finiteness, ranges); this
module checks what follows from them for one run, so that ``run``, ``sweep`` (every cell, before
the first run), ``horizon`` and the library's :class:`~vsmpc.closed_loop.ClosedLoop` refuse the
same inputs with the same message:

- Nmin_j and p_max_j (23)–(26) finite and > 0; d_max and N of (27) finite, N ≤ MAX_HORIZON;
- the desired paths r_i*(t_k) finite over the whole run and its horizon;
- the memory the run needs, estimated from K, N, N_r and the solver, at most :data:`MEMORY_LIMIT`.

A sweep checks its cells with :func:`check_cell`, the same checks with what depends only on the paths
shared between cells (:meth:`vsmpc.sweep.Sweep.tasks`), and its number of local workers with
:func:`check_workers` (bounded by the cores and the available memory).
"""

from __future__ import annotations

import os

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.limits import MEMORY_LIMIT, SOLVER_BYTES_PER_N2
from vsmpc.models import chain_refusal
from vsmpc.scenario import MAX_HORIZON, Scenario


def run_memory(n_robots: int, steps: int, horizon: int, solver: str = "dp") -> int:
    """Estimated peak memory of one run [bytes]."""
    nt = n_robots + 1
    per_step = 8 * (12 * n_robots + 10 * nt + 20)  # log, noise, desired paths, nominal loop
    return 2 * per_step * (steps + horizon) + SOLVER_BYTES_PER_N2.get(solver, 800) * horizon**2 + 400 * horizon


def check_runnable(s: Scenario, horizon: int, steps: int, solver: str = "dp") -> NDArray[np.float64]:
    """Raise InputError, naming the field, if a run of ``s`` at N = ``horizon`` for K = ``steps`` cannot run;
    else return the desired paths r_i*(t_k), k = 0 … K+N−1, (K+N, N_r, 2), which it had to check.
    ``solver`` is the MPC backend, or ``"baseline"`` for a controller without one."""
    from vsmpc import dynamics

    _check_scale(s, horizon, steps, solver)
    table = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, steps + horizon)
    _check_paths(s, table)
    return table


def check_cell(s: Scenario, horizon: int, steps: int, solver: str = "dp") -> None:
    """:func:`check_runnable` for one of many scenarios that share their paths (a sweep's cells): the same
    checks and errors, the desired paths' verdict shared by every scenario with the same trajectories, τ
    and run length (at most :data:`_PATHS_MAX` kept), so only what differs between cells is checked again."""
    from vsmpc import dynamics

    _check_scale(s, horizon, steps, solver)
    trajectories = tuple(r.trajectory for r in s.robots)
    key = (trajectories, s.tau, steps + horizon)
    bad = _PATHS.get(key, ...)
    if bad is ...:
        table = dynamics.desired_table(trajectories, s.tau, steps + horizon)
        rows = ~np.isfinite(table).all(axis=(0, 2))
        bad = int(np.flatnonzero(rows)[0]) if rows.any() else None
        if len(_PATHS) >= _PATHS_MAX:
            _PATHS.clear()
        _PATHS[key] = bad
    if bad is not None:
        _refuse_path(s, bad)


_PATHS: dict[tuple[object, ...], int | None] = {}
"""The first robot whose desired path is not finite over a run (None: all are), by (paths, τ, K + N)."""
_PATHS_MAX = 4096


def _check_scale(s: Scenario, horizon: int, steps: int, solver: str) -> None:
    """The checks of :func:`check_runnable` before the desired paths: solver, memory, horizon, (23)–(27)."""
    from vsmpc.horizon import report
    from vsmpc.uncertainty import thresholds

    what = chain_refusal(s)
    if what is not None and solver in ("dp", "cobyla"):
        raise InputError(
            "solver",
            solver,
            f"solves the paper's single-integrator camera at a fixed altitude only, not {what}: use solver 'qp'",
        )
    need = run_memory(s.n_robots, steps, horizon, solver)
    if need > MEMORY_LIMIT:
        field = "simulation.steps" if 2 * steps > horizon else "simulation.horizon"
        raise InputError(
            field,
            steps if field == "simulation.steps" else horizon,
            f"the run would need about {need / 2**30:.1f} GiB, more than the {MEMORY_LIMIT / 2**30:.0f} GiB limit",
        )
    if horizon > MAX_HORIZON:
        raise InputError("simulation.horizon", horizon, f"must be <= {MAX_HORIZON}")
    th = thresholds(s)
    for name, values, low in (("Nmin_j (25)-(26)", th.n_min, 0.0), ("p_max_j (23)", th.p_max, 1e-300)):
        if not np.all(np.isfinite(values)) or not np.all(values >= low):
            raise InputError(
                "scenario", name, "is not finite (or not positive): sigmas, tau or delta_minus out of scale"
            )
    report(s)  # d_max and N of (27): raises InputError when not finite


def _check_paths(s: Scenario, table: NDArray[np.float64]) -> None:
    bad = ~np.isfinite(table).all(axis=(0, 2))
    if bad.any():
        _refuse_path(s, int(np.flatnonzero(bad)[0]))


def _refuse_path(s: Scenario, i: int) -> None:
    raise InputError(
        f"robots[{i}].trajectory", s.robots[i].trajectory.kind, "gives positions that are not finite over the run"
    )


WORKER_MEMORY = 165 * 2**20
"""Memory of one local sweep worker [bytes] (about 165 MB: numpy, numba, the compiled loop, a run)."""
WORKERS_PER_CORE = 4
"""Most local sweep workers per core: more only share the cores and cost memory."""


def available_memory() -> int | None:
    """The memory the system can give without swapping [bytes] (Linux ``MemAvailable``, else the free
    physical memory), or None where neither is known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def max_workers() -> tuple[int, str]:
    """The most local sweep workers this machine takes, and why: at most :data:`WORKERS_PER_CORE` per
    core and as many as the available memory holds at :data:`WORKER_MEMORY` each (at least 1)."""
    cores = os.cpu_count() or 1
    limit, why = WORKERS_PER_CORE * cores, f"{WORKERS_PER_CORE} x the {cores} cores"
    memory = available_memory()
    if memory is not None and memory // WORKER_MEMORY < limit:
        limit = max(1, memory // WORKER_MEMORY)
        why = f"the {memory / 2**30:.1f} GiB of memory available hold {limit} of about {WORKER_MEMORY // 2**20} MB"
    return limit, why


def check_workers(workers: object) -> int | None:
    """``--workers``: None (one per core) or an integer from 1 to :func:`max_workers`; else InputError."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int):
        raise InputError("--workers", workers, "expected an integer")
    if workers < 1:
        raise InputError("--workers", workers, "must be >= 1")
    limit, why = max_workers()
    if workers > limit:
        raise InputError("--workers", workers, f"must be <= {limit} ({why})")
    return workers
