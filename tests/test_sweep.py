"""`vsmpc sweep`: engines agree bit for bit, resume after a kill, error rows, Wilson intervals, input errors."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

import pytest

from vsmpc.cli import main
from vsmpc.errors import InputError
from vsmpc.scenario import paper_scenario
from vsmpc.stats import TIMING_COLUMNS, wilson
from vsmpc.sweep import (
    RESULTS_FILE,
    Sweep,
    Task,
    load_rows,
    parse_seeds,
    parse_set,
    run_metrics,
    run_row,
    run_sweep,
)

STEPS = 40


def small_sweep(seeds: str = "0:3", steps: int = STEPS) -> Sweep:
    return Sweep(paper_scenario(), seeds=parse_seeds(seeds), horizons=(1, 5), steps=steps)


def compared(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without their wall-clock part, in a fixed order (engines finish runs in any order)."""
    out = [{k: v for k, v in r.items() if k != "timing"} for r in rows]
    return sorted(out, key=lambda r: (json.dumps(r["cell"]), r["seed"]))


def file_rows(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (folder / RESULTS_FILE).read_bytes().splitlines()]


def untimed(table: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in table]


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The uninterrupted sweep on one local worker."""
    out = tmp_path_factory.mktemp("ref") / "sweep"
    outcome = run_sweep(small_sweep(), out, workers=1)
    return {"rows": compared(outcome.rows), "table": untimed(outcome.table), "out": out}


# ----------------------------------------------------------------------------------------
# Injected run functions (module level: the worker processes import them by name)


def flaky_run(task: Task) -> dict[str, Any]:
    if task.seed == 1 and task.horizon == 5:
        raise RuntimeError("injected failure for seed 1")
    return run_metrics(task)


def crashing_run(task: Task) -> dict[str, Any]:
    if task.seed == 2:
        os._exit(3)  # a worker process that dies (segfault, OOM kill)
    return run_metrics(task)


def quick_run(task: Task) -> dict[str, Any]:
    """A run that costs nothing (the pool's bookkeeping under test), dying on seed 13."""
    if task.seed == 13:
        os._exit(3)
    return {"seed_twice": 2 * task.seed, "pid": os.getpid()}


def preloaded_run(task: Task) -> dict[str, Any]:
    """What a worker had loaded before its first run."""
    import vsmpc.engine

    return {"kernels": "vsmpc.engine.kernels" in sys.modules, "engine_file": vsmpc.engine.__file__}


def hanging_run(task: Task) -> dict[str, Any]:
    if task.seed == 0 and task.horizon == 5:
        time.sleep(120)  # as NLopt's COBYLA stuck inside one call
    return run_metrics(task)


# ----------------------------------------------------------------------------------------
# Engines


def test_a_worker_reusing_its_closed_loop_gives_the_runs_of_simulate() -> None:
    """run_metrics keeps a cell's closed loop and resets it per seed: the rows are simulate()'s."""
    from vsmpc.results import metrics
    from vsmpc.simulation import simulate

    s = paper_scenario()
    for seed in (4, 0, 4, 1):  # out of order and repeated: reset() must forget the previous run
        for controller in ("mpc", "round-robin"):
            task = Task({"horizon": 22}, seed, s, 22, "dp", 60, controller)
            ours, ref = run_metrics(task), metrics(simulate(s, horizon=22, seed=seed, steps=60, controller=controller))
            untimed = {k: v for k, v in ref.items() if k not in ("wall_time",) and not k.startswith("solve_time")}
            assert {k: ours[k] for k in untimed} == untimed


def test_two_workers_equal_one_worker(reference: dict[str, Any], tmp_path: Path) -> None:
    outcome = run_sweep(small_sweep(), tmp_path / "w2", workers=2)
    assert outcome.ran == 6
    assert compared(outcome.rows) == reference["rows"]
    assert compared(file_rows(tmp_path / "w2")) == reference["rows"]
    assert untimed(outcome.table) == reference["table"]
    # the rows carry the metrics, without wall-clock entries
    m = outcome.rows[0]["metrics"]
    assert "wall_time" not in m and "solve_time_median" not in m
    assert {"success", "strict", "tracking_error_nominal", "visits"} <= set(m)


def test_dask_local_cluster_equals_local_pool(reference: dict[str, Any], tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1", dashboard_address=None, silence_logs=40
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        outcome = run_sweep(small_sweep(), tmp_path / "dask", scheduler=address)
    assert outcome.ran == 6
    assert compared(outcome.rows) == reference["rows"]
    assert untimed(outcome.table) == reference["table"]
    workers = {r["timing"]["worker"] for r in outcome.rows}
    assert all(not w.endswith(f":{os.getpid()}") for w in workers)  # ran in the cluster's process


def test_rows_equal_direct_calls(reference: dict[str, Any]) -> None:
    """The engines add nothing: each row is what run_row gives in this process."""
    direct = [run_row(t) for t in small_sweep().tasks()]
    assert compared(direct) == reference["rows"]


# ----------------------------------------------------------------------------------------
# Resume


def test_resume_after_truncated_line(reference: dict[str, Any], tmp_path: Path) -> None:
    out = tmp_path / "cut"
    run_sweep(small_sweep(), out, workers=1)
    path = out / RESULTS_FILE
    lines = path.read_bytes().splitlines(keepends=True)
    assert len(lines) == 6
    # a kill after two rows, in the middle of writing the third
    path.write_bytes(b"".join(lines[:2]) + lines[2][: len(lines[2]) // 2])
    outcome = run_sweep(small_sweep(), out, workers=2)
    assert outcome.skipped == 2 and outcome.ran == 4
    rows = file_rows(out)  # every line parses: the partial one was discarded
    assert len(rows) == 6
    assert len({(json.dumps(r["cell"]), r["seed"]) for r in rows}) == 6
    assert compared(rows) == reference["rows"]
    assert untimed(outcome.table) == reference["table"]
    # once complete, running again runs nothing and writes no row
    again = run_sweep(small_sweep(), out, workers=1)
    assert again.ran == 0 and len(file_rows(out)) == 6


def test_resume_after_kill_9(tmp_path: Path) -> None:
    """A real `vsmpc sweep` killed with SIGKILL (with its workers), then resumed by the same command."""
    out = tmp_path / "killed"
    args = [
        "sweep",
        "--seeds",
        "0:40",
        "--horizon",
        "22",
        "--steps",
        "120",
        "--workers",
        "1",
        "--quiet",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "vsmpc", *args],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    path = out / RESULTS_FILE
    deadline = time.monotonic() + 30
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if path.exists() and path.read_bytes().count(b"\n") >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=10)
    n_before = path.read_bytes().count(b"\n")
    assert 3 <= n_before < 40
    with open(path, "ab") as f:  # as if the kill had come in the middle of a write
        f.write(b'{"cell":{"horizon":22,"solver":"qp"},"seed":3')
    assert main(args) == 0
    rows = file_rows(out)
    assert len(rows) == 40 and sorted(r["seed"] for r in rows) == list(range(40))
    sweep = Sweep(paper_scenario(), seeds=parse_seeds("0:40"), horizons=(22,), steps=120)
    expected = [run_row(t) for t in sweep.tasks() if t.seed in (0, 5, 39)]
    assert [r for r in compared(rows) if r["seed"] in (0, 5, 39)] == compared(expected)


def test_a_dying_worker_is_replaced_and_its_run_is_an_error_row(reference: dict[str, Any], tmp_path: Path) -> None:
    out = tmp_path / "crash"
    outcome = run_sweep(small_sweep(), out, workers=2, run=crashing_run)
    assert outcome.ran == 6
    errors = [r for r in outcome.rows if r["status"] == "error"]
    assert [r["seed"] for r in errors] == [2, 2]  # both cells, each tried twice
    assert all(
        r["error"].startswith("WorkerDied: the worker process died running this run (exit code 3), 2 times")
        for r in errors
    )
    good = [r for r in reference["rows"] if r["seed"] != 2]
    assert compared([r for r in outcome.rows if r["status"] == "ok"]) == good
    assert run_sweep(small_sweep(), out, workers=1, retry_errors=True).ran == 2
    assert compared(file_rows(out)) == reference["rows"]


def test_batches_lose_no_run_and_a_death_in_one_costs_only_its_run(tmp_path: Path) -> None:
    from vsmpc.sweep.engines import MAX_BATCH, LocalPool, batch_size

    assert batch_size(1000, 2) == MAX_BATCH and batch_size(40, 1) == 5 and batch_size(3, 2) == 1
    sweep = Sweep(paper_scenario(), seeds=parse_seeds("0:40"), horizons=(1,), steps=5)
    rows = list(LocalPool(workers=1).rows(partial(run_row, run=quick_run), list(sweep.tasks())))
    assert sorted(r["seed"] for r in rows) == list(range(40))  # each run once, batches of 5
    by_seed = {r["seed"]: r for r in rows}
    assert by_seed[13]["status"] == "error" and "WorkerDied" in by_seed[13]["error"]
    assert all(by_seed[s]["metrics"]["seed_twice"] == 2 * s for s in range(40) if s != 13)
    # seeds 14 and 15 (sent in 13's batch) ran on the replacement worker
    assert by_seed[14]["metrics"]["pid"] != by_seed[12]["metrics"]["pid"]


@pytest.mark.skipif(sys.platform == "win32", reason="no fork server on Windows: workers are spawned there")
def test_workers_start_with_the_compiled_loop_loaded() -> None:
    import vsmpc.engine
    from vsmpc.sweep.engines import LocalPool

    sweep = Sweep(paper_scenario(), seeds=parse_seeds("0:2"), horizons=(1,), steps=5)
    rows = list(LocalPool(workers=2).rows(partial(run_row, run=preloaded_run), list(sweep.tasks())))
    assert [r["metrics"] for r in rows] == [{"kernels": True, "engine_file": vsmpc.engine.__file__}] * 2


@pytest.mark.slow  # (12 s and 9 s here: make test-slow, in CI)
def test_a_run_over_the_time_limit_is_an_error_row(reference: dict[str, Any], tmp_path: Path) -> None:
    out = tmp_path / "slow"
    start = time.monotonic()
    # the limit leaves room for a fresh worker's start (imports and compiled-code cache: 1.3-1.5 s on a
    # busy 2-core machine, where 1.5 s timed out every run) and stays far below the 120 s hang
    outcome = run_sweep(small_sweep(), out, workers=2, run=hanging_run, timeout=8.0)
    assert time.monotonic() - start < 60
    errors = [r for r in outcome.rows if r["status"] == "error"]
    assert len(errors) == 1 and errors[0]["seed"] == 0 and errors[0]["horizon"] == 5
    assert errors[0]["error"].startswith("TimeoutError: the run took more than 8 s (--timeout)")
    assert compared([r for r in outcome.rows if r["status"] == "ok"]) == [
        r for r in reference["rows"] if not (r["seed"] == 0 and r["horizon"] == 5)
    ]


def test_corrupt_middle_line_is_refused(reference: dict[str, Any], tmp_path: Path) -> None:
    out = tmp_path / "bad"
    run_sweep(small_sweep(), out, workers=1)
    path = out / RESULTS_FILE
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(lines[0] + b"garbage\n" + b"".join(lines[1:]))
    with pytest.raises(InputError, match="line 2"):
        load_rows(out)


# ----------------------------------------------------------------------------------------
# Error rows


def test_a_run_that_raises_is_an_error_row(reference: dict[str, Any], tmp_path: Path) -> None:
    out = tmp_path / "flaky"
    outcome = run_sweep(small_sweep(), out, workers=2, run=flaky_run)
    assert outcome.ran == 6
    errors = [r for r in outcome.rows if r["status"] == "error"]
    assert len(errors) == 1
    err = errors[0]
    assert err["seed"] == 1 and err["cell"] == {"horizon": 5, "solver": "dp"}
    assert err["error"] == "RuntimeError: injected failure for seed 1"
    assert "flaky_run" in err["where"]
    assert "metrics" not in err
    good = [r for r in reference["rows"] if not (r["seed"] == 1 and r["horizon"] == 5)]
    assert compared([r for r in outcome.rows if r["status"] == "ok"]) == good
    cell = next(c for c in outcome.table if c["horizon"] == 5)
    assert (cell["runs"], cell["errors"], cell["ok"]) == (3, 1, 2)
    assert "errors" in (out / "summary.csv").read_text().splitlines()[0].split(",")
    # error rows are done: resuming does not run them again ...
    assert run_sweep(small_sweep(), out, workers=1).ran == 0
    # ... unless asked to
    retried = run_sweep(small_sweep(), out, workers=1, retry_errors=True)
    assert retried.ran == 1
    assert compared(file_rows(out)) == reference["rows"]


# ----------------------------------------------------------------------------------------
# Wilson interval


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [
        # Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (score interval without continuity correction)
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
        # by hand: centre (p + z²/2n)/(1 + z²/n), half-width z√(p(1−p)/n + z²/4n²)/(1 + z²/n), z = 1.95996
        (0, 10, 0.0, 0.2775),
        (5, 10, 0.2366, 0.7634),
        (10, 10, 0.7225, 1.0),
    ],
)
def test_wilson_known_values(k: int, n: int, lo: float, hi: float) -> None:
    got = wilson(k, n)
    assert got[0] == pytest.approx(lo, abs=5e-5)
    assert got[1] == pytest.approx(hi, abs=5e-5)


def test_wilson_edges() -> None:
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    lo, hi = wilson(3, 7)
    assert 0 < lo < 3 / 7 < hi < 1
    assert all(math.isnan(v) for v in wilson(0, 0))
    with pytest.raises(ValueError):
        wilson(11, 10)


# ----------------------------------------------------------------------------------------
# Command line: --set and other input errors, refusing to resume with other settings


def test_parse_seeds() -> None:
    assert parse_seeds("0:3") == (0, 1, 2)
    assert parse_seeds("7") == (7,)
    assert parse_seeds("0:2,10,20:22") == (0, 1, 10, 20, 21)


def test_parse_set_values() -> None:
    s = paper_scenario()
    assert parse_set("robots.0.sigma=0.05,0.09", s) == ("robots.0.sigma", (0.05, 0.09))
    assert parse_set("sensor.fov_max.0=0.1", s) == ("sensor.fov_max.0", (0.1,))
    assert parse_set("robots.1.trajectory.direction=ccw,cw", s)[1] == ("ccw", "cw")


@pytest.mark.parametrize(
    ("option", "needle"),
    [
        ("robots.0.sigma=-0.05", "--set robots.0.sigma: rejected: robots[0].sigma: must be > 0"),
        ("robots.0.sigma=abc", "--set robots.0.sigma: rejected: robots[0].sigma: expected a number"),
        ("robots.2.sigma=0.05", "--set robots.2.sigma: index out of range: robots has 2 entries"),
        ("robots.0.sgma=0.05", "--set robots.0.sgma: unknown field in robots.0"),
        ("camera.sigma", "--set: expected FIELD=V1,V2"),
        ("camera.sigma=", "--set camera.sigma: expected a comma-separated list"),
        ("camera.sigma=0.05,0.05", "--set camera.sigma: value given twice"),
        ("camera=1", "--set camera: not a single value"),
        ("simulation.horizon=5", "use --horizon"),
        ("robots.x.sigma=1", "--set robots.x.sigma: robots is a list: expected an index"),
    ],
)
def test_set_errors_name_the_field(
    option: str, needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "never"
    rc = main(["sweep", "--seeds", "0:2", "--set", option, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("vsmpc: error: ") and err.count("\n") == 1
    assert needle in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--seeds", "5:1"], "--seeds: empty range"),
        (["--seeds", "a"], "--seeds: expected an integer"),
        (["--seeds", "0:3,2"], "--seeds: value given twice"),
        (["--seeds", "0:2", "--horizon", "0"], "--horizon: must be >= 1"),
        (["--seeds", "0:2", "--solver", "qp,simplex"], "--solver: unknown solver"),
        (["--seeds", "0:2", "--workers", "0"], "--workers: must be >= 1"),
        (["--seeds", "0:2", "--steps", "0"], "--steps: must be >= 1"),
    ],
)
def test_other_input_errors(args: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "never"
    assert main(["sweep", *args, "--out", str(out)]) == 2
    assert needle in capsys.readouterr().err
    assert not out.exists()


def test_cli_sweep_resume_and_refuse_other_settings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    base = [
        "sweep",
        "--seeds",
        "0:2",
        "--horizon",
        "1,5",
        "--set",
        "robots.0.sigma=0.05,0.09",
        "--steps",
        "30",
        "--out",
        str(out),
    ]
    assert main([*base, "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "success [95% CI]" in printed and "robots.0.sigma" in printed
    for name in ("sweep.json", "results.jsonl", "summary.csv", "rates.png"):
        assert (out / name).stat().st_size > 0
    assert (out / "rates.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = (out / "summary.csv").read_text().splitlines()[0].split(",")
    for col in (
        "horizon",
        "solver",
        "robots.0.sigma",
        "runs",
        "success_rate",
        "success_lo",
        "success_hi",
        "strict_rate",
        "strict_lo",
        "strict_hi",
        "held",
        "held_rate",
        "held_lo",
        "held_hi",
        "held_runs",
        "track_median_m",
        "track_p95_m",
        "track_max_m",
        "visits_robot1",
        "corrections_landmark",
        "solve_median_us",
        "solve_p99_us",
        "errors",
        "camera_path_median_m",
    ):
        assert col in header
    assert len((out / "summary.csv").read_text().splitlines()) == 1 + 4
    assert "held [95% CI]" in printed
    before = (out / RESULTS_FILE).read_bytes()
    # the engine is not a setting: the same sweep on two workers resumes (nothing left to run)
    assert main([*base, "--workers", "2"]) == 0
    assert "0 runs now, 8 already done" in capsys.readouterr().out
    assert (out / RESULTS_FILE).read_bytes() == before
    # different settings are refused, and nothing is written
    for changed in (
        ["--seeds", "1:3"],
        ["--horizon", "1,5,10"],
        ["--steps", "31"],
        ["--set", "camera.sigma=0.05"],
        ["--solver", "cobyla"],
    ):
        args = [*base, *changed]
        assert main(args) == 2
        err = capsys.readouterr().err
        assert "holds a sweep with different settings" in err and "--out" in err
        assert (out / RESULTS_FILE).read_bytes() == before


def test_a_sweep_is_extended_with_more_seeds_without_recomputing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """More seeds in the same command: only the new seeds run, and the rows equal a fresh sweep's."""
    base = ["sweep", "--horizon", "5", "--steps", "30", "--workers", "1", "--quiet"]
    out, fresh = tmp_path / "grow", tmp_path / "fresh"
    assert main([*base, "--seeds", "0:2", "--out", str(out)]) == 0
    first = (out / RESULTS_FILE).read_bytes()
    assert main([*base, "--seeds", "0:4", "--out", str(out)]) == 0
    assert (out / RESULTS_FILE).read_bytes().startswith(first)  # the old rows are kept as they were
    assert main([*base, "--seeds", "0:4", "--out", str(fresh)]) == 0
    assert compared(file_rows(out)) == compared(file_rows(fresh))
    assert json.loads((out / "sweep.json").read_text())["settings"]["seeds"] == [0, 1, 2, 3]


def test_not_a_sweep_folder_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "other.txt").write_text("x")
    assert main(["sweep", "--seeds", "0:1", "--steps", "5", "--out", str(tmp_path)]) == 2
    assert "not a sweep folder" in capsys.readouterr().err


def test_summary_parquet_when_pyarrow_is_installed(reference: dict[str, Any], tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    from vsmpc.stats import write_parquet
    from vsmpc.sweep import summary_table

    table = summary_table(small_sweep(), load_rows(reference["out"], repair=False))
    table[0]["horizon"] = "auto"  # a parameter column mixing 'auto' and integers is stored as text
    assert write_parquet(table, tmp_path / "s.parquet")
    got = pq.read_table(tmp_path / "s.parquet")
    assert got.num_rows == 2 and got.column("horizon").to_pylist() == ["auto", "5"]
    assert got.column("success_rate").to_pylist() == [r["success_rate"] for r in table]


def test_rows_of_an_earlier_vsmpc_without_held_still_summarise(reference: dict[str, Any], tmp_path: Path) -> None:
    """A sweep resumed over rows written before ``held`` existed: those rows are left out of held's
    count (not taken as False), the other columns count them all."""
    import csv
    import shutil

    from vsmpc.stats import format_table
    from vsmpc.sweep import summary_table, write_summary
    from vsmpc.sweep.store import check_row

    out = tmp_path / "old"
    out.mkdir()
    shutil.copy(reference["out"] / "sweep.json", out / "sweep.json")
    rows = file_rows(reference["out"])
    assert all(isinstance(r["metrics"]["held"], bool) and len(r["metrics"]["held_ratio"]) == 3 for r in rows)
    for r in rows:
        if r["seed"] != 2:  # seeds 0 and 1 written by an earlier vsmpc
            del r["metrics"]["held"], r["metrics"]["held_ratio"]
    (out / RESULTS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    sweep = small_sweep()
    table = write_summary(sweep, out, load_rows(out))
    full = summary_table(sweep, file_rows(reference["out"]))
    for row, ref in zip(table, full, strict=True):
        assert row["ok"] == 3 and row["held_runs"] == 1
        assert (row["success"], row["strict"]) == (ref["success"], ref["strict"])  # all rows count there
        seed2 = next(r for r in rows if r["seed"] == 2 and r["cell"]["horizon"] == row["horizon"])
        assert row["held"] == int(seed2["metrics"]["held"]) and row["held_rate"] == row["held"]
    with (out / "summary.csv").open() as f:
        assert [r["held_runs"] for r in csv.DictReader(f)] == ["1", "1"]
    assert " of 1" in format_table(table, ["horizon"], 3)
    assert (out / "rates.png").read_bytes()[:4] == b"\x89PNG"
    # no row with held: an empty rate, "-" in the printed table, and the figure is still drawn
    for r in rows:
        r["metrics"].pop("held", None)
    (out / RESULTS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    table = write_summary(sweep, out, load_rows(out))
    assert all(r["held_runs"] == 0 and math.isnan(r["held_rate"]) for r in table)
    with (out / "summary.csv").open() as f:
        assert {r["held_rate"] for r in csv.DictReader(f)} == {""}
    assert format_table(table, ["horizon"], 3).splitlines()[1].split().count("-") == 1
    bad = {**rows[0], "metrics": {**rows[0]["metrics"], "held": None}}
    with pytest.raises(ValueError, match="held"):
        check_row(bad)


def test_controller_axis(tmp_path, capsys):
    out = tmp_path / "ctl"
    argv = [
        "sweep",
        "--seeds",
        "0:2",
        "--controller",
        "mpc,greedy",
        "--steps",
        "30",
        "--workers",
        "1",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(argv) == 0
    rows = load_rows(out)
    assert sorted({r["cell"]["controller"] for r in rows}) == ["greedy", "mpc"]
    assert all(r["status"] == "ok" for r in rows)
    assert "controller" in (out / "summary.csv").read_text().splitlines()[0]
    assert main([*argv[:4], "mpc,spiral", *argv[5:]]) == 2
    assert "--controller: unknown controller" in capsys.readouterr().err


def test_the_command_starts_the_fork_server_first_for_a_local_sweep_only(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import vsmpc.workers
    from vsmpc import launch

    started: list[bool] = []
    monkeypatch.setattr(vsmpc.workers, "start_worker_server", lambda fleet=False: started.append(fleet))
    assert launch.main(["scenarios"]) == 0 and started == []
    assert launch.main(["sweep", "--help"]) == 0 and started == []
    args = ["sweep", "--seeds", "0:1", "--horizon", "1", "--steps", "5", "--workers", "1", "--quiet"]
    assert launch.main([*args, "--out", str(tmp_path / "s")]) == 0 and started == [False]  # not a fleet's


def test_a_fleet_sweep_s_fork_server_preloads_the_fleet_loop(tmp_path: Path) -> None:
    """The scenario argument names a fleet (a packaged one or a file with [[cameras]]): its server preloads the
    compiled fleet loop; anything else (a one-camera scenario, an option, a missing file) does not."""
    import vsmpc
    from vsmpc.workers import names_a_fleet

    own = tmp_path / "mine.toml"
    own.write_text((Path(vsmpc.__file__).parent / "scenarios" / "fleets" / "corridor.toml").read_text("utf-8"))
    for source in ("fleet", "two-uavs", "corridor", str(own)):
        assert names_a_fleet(source), source
    for source in ("paper", "crowd", "--seeds", str(tmp_path / "missing.toml"), str(tmp_path)):
        assert not names_a_fleet(source), source
