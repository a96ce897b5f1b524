"""What a sweep is: its settings, cells (products of parameter values) and tasks (cell × seed)."""

from __future__ import annotations

import itertools
import json
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from vsmpc.backends import DEFAULT_SOLVER
from vsmpc.errors import InputError
from vsmpc.scenario import Scenario
from vsmpc.scenario_file import from_dict, to_dict

SETTINGS_FILE = "sweep.json"
RESULTS_FILE = "results.jsonl"
FORMAT = 1
TIMING_KEYS = ("wall_time", "solve_time_median", "solve_time_p99", "solve_time_max")
"""Entries of :func:`vsmpc.results.metrics` measured with a clock; rows keep them apart in ``timing``."""


class SweepAborted(RuntimeError):
    """The engine failed (the Dask cluster went away); rows written so far are kept."""


# ----------------------------------------------------------------------------------------
# Parameters


def _tokens(option: str, text: str) -> list[str]:
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        raise InputError(option, text, "expected a comma-separated list of values, e.g. 1,5,10")
    return items


def _no_duplicates(option: str, values: Sequence[Any]) -> None:
    seen: list[Any] = []
    for v in values:
        if v in seen:
            raise InputError(option, v, "value given twice")
        seen.append(v)


MAX_SEEDS = 10**6
"""Most seeds in one sweep (a million runs: about 3.5 h of the paper's scenario on 2 cores)."""
MAX_RUNS = 10**6
"""Most runs (cells × seeds) in one sweep: its rows are kept in memory (about 2 KB each)."""


def parse_seeds(text: str) -> tuple[int, ...]:
    """``0:500`` (start:stop, stop excluded), ``3``, ``0,4,9`` or a mix (``0:10,20:30``)."""
    seeds: list[int] = []
    for tok in _tokens("--seeds", text):
        try:
            bounds = [int(b) for b in tok.split(":")]
        except ValueError:
            raise InputError("--seeds", tok, "expected an integer or a range START:STOP") from None
        if len(bounds) == 1:
            seeds.append(bounds[0])
        elif len(bounds) == 2:
            if bounds[1] <= bounds[0]:
                raise InputError("--seeds", tok, "empty range: STOP must be > START (STOP is excluded)")
            if len(seeds) + bounds[1] - bounds[0] > MAX_SEEDS:
                raise InputError("--seeds", tok, f"at most {MAX_SEEDS} seeds in one sweep")
            seeds.extend(range(bounds[0], bounds[1]))
        else:
            raise InputError("--seeds", tok, "expected an integer or a range START:STOP")
    if len(seeds) > MAX_SEEDS:
        raise InputError("--seeds", text[:40], f"at most {MAX_SEEDS} seeds in one sweep")
    if any(s < 0 for s in seeds):
        raise InputError("--seeds", min(seeds), "seeds must be >= 0")
    if any(s >= 2**63 for s in seeds):
        raise InputError("--seeds", max(seeds), "seeds must be < 2**63")
    _no_duplicates("--seeds", seeds)
    return tuple(seeds)


def parse_horizons(text: str) -> tuple[int | str, ...]:
    """``1,5,22`` or ``auto`` (eq. (27)); integers ≥ 1."""
    out: list[int | str] = []
    for tok in _tokens("--horizon", text):
        if tok == "auto":
            out.append("auto")
            continue
        try:
            n = int(tok)
        except ValueError:
            raise InputError("--horizon", tok, "expected an integer >= 1 or 'auto'") from None
        if n < 1:
            raise InputError("--horizon", n, "must be >= 1")
        out.append(n)
    _no_duplicates("--horizon", out)
    return tuple(out)


def _choices(option: str, text: str, known: Sequence[str], what: str) -> tuple[str, ...]:
    out = _tokens(option, text)
    for value in out:
        if value not in known:
            raise InputError(option, value, f"unknown {what} (known: {', '.join(known)})")
    _no_duplicates(option, out)
    return tuple(out)


def parse_solvers(text: str) -> tuple[str, ...]:
    """``--solver qp,cobyla``: the MPC backends to compare."""
    from vsmpc.backends import BACKENDS

    return _choices("--solver", text, BACKENDS.names(), "solver")


def parse_controllers(text: str) -> tuple[str, ...]:
    """``--controller mpc,round-robin,greedy``: the camera controllers to compare."""
    from vsmpc.controllers import CONTROLLERS

    return _choices("--controller", text, CONTROLLERS.names(), "controller")


def _scalar(text: str) -> Any:
    """A value as TOML reads it (1 → int, 0.05 → float, true → bool, "x" → str), else the bare text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _locate(data: Any, parts: Sequence[str], field: str) -> tuple[Any, str | int]:
    """The container of the field ``parts`` in a scenario's ``to_dict()`` and the key in it."""
    node = data
    for depth, part in enumerate(parts):
        where = ".".join(parts[:depth]) or "the scenario"
        if isinstance(node, list):
            try:
                key: str | int = int(part)
            except ValueError:
                raise InputError(f"--set {field}", part, f"{where} is a list: expected an index") from None
            if not 0 <= int(key) < len(node):
                raise InputError(f"--set {field}", part, f"index out of range: {where} has {len(node)} entries")
        elif isinstance(node, dict):
            key = part
            if key not in node:
                known = ", ".join(sorted(node))
                raise InputError(f"--set {field}", part, f"unknown field in {where} (known: {known})")
        else:
            raise InputError(f"--set {field}", part, f"{where} is a value, not a table")
        if depth == len(parts) - 1:
            value = node[key]
            if isinstance(value, (dict, list)):
                raise InputError(f"--set {field}", field, "not a single value (set its entries one by one)")
            return node, key
        node = node[key]
    raise InputError("--set", field, "empty field name")


