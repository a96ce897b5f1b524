"""Shared types of the camera controllers: the observation, the controller and the selection policy.

A leaf of the controllers package: the MPC (:mod:`vsmpc.controllers.mpc`), the baselines
(:mod:`vsmpc.controllers.full_speed`) and the selection policies
(:mod:`vsmpc.controllers.selection`) all import from here, never from each other's registry.

Each step the closed loop gives the controller an :class:`Observation` (the estimator's state
after the step's correction) and asks it twice: :meth:`Controller.select`, the target to fly to
(its selection policy; the paper's rule (20) for the MPC), then :meth:`Controller.plan`, the
camera velocities for that target, as a :class:`~vsmpc.solution.Solution` whose first velocity
is applied. A user (an environment, a hardware-in-the-loop test) may override the target or the
velocity of one step (:meth:`vsmpc.ClosedLoop.step`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from vsmpc.layout import Layout
from vsmpc.scenario import Scenario
from vsmpc.solution import Solution

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class Observation:
    """What a controller is given at step k, after the step's correction (docs/interpretation.md §1).

    Attributes:
        k: step index.
        camera_model: c_m(t_k) [m], (2,).
        robots_model: r_im(t_k) [m], (N_r, 2).
        uncertainty: p_j(t_k) after correction [m²], (N_r+1,).
        uncertainty_predicted: p_j(t_{k+N}) from the estimator, eq. (19) [m²], (N_r+1,).
        thresholds: p_max_j, eq. (23) [m²], (N_r+1,).
        seen: which targets were seen at t_k, (N_r+1,).
        desired_window: r_i*(t_k … t_{k+N−1}) [m], (N, N_r, 2).
        uncertainty_growth: the estimator's per-step growth of each p_j while unseen [m²], (N_r+1,)
            (τ²σ_j² for the paper's, (18)), or None when not known.
        known: the on-board states of the step by log-array name, from the step's measurement
            (:attr:`vsmpc.messages.Measurement.known`): empty for the paper's models.
    """

    k: int
    camera_model: FloatArray
    robots_model: FloatArray
    uncertainty: FloatArray
    uncertainty_predicted: FloatArray
    thresholds: FloatArray
    seen: BoolArray
    desired_window: FloatArray
    uncertainty_growth: FloatArray | None = None
    known: Mapping[str, Any] = field(default_factory=dict)

    @property
    def camera_velocity(self) -> FloatArray | None:
        """v(t_k) [m/s], (2,), of a camera whose velocity is a state (``known``), else None."""
        return self.known.get("camera_velocity")

    @property
    def robots_heading(self) -> FloatArray | None:
        """θ_i(t_k) [rad], (N_r,), of robots with headings (``known``), else None."""
        return self.known.get("robots_heading")

    @property
    def altitude(self) -> float | None:
        """h(t_k) [m] when the MPC chooses the altitude (``known``), else None."""
        return self.known.get("altitude")

    @property
    def ratio(self) -> FloatArray:
        """p_j/p_max_j after correction, (N_r+1,)."""
        return self.uncertainty / self.thresholds

    @property
    def n_targets(self) -> int:
        return int(self.uncertainty.size)

    @property
    def layout(self) -> Layout:
        """Who is who along the target axis (the uncertainties, ``seen``) and the state axis (the models)."""
        return Layout(n_robots=int(self.robots_model.shape[0]))

    def read_only(self) -> Observation:
        """The same observation with read-only views of its arrays, ``known`` a read-only mapping of them.

        The arrays of an observation are the estimator's own (and the desired table's): an in-place edit
        would change the run. What a user's selection policy or controller is given, and
        :attr:`vsmpc.ClosedLoop.observation`, is this view: reading costs nothing more, an in-place edit
        raises ``ValueError: assignment destination is read-only`` (copy an array to edit it). The
        built-in policies and controllers, which edit nothing, are given the observation itself.
        """
        return Observation(
            self.k,
            _read_only(self.camera_model),
            _read_only(self.robots_model),
            _read_only(self.uncertainty),
            _read_only(self.uncertainty_predicted),
            _read_only(self.thresholds),
            _read_only(self.seen),
            _read_only(self.desired_window),
            None if self.uncertainty_growth is None else _read_only(self.uncertainty_growth),
            MappingProxyType({name: _read_only(v) for name, v in self.known.items()}),
        )


def _read_only(a: Any) -> Any:
    """A read-only view of the array ``a`` (anything else as it is)."""
    if not isinstance(a, np.ndarray):
        return a
    view = a.view()
    view.flags.writeable = False
    return view


class SelectionPolicy(Protocol):
    """Which target to correct next (the landmark j = 0 or robot j = i)."""

    name: str

    def reset(self) -> None:
        """Forget any state (a new run)."""
        ...

    def select(self, obs: Observation) -> int:
        """The target for this step; called exactly once per step unless the step overrides it."""
        ...


class Controller(Protocol):
    """A camera controller: a selection policy and a way to fly to the selected target.

    Attributes:
        name: the controller's registry name (``mpc``, ``round-robin``, ``greedy``).
        solver: what computes the velocities (the MPC backend's name, or the baseline's name).
    """

    @property
    def name(self) -> str: ...
    @property
    def solver(self) -> str: ...
    @property
    def searching(self) -> bool:
        """Whether the last :meth:`plan` flew a search (:mod:`vsmpc.controllers.search`) rather than
        to the target's model."""
        ...

    def reset(self) -> None:
        """Forget any state (previous plan, policy state): a new run."""
        ...

    def select(self, obs: Observation) -> int:
        """The target to fly to at this step."""
        ...

    def plan(self, obs: Observation, target: int) -> Solution:
        """The camera velocities u_c(t_k …) [m/s], (≥1, 2), that bring ``target`` into view."""
        ...


def shift(plan: FloatArray) -> FloatArray:
    """The plan one step later: drop the applied velocity, repeat the last one."""
    return np.concatenate([plan[1:], plan[-1:]], axis=0)


@dataclass(frozen=True, eq=False)
class Viewpoints:
    """Where the camera model must be to see each target by its model, through the centre of the
    field of view: c = m + (s_min + s_max)/2 for the landmark, c = r_jm − (s_min + s_max)/2 for robot j.

    Attributes:
        centre: (s_min + s_max)/2 [m], (2,).
        half_view: (s_max − s_min)/2 [m], (2,): a target is in view within this of its viewpoint.
        landmark: the landmark's viewpoint m + centre [m], (2,).
    """

    centre: FloatArray
    half_view: FloatArray
    landmark: FloatArray

    @classmethod
    def from_scenario(cls, s: Scenario) -> Viewpoints:
        lo, hi = np.array(s.sensor.fov_min, dtype=float), np.array(s.sensor.fov_max, dtype=float)
        centre = (lo + hi) / 2
        return cls(centre, (hi - lo) / 2, np.array(s.landmark, dtype=float) + centre)

    def all(self, obs: Observation) -> FloatArray:
        """Every target's viewpoint, (N_r+1, 2) [m]."""
        return np.concatenate([self.landmark[None], obs.robots_model - self.centre])

    def of(self, obs: Observation, target: int) -> FloatArray:
        """Target ``target``'s viewpoint, (2,) [m]."""
        return self.landmark if target == 0 else np.asarray(obs.robots_model[target - 1] - self.centre)
