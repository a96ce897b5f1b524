"""What travels between the agent and the world each step: a :class:`Measurement` and a :class:`Command`.

The agent (:class:`vsmpc.agent.Agent`: estimator, controller, the robots' law) never reads the
world. At step k it is given the world's :class:`Measurement` (what the camera measured, and what
is known on board: headings, an altitude, the camera's velocity) and answers a :class:`Command`
(the camera's and the robots' inputs over the step). The simulated world (:class:`vsmpc.world.World`)
is one source of measurements and one sink of commands; a run's log holds every measurement, so
:func:`vsmpc.replay` is another, and real hardware (a ROS 2 node) a third (docs, "Driving the agent").

Target rows: index 0 the landmark, i robot i (:class:`vsmpc.layout.Layout`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_NOTHING: Mapping[str, Any] = {}


@dataclass(frozen=True, slots=True)
class Measurement:
    """The camera's measurements at one step, and what is known on board.

    Attributes:
        values: s̄_c = c − m + n_s (row 0) and s̄_i = r_i − c + n_s (rows 1 … N_r) [m], (N_r+1, 2),
            eq. (11); a value exists for every target, seen or not (only seen ones may be used).
        seen: whether each noisy value is inside the field of view, (N_r+1,), eq. (12).
        sigma: σ_s of these measurements [m], or None for the scenario's σ_s.
        known: the on-board states of the step by log-array name (``robots_heading`` θ_i [rad] of
            unicycles, ``camera_velocity`` v [m/s] of a double integrator, ``altitude`` h [m]): exact,
            not estimated (odometry, a compass, a range finder); empty for the paper's models.
        truth: the real positions (``camera`` (2,), ``robots`` (N_r, 2)) when the source knows them (a
            simulator, a replayed log), else None. Only an estimator for upper-bound studies reads it
            (``oracle``); hardware gives None.
    """

    values: FloatArray
    seen: BoolArray
    sigma: float | None = None
    known: Mapping[str, Any] = field(default_factory=dict)
    truth: Mapping[str, FloatArray] | None = None


@dataclass(frozen=True, slots=True)
class Command:
    """What the agent commands for step k.

    Attributes:
        k: the step.
        target: the target flown to (0 the landmark, i robot i; −1 for a velocity given without one).
        camera: the camera's command over the step, within its bounds: the velocity u_c [m/s] for the
            paper's camera (a double integrator's: its acceleration [m/s²]).
        robots: the robots' inputs over the step (N_r, 2), their law (8) (a unicycle's: (v, ω)).
        velocity: the camera's mean velocity over the step [m/s], (2,) (``u_camera`` of the log).
        inputs: the other models' inputs over the step by log-array name (``climb_rate`` [m/s]).
        solution: the controller's plan (a :class:`~vsmpc.solution.Solution`), None when the velocity
            was given.
        search: whether the plan flew a search around the target's model.
    """

    k: int
    target: int
    camera: FloatArray
    robots: FloatArray
    velocity: FloatArray
    inputs: Mapping[str, float] = field(default_factory=dict)
    solution: Any = None
    search: bool = False