def apply_set(scenario: Scenario, field_path: str, value: Any) -> Scenario:
    """The scenario with one field of its TOML tables (``robots.0.sigma``) changed, validated again."""
    data = to_dict(scenario)
    node, key = _locate(data, field_path.split("."), field_path)
    node[key] = value
    try:
        return from_dict(data, name=scenario.name)
    except InputError as exc:
        raise InputError(f"--set {field_path}", value, f"rejected: {exc.field}: {exc.problem}") from None


def parse_set(text: str, scenario: Scenario) -> tuple[str, tuple[Any, ...]]:
    """``FIELD=V1,V2,…`` → (field, values); the field and every value are checked on ``scenario``."""
    if "=" not in text:
        raise InputError("--set", text, "expected FIELD=V1,V2,... (e.g. robots.0.sigma=0.05,0.09)")
    name, _, values_text = text.partition("=")
    name = name.strip()
    parts = name.split(".")
    if not name or any(not p for p in parts):
        raise InputError("--set", text, "expected FIELD=V1,V2,... with a dotted field name")
    if name == "simulation.horizon":
        raise InputError("--set", name, "use --horizon to sweep the horizon")
    if name == "name":
        raise InputError("--set", name, "the scenario's name cannot be swept")
    values = tuple(_scalar(t) for t in _tokens(f"--set {name}", values_text))
    _no_duplicates(f"--set {name}", values)
    for v in values:
        apply_set(scenario, name, v)
    return name, values


# ----------------------------------------------------------------------------------------
# The sweep: settings, cells, tasks


@dataclass(frozen=True)
class Task:
    """One run: a cell's scenario, horizon and solver, with a seed."""

    cell: dict[str, Any]
    seed: int
    scenario: Scenario
    horizon: int
    solver: str
    steps: int | None
    controller: str = "mpc"
    engine: str = "auto"
    """The closed loop's engine (:mod:`vsmpc.engine`): not a setting, it does not change the run."""

    @property
    def key(self) -> tuple[str, int]:
        return cell_key(self.cell), self.seed


def cell_key(cell: dict[str, Any]) -> str:
    return json.dumps(cell, separators=(",", ":"))


@dataclass(frozen=True)
class Sweep:
    """What to run: a base scenario, the parameters with their values, the seeds, the steps."""

    scenario: Scenario
    seeds: tuple[int, ...]
    horizons: tuple[int | str, ...] = ()
    solvers: tuple[str, ...] = (DEFAULT_SOLVER,)
    sets: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    controllers: tuple[str, ...] = ("mpc",)
    """Camera controllers; an axis of the sweep only when other than the MPC alone."""
    steps: int | None = None

    def __post_init__(self) -> None:
        if not self.seeds:
            raise InputError("--seeds", "", "no seeds")
        if self.steps is not None and self.steps < 1:
            raise InputError("--steps", self.steps, "must be >= 1")
        names = [name for name, _ in self.sets]
        for name in names:
            if names.count(name) > 1:
                raise InputError("--set", name, "field given twice (give all its values at once: F=V1,V2)")

    @property
    def axes(self) -> list[tuple[str, tuple[Any, ...]]]:
        horizons = self.horizons or (self.scenario.horizon,)
        controller = [("controller", tuple(self.controllers))] if self.controllers != ("mpc",) else []
        return [*controller, ("horizon", tuple(horizons)), ("solver", tuple(self.solvers)), *self.sets]

    def cells(self) -> list[dict[str, Any]]:
        names = [n for n, _ in self.axes]
        return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(v for _, v in self.axes))]

    def settings(self) -> dict[str, Any]:
        """What ``sweep.json`` records and a resume must match (JSON-normalised)."""
        raw = {
            "scenario": to_dict(self.scenario),
            "parameters": [[n, list(v)] for n, v in self.axes],
            "seeds": list(self.seeds),
            "steps": self.steps,
        }
        out: dict[str, Any] = json.loads(json.dumps(raw))
        return out

    @classmethod
    def from_settings(cls, settings: dict[str, Any]) -> Sweep:
        """The sweep ``sweep.json`` records (:meth:`settings`), for commands that read a sweep folder."""
        axes = {name: tuple(values) for name, values in settings["parameters"]}
        fixed = ("controller", "horizon", "solver")
        return cls(
            scenario=from_dict(settings["scenario"]),
            seeds=tuple(settings["seeds"]),
            horizons=axes["horizon"],
            solvers=axes["solver"],
            sets=tuple((n, v) for n, v in axes.items() if n not in fixed),
            controllers=axes.get("controller", ("mpc",)),
            steps=settings["steps"],
        )

    def tasks(self) -> list[Task]:
        """Every run, cells in order and seeds in order within each (all cells validated first)."""
        from vsmpc.horizon import resolve
        from vsmpc.validation import check_runnable

        out: list[Task] = []
        cells = self.cells()
        if len(cells) * len(self.seeds) > MAX_RUNS:
            raise InputError(
                "--seeds", f"{len(cells)} cells x {len(self.seeds)} seeds", f"at most {MAX_RUNS} runs in one sweep"
            )
        for cell in cells:
            s = self.scenario
            for name, value in cell.items():
                if name not in ("horizon", "solver", "controller"):
                    s = apply_set(s, name, value)
            s = s.with_(horizon=cell["horizon"])
            n = resolve(s)
            controller = cell.get("controller", "mpc")
            check_runnable(s, n, self.steps or s.steps, cell["solver"] if controller == "mpc" else "baseline")
            out.extend(Task(cell, seed, s, n, cell["solver"], self.steps, controller) for seed in self.seeds)
        return out


# ----------------------------------------------------------------------------------------
# One run (in a worker)
