"""Hardening III, sweep scale: shared cell validation, a linear duplicate check, a bounded ``--workers``,
the refusals of ``vsmpc run`` in a sweep, ``consistency`` on COBYLA sweeps, COBYLA from a script."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

import vsmpc.scenario
import vsmpc.validation
from vsmpc import dynamics, horizon
from vsmpc.cli import main
from vsmpc.errors import InputError
from vsmpc.horizon import resolve
from vsmpc.scenario import Scenario, paper_scenario
from vsmpc.sweep import RESULTS_FILE, Sweep, Task, parse_seeds, parse_set
from vsmpc.sweep.spec import TIMING_KEYS, _no_duplicates, apply_set


def _one_line(err: str) -> str:
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err.strip()


# ----------------------------------------------------------------------------------------
# Many cells share their validation


def _sweep(base: Scenario, n_values: int, horizons: tuple[int | str, ...]) -> Sweep:
    """2 fields: camera.sigma (2 values) then robots.0.sigma (``n_values`` values), at ``horizons``."""
    sigmas = ",".join(f"{0.05 + 1e-3 * i:.3f}" for i in range(n_values))
    sets = (parse_set("camera.sigma=0.07,0.08", base), parse_set(f"robots.0.sigma={sigmas}", base))
    return Sweep(base, seeds=(0, 1), horizons=horizons, sets=sets)


@pytest.fixture
def counters(monkeypatch: pytest.MonkeyPatch) -> Counter[str]:
    """Calls of the scenario validation, of the sweep's run checks and of the desired paths' table."""
    calls: Counter[str] = Counter()

    def counted(name: str, fn: Any) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            calls[name] += 1
            return fn(*args, **kwargs)

        return wrapper

    monkeypatch.setattr(vsmpc.scenario, "validate", counted("validate", vsmpc.scenario.validate))
    monkeypatch.setattr(vsmpc.validation, "check_cell", counted("check_cell", vsmpc.validation.check_cell))
    monkeypatch.setattr(dynamics, "desired_table", counted("desired_table", dynamics.desired_table))
    monkeypatch.setattr(horizon, "_d_max_numeric", counted("d_max", horizon._d_max_numeric))
    _forget(monkeypatch)
    return calls


def _forget(monkeypatch: pytest.MonkeyPatch) -> None:
    """No verdict of an earlier test reused: the memos of the paths' checks and of the horizon rule."""
    monkeypatch.setattr(vsmpc.validation, "_PATHS", {})
    monkeypatch.setattr(horizon, "_D_MAX", {})
    monkeypatch.setattr(horizon, "_SPAN", {})
    horizon.report.cache_clear()


@pytest.mark.parametrize("n_values", [30, 60])
def test_cells_share_their_validation(n_values: int, counters: Counter[str]) -> None:
    base = paper_scenario()
    horizons = (base.horizon, 3)  # the base's own horizon (parse_set's scenarios reused) and another
    sweep = _sweep(base, n_values, horizons)
    counters.clear()  # only what tasks() costs
    tasks = sweep.tasks()
    cells = len(sweep.cells())
    assert cells == 2 * 2 * n_values and len(tasks) == 2 * cells
    distinct = len({t.scenario for t in tasks})
    assert distinct == cells  # every cell is its own scenario
    # one scenario check per distinct scenario (and per prefix: 2 camera.sigma values per horizon, one
    # horizon change), not cells x fields (+ a with_ per cell) as one cell after another did
    assert counters["validate"] <= distinct + len(horizons) * 2 + len(horizons), counters
    assert counters["validate"] < cells * 2
    assert counters["check_cell"] == distinct  # one per distinct scenario and solver
    # the desired paths and d_max (27), 35 ms a cell before, depend neither on camera.sigma nor on
    # robots.0.sigma: once per horizon
    assert counters["desired_table"] == len(horizons)
    assert counters["d_max"] == len(horizons)


def test_cells_with_the_same_scenario_are_checked_once(counters: Counter[str]) -> None:
    """Two seeds' worth of cells with one scenario (the solver axis: dp and qp) are two (scenario,
    solver) checks, and the controller axis's baselines one more per scenario."""
    base = paper_scenario()
    sets = (parse_set("camera.sigma=0.07,0.08,0.09", base),)
    sweep = Sweep(base, seeds=(0,), horizons=(3,), sets=sets, controllers=("mpc", "round-robin", "greedy"))
    counters.clear()
    tasks = sweep.tasks()
    assert len(tasks) == 3 * 3
    # 3 scenarios x (the MPC's solver + "baseline" shared by round-robin and greedy)
    assert counters["check_cell"] == 3 * 2
    assert counters["desired_table"] == 1 and counters["d_max"] == 1


