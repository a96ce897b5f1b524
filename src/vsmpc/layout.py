"""Who is who along the target and state axes of a run's arrays.

Two different things carry an index in the paper, and its index j = 0 stands for both:

- **targets** are what a measurement corrects and what the camera flies to: the landmark and the
  robots. The uncertainties p_j, the thresholds p_max_j, ``seen``, ``selected`` and a
  measurement's rows run over the targets: 0 the landmark, i robot i.
- **states** are what is estimated: the camera's position and the robots' positions. The models,
  the ``covariance`` of the log and the NEES run over the states: 0 the camera, i robot i.

A landmark in view corrects the camera state that sees it; a robot in view corrects its own state
(through the camera's model, whose error it inherits). With one camera and one landmark, the
paper's layout, both axes have N_r + 1 entries and index 0 means "the landmark" on one and "the
camera" on the other; :class:`Layout` names them apart so that more cameras and landmarks are
additions, not a reindexing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


def target_name(j: int) -> str:
    """Target j of the paper's layout (one landmark): ``landmark`` (j = 0), ``robot j``."""
    return "landmark" if j == 0 else f"robot {j}"


@dataclass(frozen=True)
class Target:
    """A target: what is corrected. ``kind`` landmark or robot, ``index`` 0-based within its kind,
    ``state`` the index of the state its sighting corrects."""

    kind: Literal["landmark", "robot"]
    index: int
    state: int

    @property
    def name(self) -> str:
        return "landmark" if self.kind == "landmark" else f"robot {self.index + 1}"


@dataclass(frozen=True)
class State:
    """An estimated state: ``kind`` camera or robot, ``index`` 0-based within its kind."""

    kind: Literal["camera", "robot"]
    index: int

    @property
    def name(self) -> str:
        return "camera" if self.kind == "camera" else f"robot {self.index + 1}"


@dataclass(frozen=True)
class Layout:
    """The targets and states of a run: landmarks then robots, cameras then robots."""

    n_robots: int
    n_cameras: int = 1
    n_landmarks: int = 1

    @property
    def targets(self) -> tuple[Target, ...]:
        landmarks = tuple(Target("landmark", i, 0) for i in range(self.n_landmarks))
        return landmarks + tuple(Target("robot", i, self.n_cameras + i) for i in range(self.n_robots))

    @property
    def states(self) -> tuple[State, ...]:
        cameras = tuple(State("camera", i) for i in range(self.n_cameras))
        return cameras + tuple(State("robot", i) for i in range(self.n_robots))

    @property
    def n_targets(self) -> int:
        return self.n_landmarks + self.n_robots

    def target_names(self) -> list[str]:
        """The targets' names (``landmark``, ``robot 1``, …)."""
        return [t.name for t in self.targets]

    def state_names(self) -> list[str]:
        """The estimated states' names (``camera``, ``robot 1``, …)."""
        return [s.name for s in self.states]

    def labels(self) -> list[str]:
        """Every target as the summaries print it (:meth:`label`)."""
        return [self.label(j) for j in range(self.n_targets)]

    def label(self, j: int) -> str:
        """Target j as the summaries print it: ``camera/landmark`` for the paper's landmark (the
        camera's own correction), ``robot i``."""
        t = self.targets[j]
        return "camera/landmark" if t.kind == "landmark" and self.n_landmarks == self.n_cameras == 1 else t.name
