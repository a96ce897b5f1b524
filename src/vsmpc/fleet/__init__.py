"""Fleets: several cameras share the robots, several landmarks correct the cameras (docs/interpretation.md §18).

- :class:`FleetScenario` (:mod:`vsmpc.fleet.scenario`), read from ``[[cameras]]``/``[[landmarks]]`` by
  :func:`vsmpc.fleet.load` (``vsmpc.load`` reads one camera's files);
- :class:`FleetLoop` (:mod:`vsmpc.fleet.loop`): the world, the fleet's estimator, the assignment and one MPC per
  camera, stepped once per step; :func:`simulate_fleet` runs one;
- :mod:`vsmpc.fleet.assignment`: who corrects whom (``paper``, ``lookahead``, ``round-robin``, ``greedy``);
- :mod:`vsmpc.fleet.log`: the log, its metrics and its run folder.
"""

from __future__ import annotations

from typing import Any

from vsmpc.fleet.scenario import FleetScenario

__all__ = ["FleetLoop", "FleetScenario", "load", "simulate_fleet"]


def __getattr__(name: str) -> Any:
    if name == "FleetLoop":
        from vsmpc.fleet.loop import FleetLoop

        return FleetLoop
    raise AttributeError(name)


def load(path: Any) -> Any:
    """A scenario file or packaged name: a :class:`FleetScenario` for a fleet (``two-uavs``, ``fleet``,
    ``corridor``), else the :class:`~vsmpc.scenario.Scenario` (:func:`vsmpc.fleet.file.load`)."""
    from vsmpc.fleet.file import load as load_file

    return load_file(path)


def simulate_fleet(fleet: FleetScenario, **kwargs: Any) -> Any:
    """One fleet run: ``FleetLoop(fleet, **kwargs).run()`` (its :class:`~vsmpc.fleet.log.FleetLog`)."""
    from vsmpc.fleet.loop import FleetLoop

    return FleetLoop(fleet, **kwargs).run()
