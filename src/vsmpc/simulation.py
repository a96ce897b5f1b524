"""One whole run: :func:`simulate`, a loop over :class:`~vsmpc.closed_loop.ClosedLoop`.

The loop itself, its step order (docs/interpretation.md §1) and its step-by-step API are in
:mod:`vsmpc.closed_loop`; the noise convention (common random numbers, §10) in :mod:`vsmpc.noise`;
the log's arrays in :mod:`vsmpc.runlog`. These names are re-exported here for convenience.
"""

from __future__ import annotations

from collections.abc import Callable

from vsmpc.closed_loop import ClosedLoop
from vsmpc.controllers import Controller, SelectionPolicy
from vsmpc.estimators import Estimator
from vsmpc.noise import Noise, draw_noise, load_noise
from vsmpc.runlog import RunLog
from vsmpc.scenario import Scenario

__all__ = ["ClosedLoop", "Noise", "RunLog", "draw_noise", "load_noise", "simulate"]


def simulate(
    scenario: Scenario,
    *,
    horizon: int | None = None,
    solver: str | None = None,
    seed: int = 0,
    steps: int | None = None,
    noise: Noise | None = None,
    controller: Controller | str | None = None,
    selection: SelectionPolicy | str | None = None,
    estimator: Estimator | str | None = None,
    progress: Callable[[int], None] | None = None,
    engine: str = "auto",
) -> RunLog:
    """Run the closed loop to the end; returns its log. ``noise`` overrides the draws of ``seed``.

    ``controller`` is a controller object, or the name of one (``mpc``, ``round-robin``,
    ``greedy``); by default the MPC with ``solver`` and the paper's selection (20). ``progress(k)``
    is called after each step. ``engine``: ``auto`` (the compiled engine where it supports the loop),
    ``compiled`` or ``python`` (:mod:`vsmpc.engine`).
    """
    loop = ClosedLoop(
        scenario,
        horizon=horizon,
        solver=solver,
        seed=seed,
        steps=steps,
        noise=noise,
        controller=controller,
        selection=selection,
        estimator=estimator,
        engine=engine,
    )
    loop.run(progress)
    return loop.log()
