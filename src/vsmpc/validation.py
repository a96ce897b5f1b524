"""The checks every command makes before anything runs: derived quantities and resource bounds.

:func:`vsmpc.scenario.validate` checks each field of a scenario (types, finiteness, ranges); this
module checks what follows from them for one run, so that ``run``, ``sweep`` (every cell, before
the first run), ``horizon`` and the library's :class:`~vsmpc.closed_loop.ClosedLoop` refuse the
same inputs with the same message:

- Nmin_j and p_max_j (23)–(26) finite and > 0; d_max and N of (27) finite, N ≤ MAX_HORIZON;
- the desired paths r_i*(t_k) finite over the whole run and its horizon;
- the memory the run needs, estimated from K, N, N_r and the solver, at most :data:`MEMORY_LIMIT`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.models import chain_refusal
from vsmpc.scenario import MAX_HORIZON, Scenario

MEMORY_LIMIT = 4 * 2**30
"""Most memory one run may need [bytes] (4 GiB): its log, noise and desired paths, and the solver's
matrices. Past it a run is refused before it starts (a 2-core, 24 GiB machine runs two at once)."""

_SOLVER_BYTES_PER_N2 = {"qp": 800, "cobyla": 100, "dp": 0, "baseline": 0}
"""The backends' dense matrices per N² (DAQP: four workspaces of (3N)×(5N) and (3N)²)."""


def run_memory(n_robots: int, steps: int, horizon: int, solver: str = "dp") -> int:
    """Estimated peak memory of one run [bytes]."""
    nt = n_robots + 1
    per_step = 8 * (12 * n_robots + 10 * nt + 20)  # log, noise, desired paths, nominal loop
    return 2 * per_step * (steps + horizon) + _SOLVER_BYTES_PER_N2.get(solver, 800) * horizon**2 + 400 * horizon


def check_runnable(s: Scenario, horizon: int, steps: int, solver: str = "dp") -> NDArray[np.float64]:
    """Raise InputError, naming the field, if a run of ``s`` at N = ``horizon`` for K = ``steps`` cannot run;
    else return the desired paths r_i*(t_k), k = 0 … K+N−1, (K+N, N_r, 2), which it had to check.
    ``solver`` is the MPC backend, or ``"baseline"`` for a controller without one."""
    from vsmpc import dynamics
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
    table = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, steps + horizon)
    bad = ~np.isfinite(table).all(axis=(0, 2))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"robots[{i}].trajectory", s.robots[i].trajectory.kind, "gives positions that are not finite over the run"
        )
    return table
