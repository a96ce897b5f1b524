"""Camera controllers and selection policies, with one registry each.

- :data:`CONTROLLERS`: ``mpc`` (the paper's MPC, :mod:`vsmpc.controllers.mpc`), ``round-robin``
  and ``greedy`` (full-speed baselines, :mod:`vsmpc.controllers.full_speed`). A factory takes
  ``(scenario, horizon, solver, selection)``; ``selection`` is None for the controller's own.
- :data:`SELECTIONS`: ``paper`` (rule (20)), ``round-robin``, ``greedy``
  (:mod:`vsmpc.controllers.selection`). A factory takes the scenario.

The shared types (:class:`Observation`, :class:`Controller`, :class:`SelectionPolicy`) are in the
leaf :mod:`vsmpc.controllers.base`. A new controller or policy is one new module and one
``register`` line here.
"""

from __future__ import annotations

from collections.abc import Callable

from vsmpc.backends import DEFAULT_SOLVER
from vsmpc.controllers.base import Controller, Observation, SelectionPolicy, shift
from vsmpc.controllers.full_speed import FullSpeedController
from vsmpc.controllers.lookahead import LookaheadSelection
from vsmpc.controllers.mpc import MPCController
from vsmpc.controllers.selection import GreedySelection, PaperSelection, RoundRobinSelection
from vsmpc.registry import Registry
from vsmpc.scenario import Scenario

SelectionFactory = Callable[[Scenario], SelectionPolicy]
ControllerFactory = Callable[[Scenario, int, str, "SelectionPolicy | None"], Controller]

SELECTIONS: Registry[SelectionFactory] = Registry("selection policy", "controller.selection")
"""Selection policies by name: a factory from the scenario."""
SELECTIONS.register("paper", lambda s: PaperSelection())
SELECTIONS.register("round-robin", lambda s: RoundRobinSelection())
SELECTIONS.register("greedy", lambda s: GreedySelection())
SELECTIONS.register("lookahead", LookaheadSelection)

CONTROLLERS: Registry[ControllerFactory] = Registry("controller", "controller")
"""Camera controllers by name: a factory ``(scenario, horizon, solver, selection) -> Controller``."""
def _mpc(s: Scenario, n: int, solver: str, sel: SelectionPolicy | None) -> Controller:
    """The MPC with ``sel``, else the scenario's ``[controller] selection`` (rule (20) by default)."""
    if sel is None and s.controller.selection != "paper":
        sel = make_selection(s.controller.selection, s)
    return MPCController(s, n, solver, selection=sel)


CONTROLLERS.register("mpc", _mpc)
CONTROLLERS.register("round-robin", lambda s, n, solver, sel: FullSpeedController(s, sel or RoundRobinSelection()))
CONTROLLERS.register("greedy", lambda s, n, solver, sel: FullSpeedController(s, sel or GreedySelection()))


def make_selection(name: str, scenario: Scenario) -> SelectionPolicy:
    """The selection policy ``name`` (``paper``, ``round-robin``, ``greedy``)."""
    return SELECTIONS.get(name)(scenario)


def make_controller(
    name: str, scenario: Scenario, horizon: int, solver: str = DEFAULT_SOLVER,
    selection: str | SelectionPolicy | None = None,
) -> Controller:
    """The controller ``name`` (``mpc`` with ``solver``, ``round-robin``, ``greedy``).

    ``selection`` replaces the controller's own policy (a name or a policy object); e.g. the MPC
    with ``round-robin`` selection flies the round-robin order through its boxes.
    """
    factory = CONTROLLERS.get(name)
    policy = make_selection(selection, scenario) if isinstance(selection, str) else selection
    return factory(scenario, horizon, solver, policy)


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
