"""The ``vsmpc`` command's entry point: :func:`vsmpc.cli.main`, after starting what must start first.

``vsmpc sweep`` on the local pool starts its workers' fork server (:mod:`vsmpc.workers`) before this
process imports the command line, so that the server's preload (numba and the compiled loop, about
0.7 s) overlaps this process's imports and the sweep's preparation, and the server itself imports
this small module as the parent's main one, not the whole command line.
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["sweep"] and not {"--scheduler", "-h", "--help"} & set(args):
        from vsmpc.workers import names_a_fleet, start_worker_server

        start_worker_server(fleet=len(args) > 1 and names_a_fleet(args[1]))
    from vsmpc.cli import main as cli_main

    return cli_main(args)
