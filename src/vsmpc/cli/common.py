"""Pieces shared by the subcommands: argument types, the scenario option, the parser class."""

from __future__ import annotations

import argparse
from typing import Any

from vsmpc.errors import InputError
from vsmpc.scenario import Scenario, paper_scenario
from vsmpc.scenario_file import load


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2 (argparse's own convention)."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: error: {message}\n")


def horizon_arg(text: str) -> int | str:
    """``--horizon``: an integer ≥ 1 or ``auto``."""
    if text == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1 or 'auto', got {text!r}") from None


class DefaultsFormatter(argparse.HelpFormatter):
    """Adds "(default: X)" to an option's help unless the help already says its default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS) or action.nargs == 0:
            return text
        return text + " (default: %(default)s)"


def choices_help(registry: Any, what: str) -> str:
    """``what`` and every member of ``registry`` with its one line (``dp: exact chain solver; qp: …``),
    generated from the registry, plug-ins included (their lines are not imported)."""
    return f"{what}: " + "; ".join(f"{n}: {registry.summary(n, load=False)}" for n in registry.names())


def add_force_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """``--force``: replace an existing output, only if vsmpc wrote it (:mod:`vsmpc.outputs`)."""
    parser.add_argument(
        "--force",
        action="store_true",
        help=f"replace an existing {what} (only one vsmpc wrote: any other file is never replaced)",
    )


def add_scenario_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", help="scenario TOML file or packaged name (default: the paper's)")


def load_scenario(path: str | None, horizon: int | str | None = None) -> Scenario:
    """The scenario of ``path`` (the paper's when None), with ``--horizon`` applied."""
    s = paper_scenario() if path is None else load(path)
    if horizon is not None:
        if isinstance(horizon, int) and horizon < 1:
            raise InputError("--horizon", horizon, "must be >= 1 or 'auto'")
        s = s.with_(horizon=horizon)
    return s


def load_any_scenario(path: str | None, horizon: int | str | None = None) -> Any:
    """:func:`load_scenario`, or the :class:`~vsmpc.fleet.scenario.FleetScenario` of a fleet file."""
    if path is not None:
        from vsmpc.fleet.file import load as load_any

        s = load_any(path)
        if not isinstance(s, Scenario):
            if horizon is not None:
                if isinstance(horizon, int) and horizon < 1:
                    raise InputError("--horizon", horizon, "must be >= 1 or 'auto'")
                s = s.with_(horizon=horizon)
            return s
    return load_scenario(path, horizon)


def add_engine_argument(parser: argparse.ArgumentParser) -> None:
    from vsmpc.engine import ENGINES

    parser.add_argument(
        "--engine",
        default="auto",
        choices=ENGINES,
        help="closed-loop engine: auto (the compiled loop where it runs the scenario's models, estimator, "
        "controller and policy, else the Python loop), compiled (refuse what it cannot run), python (the "
        "reference loop); the run is the same bit for bit",
    )
