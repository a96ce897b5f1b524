"""Camera controllers and selection policies (their registries are in :mod:`vsmpc.plugins`).

- :data:`CONTROLLERS`: ``mpc`` (the paper's MPC, :mod:`vsmpc.controllers.mpc`), ``round-robin``
  and ``greedy`` (full-speed baselines, :mod:`vsmpc.controllers.full_speed`). A factory takes
  ``(scenario, horizon, solver, selection)``; ``selection`` is None for the controller's own.
- :data:`SELECTIONS`: ``paper`` (rule (20)), ``round-robin``, ``greedy``
  (:mod:`vsmpc.controllers.selection`) and ``lookahead`` (:mod:`vsmpc.controllers.lookahead`). A
  factory takes the scenario.

The shared types (:class:`Observation`, :class:`Controller`, :class:`SelectionPolicy`) are in the
leaf :mod:`vsmpc.controllers.base`. A new controller or policy is one new module and one
``register`` line in :mod:`vsmpc.plugins` (or an entry point ``controller.NAME``/``selection.NAME``).
The classes below are imported on first use, so importing this package loads no solver.
"""

from __future__ import annotations

from typing import Any

from vsmpc.controllers.base import Controller, Observation, SelectionPolicy, shift
from vsmpc.plugins import CONTROLLERS, DEFAULT_SOLVER, SELECTIONS
from vsmpc.scenario import Scenario

_LAZY = {
    "MPCController": "vsmpc.controllers.mpc",
    "FullSpeedController": "vsmpc.controllers.full_speed",
    "LookaheadSelection": "vsmpc.controllers.lookahead",
    "PaperSelection": "vsmpc.controllers.selection",
    "RoundRobinSelection": "vsmpc.controllers.selection",
    "GreedySelection": "vsmpc.controllers.selection",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'vsmpc.controllers' has no attribute {name!r}")


def make_selection(name: str, scenario: Scenario) -> SelectionPolicy:
    """The selection policy ``name`` (``paper``, ``round-robin``, ``greedy``, ``lookahead``)."""
    policy: SelectionPolicy = SELECTIONS.get(name)(scenario)
    return policy


def make_controller(
    name: str,
    scenario: Scenario,
    horizon: int,
    solver: str = DEFAULT_SOLVER,
    selection: str | SelectionPolicy | None = None,
) -> Controller:
    """The controller ``name`` (``mpc`` with ``solver``, ``round-robin``, ``greedy``).

    ``selection`` replaces the controller's own policy (a name or a policy object); e.g. the MPC
    with ``round-robin`` selection flies the round-robin order through its boxes.
    """
    factory = CONTROLLERS.get(name)
    policy = make_selection(selection, scenario) if isinstance(selection, str) else selection
    controller: Controller = factory(scenario, horizon, solver, policy)
    return controller


__all__ = [
    "CONTROLLERS",
    "SELECTIONS",
    "Controller",
    "FullSpeedController",
    "GreedySelection",
    "LookaheadSelection",
    "MPCController",
    "Observation",
    "PaperSelection",
    "RoundRobinSelection",
    "SelectionPolicy",
    "make_controller",
    "make_selection",
    "shift",
]
