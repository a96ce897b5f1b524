"""Imported by the local pool's fork server after :mod:`vsmpc.sweep.preload` when the sweep is a fleet's
(:func:`vsmpc.workers.worker_context`): loads the compiled fleet loop's kernels (:mod:`vsmpc.fleet.engine`) and
builds its tables once, so that no worker spends its first run loading them (0.5–0.7 s a worker here). A paper
sweep's server does not import it. A failure here only costs the workers that time."""

from __future__ import annotations


def _load() -> None:
    try:
        from vsmpc.fleet.file import load
        from vsmpc.fleet.loop import FleetLoop
        from vsmpc.fleet.scenario import FleetScenario

        fleet = load("two-uavs")
        if isinstance(fleet, FleetScenario):
            FleetLoop(fleet, steps=2).run()
    except Exception:  # never stop the fork server
        pass


_load()
