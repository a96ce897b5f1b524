"""Where local sweep workers come from: a fork server that has loaded numba and the compiled loop once.

Imports nothing but :mod:`multiprocessing`, so that ``vsmpc sweep`` starts the server first thing
(:mod:`vsmpc.launch`), before its own imports.
"""

from __future__ import annotations

import multiprocessing
from typing import Any

PRELOAD = "vsmpc.sweep.preload"
"""The module the fork server imports once (numba and the paper's compiled loop)."""


def worker_context() -> Any:
    """Where local workers come from: forked from a fork server that has loaded numba and the compiled
    loop's kernels once (:mod:`vsmpc.sweep.preload`), so that a worker starts in milliseconds, not the
    1.2 s of a fresh process; the server itself starts clean (no threads or state of the parent's), at
    the first sweep of a process and with that process's environment then. Where there is no fork
    server (Windows), spawned processes."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload([PRELOAD])
    return ctx


def start_worker_server() -> None:
    """Start the fork server now (it preloads while the caller prepares the sweep); no-op without one."""
    ctx = worker_context()
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()
