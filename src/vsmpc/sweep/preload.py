"""Imported once by the local pool's fork server (:func:`vsmpc.sweep.engines.worker_context`): loads numba
and the kernels of the paper's compiled closed loop, so that every worker forked from the server has them
(the Python loop's step, 0.15 s more, is loaded by the workers that need it). A failure here only costs the
workers that time (each loads what it needs itself)."""

from __future__ import annotations


def _load() -> None:
    try:
        from vsmpc.closed_loop import ClosedLoop
        from vsmpc.scenario import paper_scenario

        ClosedLoop(paper_scenario(), horizon=22, steps=2).run()
    except Exception:  # never stop the fork server
        pass


_load()