def _old_tasks(sweep: Sweep) -> list[Task]:
    """The tasks as they were built before: each cell from the base, its sets applied one by one (each
    validated), then its horizon, then the run checks, with nothing remembered from another cell."""
    out: list[Task] = []
    for cell in sweep.cells():
        horizon._D_MAX.clear()
        horizon._SPAN.clear()
        horizon.report.cache_clear()
        s = sweep.scenario
        for name, value in cell.items():
            if name not in ("horizon", "solver", "controller"):
                s = apply_set(s, name, value)
        s = s.with_(horizon=cell["horizon"])
        n = resolve(s)
        controller = cell.get("controller", "mpc")
        vsmpc.validation.check_runnable(
            s, n, sweep.steps or s.steps, cell["solver"] if controller == "mpc" else "baseline"
        )
        out.extend(Task(cell, seed, s, n, cell["solver"], sweep.steps, controller) for seed in sweep.seeds)
    return out


def test_memoised_tasks_equal_the_old_ones(monkeypatch: pytest.MonkeyPatch) -> None:
    _forget(monkeypatch)
    base = paper_scenario()
    assert base.horizon == 22
    sets = (
        parse_set("robots.0.sigma=0.05,0.09", base),
        parse_set("robots.0.trajectory.radius=0.2,0.5", base),  # the paths: d_max and N (27)
        parse_set("tolerance.delta_minus=-0.08,-0.01", base),  # the box (21): d_max and N
    )
    # 22 is the base's horizon, 3 another, auto (eq. (27)) depends on the radius and delta_minus
    sweep = Sweep(base, seeds=(0, 4), horizons=(22, 3, "auto"), solvers=("dp", "qp"), sets=sets)
    new = sweep.tasks()
    old = _old_tasks(sweep)
    assert len(new) == len(old) == 2 * 3 * 2 * 2 * 2 * 2
    for a, b in zip(new, old, strict=True):
        assert a == b
        assert a.scenario == b.scenario and a.scenario.horizon == a.cell["horizon"]
    autos = {t.horizon for t in new if t.cell["horizon"] == "auto"}
    assert len(autos) == 4 and min(autos) == 22  # auto resolved per cell: 4 (radius, delta_minus) pairs
    # built again (the memos cleared after the first), the same tasks
    assert sweep.tasks() == new
    with_baseline = Sweep(base, seeds=(0,), horizons=(3,), sets=sets[:1], controllers=("mpc", "greedy"))
    assert with_baseline.tasks() == _old_tasks(with_baseline)


@pytest.mark.parametrize(
    ("horizons", "steps"),
    [((3, 9000), 10**5), ((3, 10**5), None)],  # qp at N = 9000 needs some 60 GiB; N > MAX_HORIZON
)
def test_a_bad_cell_is_refused_as_before(horizons: tuple[int, ...], steps: int | None) -> None:
    """Shared checks still refuse a cell bad only in its combination (a horizon with a solver), with the
    error one cell after another gave."""
    base = paper_scenario()
    sets = (parse_set("robots.0.sigma=0.05,0.09", base),)
    sweep = Sweep(base, seeds=(0,), horizons=horizons, solvers=("dp", "qp"), sets=sets, steps=steps)
    with pytest.raises(InputError) as new:
        sweep.tasks()
    with pytest.raises(InputError) as old:
        _old_tasks(sweep)
    assert (new.value.field, new.value.value, new.value.problem) == (
        old.value.field,
        old.value.value,
        old.value.problem,
    )
    assert new.value.field in ("simulation.horizon", "simulation.steps")


# ----------------------------------------------------------------------------------------
# The duplicate check


def test_a_duplicate_among_100000_seeds_is_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    assert main(["sweep", "--seeds", "0:100000,99999", "--out", str(out)]) == 2
    err = _one_line(capsys.readouterr().err)
    assert "--seeds" in err and "99999" in err and "given twice" in err
    assert not out.exists()


def test_100000_distinct_seeds_build_a_sweep() -> None:
    seeds = parse_seeds("0:100000")
    sweep = Sweep(paper_scenario(), seeds=seeds, horizons=(3,))
    assert len(sweep.seeds) == 100_000
    tasks = sweep.tasks()
    assert len(tasks) == 100_000 and tasks[-1].seed == 99_999
    with pytest.raises(InputError, match="given twice"):
        Sweep(paper_scenario(), seeds=(*seeds, 123))  # the dataclass checks its seeds itself


