"""Command line ``vsmpc`` (``main(argv=None) -> int``), one module per group of subcommands.

Each module in :data:`COMMAND_MODULES` has ``register(subparsers)``, which adds its subcommands
and sets ``func`` (``args -> int``) on each. Exit codes: 0 done, 2 bad input (one line on stderr
naming the field and the value, nothing written), 130 interrupted.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import signal
import sys
from typing import Any

from vsmpc.cli.common import Parser
from vsmpc.errors import InputError

COMMAND_MODULES = (
    "vsmpc.cli.run",
    "vsmpc.cli.figures",
    "vsmpc.cli.sweep",
    "vsmpc.cli.consistency",
    "vsmpc.cli.stats",
    "vsmpc.cli.scenarios",
)

FLAGS = {name: f"--{name}" for name in ("horizon", "steps", "solver", "controller", "noise", "seed")}
# (estimator.kind is a scenario field: its errors keep that name, which --estimator also sets)
"""Library arguments whose errors the command line reports under its own option names."""


def as_option(exc: InputError) -> InputError:
    """``exc`` with a library argument's field (``noise[camera]``) named as the option (``--noise[camera]``)."""
    root = exc.field.split("[", 1)[0]
    if root not in FLAGS:
        return exc
    return InputError(FLAGS[root] + exc.field[len(root) :], exc.value, exc.problem)


DESCRIPTION = """\
Active perception by model predictive control (Cazy, Wieber, Robuffo Giordano, Chaumette).

A camera on a UAV with a small field of view keeps ground robots on their planned paths by
looking at them now and then, and at a known landmark to correct its own drift. An MPC with
uncertainty-driven tolerance constraints decides where it flies. Every command defaults to the
paper's scenario (Sect. IV-A); pass a TOML file (see scenarios/paper.toml) to change it.

examples:
  vsmpc run                          # the paper's scenario, N = 22, exact solver (dp), seed 0
  vsmpc run --horizon 1 --seed 3     # the paper's Fig. 4 setting
  vsmpc run --solver cobyla          # the paper's solver (NLopt COBYLA, 40 ms cap)
  vsmpc horizon                      # Nmin_j, p_max_j, d_max, N from (27), check (28)
"""


def _version() -> str:
    from vsmpc._version import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="vsmpc", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (one line, exit 2)
        return exc.code if isinstance(exc.code, int) else 2
    if args.command is None:
        parser.print_help()
        return 2
    previous = _terminate_as_interrupt()
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe (`| head`) fails here, inside the handlers below, not at exit
        return code
    except InputError as exc:
        print(f"vsmpc: error: {as_option(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vsmpc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `vsmpc scenarios | head`: the reader has what it wanted; stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:
        # the machine failed us (disk full, I/O error): 1; a place we cannot write (permissions,
        # a too-long name, a symlink loop, a read-only file system): 2, as any bad input
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"vsmpc: error: cannot write or read {where}{exc.strerror or exc}", file=sys.stderr)
        return 1 if exc.errno in MACHINE_ERRORS else 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


MACHINE_ERRORS = {errno.ENOSPC, errno.EIO, errno.EDQUOT}
"""OS errors that are the machine's failure (exit 1), not a bad input (exit 2)."""


def _terminate_as_interrupt() -> Any:
    """SIGTERM raises KeyboardInterrupt in the main thread, so that a terminated command cleans up
    (temporary folders, worker processes) as on Ctrl-C; returns the previous handler (None off the
    main thread, where signals cannot be set)."""

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        return None
