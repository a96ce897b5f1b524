"""A run as the figures and the animation read it: the ``run.npz`` arrays and a few settings.

Built from a :class:`~vsmpc.runlog.RunLog` in memory, or read back from a run folder with
every problem (missing folder, corrupt or truncated ``run.npz``, missing arrays, a
``summary.json`` that does not match) reported as an :class:`~vsmpc.errors.InputError`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError

REQUIRED = (
    "t", "camera", "camera_model", "landmark", "robots", "robots_model", "robots_desired", "robots_nominal",
    "uncertainty", "threshold", "selected", "seen",
)  # fmt: skip


@dataclass(frozen=True)
class RunView:
    """What the figures need of a run: the ``run.npz`` arrays and a few scenario settings.

    Attributes:
        arrays: the arrays of ``run.npz`` (docs/guide/run-log.md).
        fov_min, fov_max: s_min, s_max of the field of view, camera frame [m].
        delta_plus, delta_minus: δ⁺ and δ⁻ of (22) [m].
        title: a short label (``paper N=22 qp seed 0``).
        scenario: the run's :class:`~vsmpc.scenario.Scenario` when known: its models say how their
            arrays are drawn (:mod:`vsmpc.vehicle_plots`) and what the field of view is at each step.
    """

    arrays: Mapping[str, NDArray[Any]]
    fov_min: tuple[float, float]
    fov_max: tuple[float, float]
    delta_plus: float
    delta_minus: float
    title: str = ""
    scenario: Any = None

    @property
    def n_robots(self) -> int:
        return int(self.arrays["robots"].shape[1])

    @property
    def steps(self) -> int:
        return int(self.arrays["t"].size)

    def delta(self, j: int) -> NDArray[np.float64]:
        """δ_j(t_k) of (22), shape (K,): δ⁻ while target j is selected, δ⁺ otherwise [m]."""
        return np.where(self.arrays["selected"] == j, self.delta_minus, self.delta_plus).astype(float)

    @classmethod
    def from_log(cls, log: Any) -> RunView:
        """From a :class:`~vsmpc.runlog.RunLog` (its scenario and arrays)."""
        s = log.scenario
        who = getattr(log, "controller", "mpc")
        title = f"{s.name}  N = {log.horizon}  {run_label(s, log.solver if who == 'mpc' else who)}  seed {log.seed}"
        return cls(
            log.arrays,
            tuple(s.sensor.fov_min),
            tuple(s.sensor.fov_max),
            s.tolerance.delta_plus,
            s.tolerance.delta_minus,
            title,
            s,
        )

    @classmethod
    def from_folder(cls, folder: str | Path) -> RunView:
        """From a run folder (``run.npz`` + ``summary.json``); :class:`InputError` if missing or corrupt."""
        from vsmpc.results import check_run_arrays, read_arrays, read_summary
        from vsmpc.scenario_file import from_dict

        folder = Path(folder)
        if not folder.is_dir():
            raise InputError("RUN_DIR", str(folder), "not a folder")
        arrays = read_arrays(folder)
        missing = [k for k in REQUIRED if k not in arrays]
        if missing:
            raise InputError("RUN_DIR", str(folder), f"run.npz lacks arrays {', '.join(missing)}")
        try:
            doc = read_summary(folder)  # bounded: a regular file of at most SUMMARY_BYTES
            s = from_dict(doc["scenario"], name=str(doc["scenario"].get("name", "scenario")))
        except InputError:
            raise
        except Exception as exc:
            raise InputError("RUN_DIR", str(folder), f"cannot read summary.json: {exc.__class__.__name__}") from None
        check_run_arrays(arrays, s.n_robots, "RUN_DIR", s)
        who = doc.get("controller", "mpc")
        who = doc.get("solver") if who == "mpc" else who
        title = f"{s.name}  N = {doc.get('horizon')}  {run_label(s, str(who))}  seed {doc.get('seed')}"
        return cls(
            arrays, s.sensor.fov_min, s.sensor.fov_max, s.tolerance.delta_plus, s.tolerance.delta_minus, title, s
        )

    @cached_property
    def extras(self) -> tuple[Any, ...]:
        """The log arrays the run's models add that the run has (:class:`~vsmpc.models.spec.LogArray`)."""
        if self.scenario is None:
            return ()
        from vsmpc.models import log_arrays

        return tuple(a for a in log_arrays(self.scenario) if a.name in self.arrays)

    @cached_property
    def _sensor(self) -> Any:
        from vsmpc.models import sensor_model

        return None if self.scenario is None else sensor_model(self.scenario)

    def fov_at(self, k: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(s_min, s_max) at step k [m]: the sensor model's at the step's states (a chosen altitude
        widens it), the scenario's without a known scenario."""
        if self._sensor is None:
            return np.asarray(self.fov_min, dtype=float), np.asarray(self.fov_max, dtype=float)
        state = {a.name: self.arrays[a.name][k] for a in self.extras if a.role == "state"}
        lo, hi = self._sensor.fov(state)
        return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def run_label(s: Any, label: str) -> str:
    """The solver (or baseline controller) ``label`` and what else sets the run apart from the paper's loop:
    the estimator, the selection policy and the search when they are not the paper's (``dp``,
    ``dp-kalman-lookahead-search``), so that runs of one scenario with different choices get different
    default folders and ``compare`` titles."""
    parts = [label]
    if s.estimator.kind != "paper":
        parts.append(s.estimator.kind)
    if label not in ("round-robin", "greedy"):  # a baseline controller has no selection policy or search
        if s.controller.selection != "paper":
            parts.append(s.controller.selection)
        if s.controller.search:
            parts.append("search")
    return "-".join(parts)