@pytest.mark.parametrize(
    ("values", "twice"),
    [
        ("1,1.0", 1.0),  # equal as Python compares them (the docstring): 1 == 1.0
        ("true,1", 1),  # true == 1
        ("0.05,0.050", 0.05),
        ('"a",a', "a"),  # a TOML string and the bare text are the same string
        ("[1],[1]", [1]),  # unhashable (a TOML array): still found
        ("{x=1},{x = 1}", {"x": 1}),  # a TOML table
    ],
)
def test_duplicate_values_are_refused_as_python_compares_them(values: str, twice: Any) -> None:
    with pytest.raises(InputError) as info:
        parse_set(f"robots.0.sigma={values}", paper_scenario())
    assert info.value.field == "--set robots.0.sigma" and info.value.problem == "value given twice"
    assert info.value.value == twice


def test_distinct_values_of_mixed_kinds_pass() -> None:
    _no_duplicates("--set x", [{"x": 1}, 1, [1], {"x": 2}, "1", [2], 2.5, False])  # no error
    with pytest.raises(InputError, match="given twice"):
        _no_duplicates("--set x", [{"x": 1}, 1, [1], {"x": 2}, "1", [1]])
    with pytest.raises(InputError, match="given twice"):
        _no_duplicates("--set x", [0, [1], False])  # False == 0, after an unhashable value


class _Value:
    """A hashable value counting its comparisons."""

    compared = 0

    def __init__(self, v: int) -> None:
        self.v = v

    def __hash__(self) -> int:
        return hash(self.v)

    def __eq__(self, other: object) -> bool:
        _Value.compared += 1
        return isinstance(other, _Value) and other.v == self.v


def test_the_duplicate_check_is_linear() -> None:
    """A set, not a list: n distinct values cost no comparisons (a list: n (n - 1) / 2 of them)."""
    n = 20_000
    _Value.compared = 0
    _no_duplicates("--seeds", [_Value(i) for i in range(n)])
    assert _Value.compared < n // 100
    with pytest.raises(InputError):
        _no_duplicates("--seeds", [_Value(i) for i in range(n)] + [_Value(7)])


def test_a_field_given_twice_is_refused_naming_it() -> None:
    base = paper_scenario()
    a, b = parse_set("camera.sigma=0.07", base), parse_set("camera.sigma=0.08", base)
    with pytest.raises(InputError, match="field given twice") as info:
        Sweep(base, seeds=(0,), sets=(a, b))
    assert info.value.value == "camera.sigma"


# ----------------------------------------------------------------------------------------
# --workers


class _Started(Exception):
    """Raised by a fake run_sweep: the command got past its checks."""


@pytest.fixture
def machine(monkeypatch: pytest.MonkeyPatch) -> Any:
    """Set the cores and the available memory [bytes, None: unknown] the bound sees; no sweep runs."""
    import vsmpc.sweep

    def fake_run_sweep(*args: Any, **kwargs: Any) -> Any:
        raise _Started(kwargs.get("workers"))

    monkeypatch.setattr(vsmpc.sweep, "run_sweep", fake_run_sweep)

    def set_machine(cores: int | None, memory: int | None) -> None:
        monkeypatch.setattr(vsmpc.validation.os, "cpu_count", lambda: cores)
        monkeypatch.setattr(vsmpc.validation, "available_memory", lambda: memory)

    return set_machine


def _sweep_workers(tmp_path: Path, workers: str) -> list[str]:
    return ["sweep", "--seeds", "0:2", "--horizon", "3", "--workers", workers, "--out", str(tmp_path / "s")]


