"""Imported once by the local pool's fork server (:func:`vsmpc.sweep.engines.worker_context`): loads numba
and the kernels of the paper's closed loop, on both engines, so that every worker forked from the server has
them. A failure here only costs the workers that time (each loads what it needs itself)."""

from __future__ import annotations


def _load() -> None:
    try:
        from vsmpc.closed_loop import ClosedLoop
        from vsmpc.scenario import paper_scenario

        for engine in ("auto", "python"):
            ClosedLoop(paper_scenario(), horizon=22, steps=2, engine=engine).run()
    except Exception:  # never stop the fork server
        pass


_load()
