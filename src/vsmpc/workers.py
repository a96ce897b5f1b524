"""Where local sweep workers come from: a fork server that has loaded numba and the compiled loop once.

Imports nothing but :mod:`multiprocessing`, so that ``vsmpc sweep`` starts the server first thing
(:mod:`vsmpc.launch`), before its own imports.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import sys
from collections.abc import Iterator
from importlib.machinery import ModuleSpec
from typing import Any

PRELOAD = "vsmpc.sweep.preload"
"""The module the fork server imports once (numba and the paper's compiled loop)."""
FLEET_PRELOAD = "vsmpc.sweep.preload_fleet"
"""What the fork server of a fleet's sweep imports after it (the compiled fleet loop)."""


def worker_context(fleet: bool = False) -> Any:
    """Where local workers come from: forked from a fork server that has loaded numba and the compiled
    loop's kernels once (:mod:`vsmpc.sweep.preload`, and for a ``fleet`` sweep the compiled fleet loop's,
    :mod:`vsmpc.sweep.preload_fleet`), so that a worker starts in milliseconds, not the 1.2 s of a fresh
    process; the server itself starts clean (no threads or state of the parent's), at the first sweep of a
    process and with that process's environment and preloads then. Where there is no fork server (Windows),
    spawned processes."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload([PRELOAD, FLEET_PRELOAD] if fleet else [PRELOAD])
    return ctx


def names_a_fleet(source: str) -> bool:
    """Whether a sweep's scenario argument (a packaged name or a file) is a fleet's, by a look at its text (a
    ``[[cameras]]`` table) without reading it as a scenario: only the fork server's preload depends on it."""
    from pathlib import Path

    here = Path(__file__).resolve().parent / "scenarios"  # vsmpc.outputs.PACKAGED, not imported: see above
    for path in (here / "fleets" / f"{source}.toml", Path(source)):
        try:
            if path.is_file() and path.stat().st_size <= 1 << 20:
                return any(line.strip().startswith("[[cameras]]") for line in path.read_text("utf-8").splitlines())
        except (OSError, UnicodeDecodeError, ValueError):
            return False
    return False


def start_worker_server(fleet: bool = False) -> None:
    """Start the fork server now (it preloads while the caller prepares the sweep); no-op without one."""
    ctx = worker_context(fleet)
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


@contextlib.contextmanager
def main_not_imported(needed: bool) -> Iterator[None]:
    """Processes started within do not import the parent's main script again, unless it is ``needed`` (the
    function they run is defined there).

    A fork-server or spawned child runs the parent's main *script* again before its task (multiprocessing's
    "bootstrapping phase"), so a script that calls :func:`vsmpc.sweep.run_sweep` at top level, without an
    ``if __name__ == "__main__":`` guard, starts the sweep again in every worker, and fails (a script read
    from stdin cannot be run again at all). The workers run vsmpc's own functions, which need nothing of
    the script: while they start, the main module is given a module spec named ``__main__``, which
    multiprocessing takes as "nothing to import". A script run with ``python -m`` (a spec with its own
    name) is left as it is."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    if needed or main is None or getattr(spec, "name", None) is not None:
        yield
        return
    main.__spec__ = ModuleSpec("__main__", None)
    try:
        yield
    finally:
        main.__spec__ = spec
