"""The run log: what a closed loop records, array by array (the contents of ``run.npz``).

A module low in the package (it imports only the models' descriptions), so that results, plotting
and the sweep read logs without sitting above the solver stack. :data:`SCHEMA` lists every array
the loop writes for every scenario with its shape and meaning, and :func:`schema` adds those the
models beyond the paper's add (the table of docs/guide/run-log.md, generated from them); :class:`Status` holds the flags
of the ``solver_status`` array.

Target axes (``N_t`` = N_r + 1) run over the targets, 0 the landmark and i robot i; state axes
(``N_s`` = N_r + 1) over the estimated states, 0 the camera and i robot i (:mod:`vsmpc.layout`).
The log holds each step's measurement (``measurement``, ``seen``, ``measurement_sigma`` and the
models' on-board states), so :func:`vsmpc.replay` can feed a run back to an agent. A run folder reads
back as a :class:`RunLog` with :func:`vsmpc.results.read_run`; :meth:`RunLog.to_dataframe` and
:meth:`RunLog.to_xarray` are tables of it (:mod:`vsmpc.frames`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntFlag
from typing import TYPE_CHECKING, Any

from numpy.typing import NDArray

if TYPE_CHECKING:
    from vsmpc.scenario import Scenario


class Status(IntFlag):
    """Flags of a solve, stored per step as ``solver_status`` in the run log.

    0 means solved with every box (21) satisfied. Flags add up, e.g. a COBYLA call that hit its
    time cap and returned an infeasible point is ``VIOLATION | TIME_CAP`` = 3.
    """

    OK = 0
    VIOLATION = 1
    """The plan violates the boxes (21) (the exact penalty's minimal violation, or COBYLA's)."""
    TIME_CAP = 2
    """The solver stopped at its time cap (NLopt ``MAXTIME_REACHED``)."""
    EVAL_CAP = 4
    """The solver stopped at its evaluation/iteration cap."""
    OVERRUN = 8
    """The call took more than 10 % longer than its time cap."""
    FAILED = 16
    """The solver raised, returned NaN, or reported failure."""
    FALLBACK = 32
    """The applied velocity came from the fallback plan, not from this solve."""
    RETRIED = 64
    """The backend failed and the plan came from the second exact backend on the same data (the step
    has an exact plan: FAILED is not set)."""


SCHEMA: dict[str, tuple[str, str]] = {
    "t": ("(K,)", "t_k = k τ [s]"),
    "camera": ("(K, 2)", "real camera position c [m]"),
    "camera_model": ("(K, 2)", "camera model c_m after the step's correction [m]"),
    "landmark": ("(2,)", "landmark m [m]"),
    "robots": ("(K, N_r, 2)", "real robot positions r_i [m]"),
    "robots_model": ("(K, N_r, 2)", "robot models r_im after the step's correction [m]"),
    "robots_desired": ("(K, N_r, 2)", "desired positions r_i*(t_k) [m]"),
    "robots_nominal": ("(K, N_r, 2)", "the nominal closed loop: law (8), perfect model, no noise [m]"),
    "u_camera": (
        "(K, 2)",
        "applied camera velocity [m/s] (a double integrator's mean velocity over the step, v + τ/2 a)",
    ),
    "uncertainty": ("(K, N_t)", "p_j of each target after the step's correction [m²]"),
    "uncertainty_predicted": ("(K, N_t)", "p_j(t_{k+N}) predicted by the estimator, (19) [m²]"),
    "covariance": (
        "(K, N_s, 2, 2)",
        "marginal covariance of each state's model (the camera, then each robot) "
        "after the step's correction [m²]; p_j·I for the paper's estimator",
    ),
    "threshold": ("(N_t,)", "p_max_j, eq. (23) [m²]"),
    "n_min": ("(N_t,)", "Nmin_j, eqs (25)–(26)"),
    "selected": ("(K,) int", "the target the controller flew to (selection (20) for the paper's MPC)"),
    "seen": ("(K, N_t) bool", "target in view (noisy measurement) at t_k"),
    "measurement": (
        "(K, N_t, 2)",
        "the measurements s̄ of the step, (11): s̄_c (the landmark's row) and s̄_i [m], seen or not",
    ),
    "measurement_sigma": ("(K,)", "σ_s of the step's measurements [m]"),
    "solve_time": ("(K,)", "MPC solve wall time [s]"),
    "solver_status": (
        "(K,) int",
        "Status flags: 1 violation, 2 time cap, 4 eval cap, 8 overrun, 16 failed, 32 fallback, 64 retried",
    ),
    "objective": ("(K,)", "J of (14) at the plan [m²]"),
    "violation": ("(K,)", "L1 violation of the boxes (21) at the plan [m]"),
    "iterations": ("(K,) int", "solver iterations or evaluations"),
    "search": ("(K,) bool", "the MPC flew a search around the selected target's model ([controller] search)"),
}
"""The arrays of ``run.npz`` every run has: name → (shape, meaning)."""


def schema() -> dict[str, tuple[str, str]]:
    """:data:`SCHEMA` and the arrays every registered model may add (imports the models)."""
    from vsmpc.models import REGISTRIES

    out = dict(SCHEMA)
    for reg in REGISTRIES.values():
        for name in reg.names():
            for a in reg.get(name).all_arrays:
                out.setdefault(a.name, (a.schema_shape(), a.doc))
    return out


@dataclass
class RunLog:
    """Everything a run produced; ``arrays`` are the contents of ``run.npz`` (:data:`SCHEMA`).

    Attributes:
        scenario: the scenario that was run.
        horizon: the prediction horizon N.
        solver: the MPC backend's name, or the baseline controller's.
        seed: the seed of the noise (None when it came from a file).
        arrays: the arrays of :data:`SCHEMA`.
        wall_time: wall time of the loop [s].
        meta: extra entries for ``summary.json``.
        controller: ``mpc`` or the baseline's name.
    """

    scenario: Scenario
    horizon: int
    solver: str
    seed: int | None
    arrays: dict[str, NDArray[Any]]
    wall_time: float
    meta: dict[str, Any] = field(default_factory=dict)
    controller: str = "mpc"

    def __getitem__(self, key: str) -> NDArray[Any]:
        """The array ``key`` (``log["t"]``, as from the dict :func:`vsmpc.results.read_run` once returned)."""
        return self.arrays[key]

    def __contains__(self, key: object) -> bool:
        return key in self.arrays

    def to_dataframe(self) -> Any:
        """The run as a pandas DataFrame, one row per step: ``t`` [s] and every per-step array flattened into
        named columns (``camera_x``, ``robots_robot1_y``, ``uncertainty_landmark``); units and the arrays
        without a step axis in ``attrs`` (:func:`vsmpc.frames.run_dataframe`). Needs
        ``pip install 'vsmpc[frames]'``."""
        from vsmpc.frames import run_dataframe

        return run_dataframe(self, schema())

    def to_xarray(self) -> Any:
        """The run as an xarray Dataset: every array a variable on the dimensions ``t``, ``target``,
        ``robot``, ``state``, ``axis``, with its ``units`` and ``description`` (:func:`vsmpc.frames.run_dataset`).
        Needs ``pip install 'vsmpc[frames]'``."""
        from vsmpc.frames import run_dataset

        return run_dataset(self, schema())
