"""What a sweep is: its settings, cells (products of parameter values) and tasks (cell × seed).

The base scenario is one camera's :class:`~vsmpc.scenario.Scenario` or a fleet's
:class:`~vsmpc.fleet.scenario.FleetScenario` (its cells and runs: :mod:`vsmpc.fleet.sweep`)."""

from __future__ import annotations

import itertools
import json
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from vsmpc.backends import DEFAULT_SOLVER
from vsmpc.errors import InputError
from vsmpc.fleet import file as fleet_file
from vsmpc.fleet.scenario import FleetScenario
from vsmpc.scenario import Scenario
from vsmpc.scenario_file import from_dict, to_dict

AnyScenario = Scenario | FleetScenario
"""A sweep's scenario: one camera's or a fleet's."""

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
    """Refuse a value given twice (equal as Python compares them: 1, 1.0 and true are one value), in
    linear time (a set; the rare unhashable value, a TOML table, in a list)."""
    seen: set[Any] = set()
    unhashable: list[Any] = []
    for v in values:
        try:
            twice = v in seen
            seen.add(v)
        except TypeError:
            twice = v in unhashable
            unhashable.append(v)
        if twice:
            raise InputError(option, v, "value given twice")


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


def _scalar(text: str, option: str = "--set") -> Any:
    """A value as TOML reads it (1 → int, 0.05 → float, true → bool, "x" → str), else the bare text;
    one nesting arrays or tables more than :data:`vsmpc.reading.MAX_DEPTH` deep is an InputError."""
    from vsmpc.reading import MAX_DEPTH, check_depth

    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:
        raise InputError(option, text, f"nested more than {MAX_DEPTH} levels deep") from None
    check_depth(value, option)
    return value


OPTIONAL_FIELDS = {("estimator", "start_variance")}
"""(table, key) of the settings ``to_dict()`` leaves out while unset, which ``--set`` may still set."""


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
            if key not in node and depth == len(parts) - 1 and (where, key) in OPTIONAL_FIELDS:
                return node, key  # an optional setting a scenario's tables leave out when unset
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


def apply_set(scenario: AnyScenario, field_path: str, value: Any) -> AnyScenario:
    """The scenario with one field of its TOML tables (``robots.0.sigma``; a fleet's ``cameras.1.sigma``) changed,
    validated again."""
    read: Callable[..., AnyScenario] = fleet_file.from_dict if isinstance(scenario, FleetScenario) else from_dict
    data = fleet_file.to_dict(scenario) if isinstance(scenario, FleetScenario) else to_dict(scenario)
    node, key = _locate(data, field_path.split("."), field_path)
    node[key] = value
    try:
        return read(data, name=scenario.name)
    except InputError as exc:
        raise InputError(f"--set {field_path}", value, f"rejected: {exc.field}: {exc.problem}") from None


def parse_set(text: str, scenario: AnyScenario) -> tuple[str, tuple[Any, ...]]:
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
    values = tuple(_scalar(t, f"--set {name}") for t in _tokens(f"--set {name}", values_text))
    _no_duplicates(f"--set {name}", values)
    for v in values:
        _applied(scenario, name, v)  # memoised: the sweep's cells reuse these scenarios
    return name, values


# ----------------------------------------------------------------------------------------
# The sweep: settings, cells, tasks