@pytest.mark.parametrize(
    ("cores", "memory", "limit", "why"),
    [
        (2, 64 * 2**30, 8, "cores"),  # 4 per core
        (2, None, 8, "cores"),  # memory unknown: the cores alone
        (16, 3 * vsmpc.validation.WORKER_MEMORY + 1, 3, "memory"),  # the memory holds 3
        (16, 10 * 2**20, 1, "memory"),  # less than one worker's: still 1
        (None, None, 4, "cores"),  # os.cpu_count() unknown: 1 core
    ],
)
def test_workers_are_bounded_by_the_machine(
    cores: int | None,
    memory: int | None,
    limit: int,
    why: str,
    machine: Any,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    machine(cores, memory)
    assert vsmpc.validation.max_workers()[0] == limit
    assert main(_sweep_workers(tmp_path, str(limit + 1))) == 2
    err = _one_line(capsys.readouterr().err)
    assert err.startswith("vsmpc: error: --workers:") and f"must be <= {limit}" in err and why in err
    assert f"(got {limit + 1})" in err
    assert not (tmp_path / "s").exists()
    with pytest.raises(_Started) as started:  # the limit itself is accepted
        main(_sweep_workers(tmp_path, str(limit)))
    assert started.value.args == (limit,)


@pytest.mark.parametrize("workers", ["0", "-1", "-100"])
def test_workers_below_one_are_refused(
    workers: str, machine: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    machine(2, None)
    assert main(_sweep_workers(tmp_path, workers)) == 2
    err = _one_line(capsys.readouterr().err)
    assert "--workers" in err and "must be >= 1" in err and f"(got {workers})" in err


def test_check_workers_in_the_library(machine: Any) -> None:
    machine(2, None)
    assert vsmpc.validation.check_workers(None) is None and vsmpc.validation.check_workers(8) == 8
    for bad in (9, 0, True, 2.0, "2"):
        with pytest.raises(InputError, match="--workers"):
            vsmpc.validation.check_workers(bad)


def test_run_sweep_checks_its_workers(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from vsmpc.sweep import run_sweep

    monkeypatch.setattr(vsmpc.validation.os, "cpu_count", lambda: 1)
    monkeypatch.setattr(vsmpc.validation, "available_memory", lambda: None)
    with pytest.raises(InputError, match=r"must be <= 4"):
        run_sweep(Sweep(paper_scenario(), seeds=(0,), horizons=(3,), steps=2), tmp_path / "s", workers=5)
    assert not (tmp_path / "s").exists()


# ----------------------------------------------------------------------------------------
# A sweep refuses what `vsmpc run` refuses


@pytest.mark.parametrize(
    ("option", "value"),
    [("--selection", "lookahead"), ("--search", "on"), ("--search", "off")],
)
@pytest.mark.parametrize("controller", ["round-robin", "greedy"])
def test_sweep_refuses_mpc_options_with_a_baseline_as_run_does(
    option: str, value: str, controller: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    assert main(["sweep", "--seeds", "0", "--controller", controller, option, value, "--out", str(out)]) == 2
    swept = _one_line(capsys.readouterr().err)
    assert main(["run", "--controller", controller, option, value, "--out", str(tmp_path / "run")]) == 2
    ran = _one_line(capsys.readouterr().err)
    key = f"{option}: applies to the MPC controller, not to --controller {controller}"
    assert key in swept and key in ran and f"(got '{value}')" in swept
    assert swept == ran
    assert not out.exists() and not (tmp_path / "run").exists()


@pytest.mark.parametrize("field", ["controller.selection=lookahead,greedy", "controller.search=true"])
def test_sweep_refuses_controller_fields_with_a_baseline(
    field: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    assert main(["sweep", "--seeds", "0", "--controller", "round-robin", "--set", field, "--out", str(out)]) == 2
    err = _one_line(capsys.readouterr().err)
    name = field.partition("=")[0]
    assert f"--set {name}:" in err and "applies to the MPC controller, not to --controller round-robin" in err
    assert not out.exists()


def test_sweep_refuses_mpc_options_when_a_baseline_is_among_the_controllers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    args = ["sweep", "--seeds", "0", "--controller", "mpc,greedy", "--selection", "lookahead", "--out", str(out)]
    assert main(args) == 2
    assert "not to --controller greedy" in _one_line(capsys.readouterr().err)


def test_mpc_options_with_the_mpc_alone_are_accepted() -> None:
    from vsmpc.cli import build_parser
    from vsmpc.cli.sweep import build_sweep

    parser = build_parser()
    args = ["sweep", "--seeds", "0", "--selection", "lookahead,greedy", "--search", "on", "--out", "x"]
    sweep = build_sweep(parser.parse_args(args))
    assert dict(sweep.sets) == {"controller.selection": ("lookahead", "greedy"), "controller.search": (True,)}


# ----------------------------------------------------------------------------------------
# consistency on a COBYLA sweep


@pytest.mark.slow  # a sweep's worker pool and two COBYLA watchdog children: 8-15 s on a loaded 2-core machine
def test_consistency_on_cobyla_warns_on_the_cap_and_reruns_exactly_without_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from vsmpc.results import metrics
    from vsmpc.sweep import engines

    folder = tmp_path / "sweep"
    sweep_args = ["sweep", "--seeds", "0,5", "--solver", "cobyla", "--horizon", "1", "--steps", "6"]
    cap = ["--set", "solver.cobyla_max_time=0.04,0", "--workers", "1", "--quiet", "--out", str(folder)]
    assert main([*sweep_args, *cap]) == 0
    capsys.readouterr()
    rows = [json.loads(line) for line in (folder / RESULTS_FILE).read_text().splitlines()]
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)

    reruns: dict[tuple[str, int], dict[str, Any]] = {}
    real_run_log = engines.run_log

    def recording_run_log(task: Task) -> Any:
        log = real_run_log(task)
        reruns[(json.dumps(task.cell, sort_keys=True), task.seed)] = metrics(log)
        return log

    monkeypatch.setattr(engines, "run_log", recording_run_log)
    assert main(["consistency", "--quiet", str(folder)]) == 0
    err = _one_line(capsys.readouterr().err)
    assert err.startswith("warning: 1 cell solved by COBYLA with its wall-clock cap")
    assert "solver.cobyla_max_time=0" in err
    assert len(reruns) == 4
    exact = [r for r in rows if r["cell"]["solver.cobyla_max_time"] == 0]
    assert len(exact) == 2
    for row in exact:  # the cap off: the re-run is the recorded run
        rerun = reruns[(json.dumps(row["cell"], sort_keys=True), row["seed"])]
        again = json.loads(json.dumps({k: v for k, v in rerun.items() if k not in TIMING_KEYS}))
        assert again == row["metrics"]
        assert row["metrics"]["steps_solved_by"]["cobyla"] > 0


def test_consistency_counts_only_mpc_cobyla_cells_with_the_cap() -> None:
    from vsmpc.cli.consistency import _wall_clock_cells

    base = paper_scenario()
    off = base.with_(solver=base.solver.__class__(cobyla_max_time=0.0))

    def group(s: Scenario, solver: str, controller: str = "mpc") -> list[Task]:
        return [Task({}, 0, s, 3, solver, 2, controller)]

    groups = [
        group(base, "cobyla"),
        group(off, "cobyla"),
        group(base, "dp"),
        group(base, "cobyla", "greedy"),
        group(base, "cobyla"),
        [],
    ]
    assert _wall_clock_cells(groups) == 2


# ----------------------------------------------------------------------------------------
# COBYLA from a script without a main guard, or from stdin

SCRIPT = """\
import vsmpc
from vsmpc.backends.cobyla import CobylaBackend
from vsmpc.problem import MPCProblem

s = vsmpc.paper_scenario()
backend = CobylaBackend(MPCProblem(s, 1))  # its watchdog child starts here, at top level
assert backend._child is not None and backend._child.proc is not None
log = vsmpc.simulate(s, horizon=1, solver="cobyla", seed=0, steps=3)
print("done", log.solver, log.arrays["camera"].shape[0] if "camera" in log.arrays else "")
"""


def _run_script(text: str, how: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    """``text`` run as a script file, or fed to ``python -`` on stdin."""
    script = tmp_path / "top_level.py"
    script.write_text(text, encoding="utf-8")
    if how == "file":
        return subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=180)
    with script.open(encoding="utf-8") as f:
        return subprocess.run([sys.executable, "-"], stdin=f, cwd=tmp_path, capture_output=True, text=True, timeout=180)


@pytest.mark.slow  # (subprocesses, 2 × 2 s: make test-slow, in CI)
@pytest.mark.parametrize("how", ["file", "stdin"])
def test_a_script_without_a_main_guard_runs_cobyla(how: str, tmp_path: Path) -> None:
    proc = _run_script(textwrap.dedent(SCRIPT), how, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "Error" not in proc.stderr, proc.stderr
    assert proc.stdout.count("done cobyla") == 1, proc.stdout  # the top level ran once, not in the child


SWEEP_SCRIPT = """\
import vsmpc
from vsmpc.sweep import Sweep, run_sweep

out = run_sweep(Sweep(vsmpc.paper_scenario(), seeds=(0, 1), horizons=(1,), steps=3), "sweep", workers=2)
print("done", len(out.rows), sorted(r["status"] for r in out.rows))
"""


@pytest.mark.slow
@pytest.mark.parametrize("how", ["file", "stdin"])
def test_a_script_without_a_main_guard_runs_a_local_sweep(how: str, tmp_path: Path) -> None:
    """The workers do not run the script again (vsmpc.workers.main_not_imported): before, each worker
    started the sweep again and failed (174 lines of tracebacks)."""
    proc = _run_script(SWEEP_SCRIPT, how, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout.count("done 2 ['ok', 'ok']") == 1, proc.stdout
