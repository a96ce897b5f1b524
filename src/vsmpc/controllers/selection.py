"""Selection policies: which target the camera corrects next.

- ``paper``: eq. (20) read as its prose (docs/interpretation.md §4): if any predicted
  p_j(t_{k+N}) ≥ p_max_j, the j with the largest excess; otherwise the j with the smallest
  p_j(t_{k+N}); ties to the lowest index (the landmark first).
- ``round-robin``: landmark, robot 1, …, robot N_r in turn; stays on a target until it is seen.
- ``greedy``: the target with the largest p_j/p_max_j now (ties to the lowest index).

A new policy is one class with ``name``, ``reset()`` and ``select(obs)`` (see
:class:`~vsmpc.controllers.base.SelectionPolicy`) and one ``SELECTIONS.register`` line in
:mod:`vsmpc.plugins`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vsmpc.controllers.base import Observation
from vsmpc.uncertainty import select


class PaperSelection:
    """Eq. (20) on the estimator's prediction (19)."""

    name = "paper"

    def reset(self) -> None:
        pass

    def select(self, obs: Observation) -> int:
        return select(obs.uncertainty_predicted, obs.thresholds)


class RoundRobinSelection:
    """Fixed order landmark, robot 1, …, robot N_r; dwell on a target until it is seen."""

    name = "round-robin"

    def __init__(self) -> None:
        self.target = 0

    def reset(self) -> None:
        self.target = 0

    def select(self, obs: Observation) -> int:
        if obs.seen[self.target]:
            self.target = (self.target + 1) % obs.n_targets
        return self.target


class GreedySelection:
    """The target with the largest p_j/p_max_j now; a target just corrected drops to σ_s²/p_max_j."""

    name = "greedy"

    def reset(self) -> None:
        pass

    def select(self, obs: Observation) -> int:
        return int(np.argmax(obs.ratio))


def paper(scenario: Any) -> PaperSelection:
    """The factory of ``paper`` (the policy needs nothing of the scenario)."""
    return PaperSelection()


def round_robin(scenario: Any) -> RoundRobinSelection:
    """The factory of ``round-robin``."""
    return RoundRobinSelection()


def greedy(scenario: Any) -> GreedySelection:
    """The factory of ``greedy``."""
    return GreedySelection()