@dataclass(frozen=True)
class Task:
    """One run: a cell's scenario, horizon and solver, with a seed."""

    cell: dict[str, Any]
    seed: int
    scenario: AnyScenario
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

    scenario: AnyScenario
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
        if len(set(names)) < len(names):
            twice = next(name for i, name in enumerate(names) if name in names[:i])
            raise InputError("--set", twice, "field given twice (give all its values at once: F=V1,V2)")
        _no_duplicates("--seeds", self.seeds)
        if isinstance(self.scenario, FleetScenario):
            from vsmpc.fleet.sweep import check_controllers

            check_controllers(self.controllers)
        for name, values in self.axes:
            _no_duplicates("--set " + name if name not in ("controller", "horizon", "solver") else f"--{name}", values)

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
            "scenario": fleet_file.to_dict(s) if isinstance(s := self.scenario, FleetScenario) else to_dict(s),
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
            scenario=fleet_file.from_dict(settings["scenario"]),  # one camera's tables: scenario_file.from_dict
            seeds=tuple(settings["seeds"]),
            horizons=axes["horizon"],
            solvers=axes["solver"],
            sets=tuple((n, v) for n, v in axes.items() if n not in fixed),
            controllers=axes.get("controller", ("mpc",)),
            steps=settings["steps"],
        )

    def tasks(self) -> list[Task]:
        """Every run, cells in order and seeds in order within each (all cells validated first).

        The cells share their validation, so that only what differs between them is checked again: a
        cell's scenario is the base at the cell's horizon with its ``--set`` values applied one after
        another (:func:`apply_set`, which validates), each step memoised, so cells that share the first
        values share those scenarios and a cell costs one scenario check, not one per parameter; the run
        checks (:func:`~vsmpc.validation.check_cell`) are made once per distinct scenario and solver, and
        what depends only on the paths (their finiteness, the horizon rule's d_max) once per distinct paths.
        """
        from vsmpc.horizon import resolve
        from vsmpc.validation import check_cell

        resolve_n: Callable[[Any], int] = resolve
        check: Callable[[Any, int, int, str], None] = check_cell
        if isinstance(self.scenario, FleetScenario):  # N of a fleet: its cameras'; every camera's view checked
            from vsmpc.fleet.scenario import fleet_horizon
            from vsmpc.fleet.sweep import check_fleet_cell

            resolve_n, check = fleet_horizon, check_fleet_cell
        out: list[Task] = []
        cells = self.cells()
        if len(cells) * len(self.seeds) > MAX_RUNS:
            raise InputError(
                "--seeds", f"{len(cells)} cells x {len(self.seeds)} seeds", f"at most {MAX_RUNS} runs in one sweep"
            )
        fixed = ("horizon", "solver", "controller")
        scenarios: dict[str, AnyScenario] = {}  # by the cell's horizon and first set values (JSON)
        horizons: dict[str, int] = {}  # N of a cell's scenario, by its key
        checked: set[tuple[str, int, str]] = set()
        steps = self.steps
        for cell in cells:
            key: list[Any] = [cell["horizon"]]
            s = scenarios.get(_memo_key(key))
            if s is None:  # the base itself at its own horizon: the scenarios parse_set validated are reused
                same = cell["horizon"] == self.scenario.horizon and type(cell["horizon"]) is type(self.scenario.horizon)
                s = self.scenario if same else self.scenario.with_(horizon=cell["horizon"])
                scenarios[_memo_key(key)] = s
            for name, value in cell.items():
                if name in fixed:
                    continue
                key.append([name, value])
                memo = _memo_key(key)
                hit = scenarios.get(memo)
                s = scenarios[memo] = _applied(s, name, value) if hit is None else hit
            memo = _memo_key(key)
            n = horizons.get(memo)
            if n is None:
                n = horizons[memo] = resolve_n(s)
            controller = cell.get("controller", "mpc")
            solver = cell["solver"] if controller == "mpc" else "baseline"
            if (memo, n, solver) not in checked:
                check(s, n, steps or s.steps, solver)
                checked.add((memo, n, solver))
            out.extend(Task(cell, seed, s, n, cell["solver"], steps, controller) for seed in self.seeds)
        _APPLIED.clear()
        return out


_APPLIED: dict[tuple[int, str, str], tuple[AnyScenario, AnyScenario]] = {}
"""Scenarios :func:`apply_set` made, by (id of the scenario, field, value), holding the scenario so its id
stays its own: :func:`parse_set` validates each value on the base, and :meth:`Sweep.tasks` reuses them."""
_APPLIED_MAX = 2**15


def _applied(scenario: AnyScenario, field_path: str, value: Any) -> AnyScenario:
    """:func:`apply_set`, memoised (see :data:`_APPLIED`)."""
    key = (id(scenario), field_path, _memo_key([value]))
    hit = _APPLIED.get(key)
    if hit is not None and hit[0] is scenario:
        return hit[1]
    out = apply_set(scenario, field_path, value)
    if len(_APPLIED) >= _APPLIED_MAX:
        _APPLIED.clear()
    _APPLIED[key] = (scenario, out)
    return out


def _memo_key(parts: list[Any]) -> str:
    """A cell's horizon and set values so far as a key (JSON: 1, 1.0 and true stay apart)."""
    return json.dumps(parts, separators=(",", ":"), default=repr)


# ----------------------------------------------------------------------------------------
# One run (in a worker)
