"""`vsmpc sweep` on a fleet (vsmpc.fleet.sweep): rows are FleetLoop's runs, resume, paired stats, refusals."""

from __future__ import annotations

import dataclasses
import json
import statistics
from pathlib import Path
from typing import Any

import pytest

from vsmpc import paired
from vsmpc.cli import main
from vsmpc.errors import InputError
from vsmpc.fleet.file import load
from vsmpc.fleet.log import fleet_metrics
from vsmpc.fleet.loop import FleetLoop, fleet_horizon
from vsmpc.fleet.scenario import FleetScenario
from vsmpc.results import finite_json
from vsmpc.sweep import RESULTS_FILE, Sweep, load_rows, parse_seeds, parse_set, run_sweep, summary_table
from vsmpc.sweep.store import check_row

STEPS = 40
SEEDS = "0:3"
SELECTIONS = ("paper", "lookahead")
WALL_CLOCK = ("wall_time", "solve_time_median")


def fleet_sweep(seeds: str = SEEDS) -> Sweep:
    f = load("two-uavs")
    assert isinstance(f, FleetScenario)
    sets = (parse_set(f"controller.selection={','.join(SELECTIONS)}", f),)
    return Sweep(f, seeds=parse_seeds(seeds), sets=sets, steps=STEPS)


def compared(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without their wall-clock part, in a fixed order."""
    out = [{k: v for k, v in r.items() if k != "timing"} for r in rows]
    return sorted(out, key=lambda r: (json.dumps(r["cell"]), r["seed"]))


def file_rows(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (folder / RESULTS_FILE).read_bytes().splitlines()]


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The sweep written by the command, on one worker."""
    out = tmp_path_factory.mktemp("fleet") / "sweep"
    argv = ["sweep", "two-uavs", "--seeds", SEEDS, "--set", "controller.selection=paper,lookahead"]
    assert main([*argv, "--steps", str(STEPS), "--workers", "1", "--quiet", "--out", str(out)]) == 0
    return {"out": out, "rows": compared(file_rows(out))}


def test_rows_are_the_metrics_of_the_fleet_loop_of_the_cell_and_seed(reference: dict[str, Any]) -> None:
    f = load("two-uavs")
    assert isinstance(f, FleetScenario)
    rows = reference["rows"]
    assert len(rows) == 2 * 3 and all(r["status"] == "ok" for r in rows)
    assert {(r["cell"]["controller.selection"], r["seed"]) for r in rows} == {
        (s, k) for s in SELECTIONS for k in (0, 1, 2)
    }
    for r in rows:
        cell = f.with_(controller=dataclasses.replace(f.controller, selection=r["cell"]["controller.selection"]))
        log = FleetLoop(cell, seed=r["seed"], steps=STEPS).run()
        expected = {k: v for k, v in fleet_metrics(log).items() if k not in WALL_CLOCK}
        assert r["metrics"] == finite_json(expected)
        assert r["horizon"] == fleet_horizon(f) == log.horizon and r["solver"] == "dp"
        assert r["cell"] == {
            "horizon": "auto",
            "solver": "dp",
            "controller.selection": r["cell"]["controller.selection"],
        }
    timing = file_rows(reference["out"])[0]["timing"]
    assert set(WALL_CLOCK) <= set(timing)
    # the two assignments fly differently: the cells are not one run twice
    paths = {
        s: [sum(r["metrics"]["camera_distance"]) for r in rows if r["cell"]["controller.selection"] == s]
        for s in SELECTIONS
    }
    assert paths["paper"] != paths["lookahead"]


def test_the_summary_and_figure_of_a_fleet_sweep(reference: dict[str, Any]) -> None:
    out = reference["out"]
    assert (out / "rates.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = (out / "summary.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert len(lines) == 1 + 2
    for col in (
        "controller.selection",
        "runs",
        "errors",
        "success_rate",
        "strict_lo",
        "held_hi",
        "track_median_m",
        "ratio_max",
        "camera_path_median_m",
        "camera_path_median_m_camera2",
        "closest_median_m",
        "landmark_sightings_camera1",
        "sightings_robot10",
        "failed_steps",
        "solve_median_us",
        "horizon_resolved",
    ):
        assert col in header, col
    table = summary_table(fleet_sweep(), load_rows(out, repair=False))
    for cell in table:
        rows = [r for r in reference["rows"] if r["cell"]["controller.selection"] == cell["controller.selection"]]
        assert cell["runs"] == cell["ok"] == 3 and cell["errors"] == 0
        assert cell["success"] == sum(r["metrics"]["success"] for r in rows)
        paths = [sum(r["metrics"]["camera_distance"]) for r in rows]
        assert cell["camera_path_median_m"] == pytest.approx(statistics.median(paths))
        assert cell["horizon_resolved"] == "27"


def test_two_workers_give_the_rows_of_one(reference: dict[str, Any], tmp_path: Path) -> None:
    outcome = run_sweep(fleet_sweep(), tmp_path / "w2", workers=2)
    assert outcome.ran == 6
    assert compared(outcome.rows) == reference["rows"]
    assert compared(file_rows(tmp_path / "w2")) == reference["rows"]


def test_resume_skips_done_rows_and_drops_a_partial_one(reference: dict[str, Any], tmp_path: Path) -> None:
    import shutil

    out = tmp_path / "cut"
    shutil.copytree(reference["out"], out)
    # the library's sweep is the command's: it resumes the folder, nothing left to run
    again = run_sweep(fleet_sweep(), out, workers=1)
    assert (again.ran, again.skipped) == (0, 6)
    path = out / RESULTS_FILE
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines[:2]) + lines[2][: len(lines[2]) // 2])  # killed while writing the third
    argv = ["sweep", "two-uavs", "--seeds", SEEDS, "--set", "controller.selection=paper,lookahead"]
    assert main([*argv, "--steps", str(STEPS), "--workers", "2", "--quiet", "--out", str(out)]) == 0
    rows = file_rows(out)
    assert len(rows) == 6 and rows[:2] == [json.loads(line) for line in lines[:2]]
    assert compared(rows) == reference["rows"]
    # more seeds extend the sweep: only the new seed runs
    more = run_sweep(fleet_sweep("0:4"), out, workers=1)
    assert (more.ran, more.skipped) == (2, 6)
    assert main([*argv, "--steps", str(STEPS + 1), "--workers", "1", "--quiet", "--out", str(out)]) == 2


@pytest.mark.slow  # a subprocess or figures: several seconds
def test_a_killed_fleet_sweep_keeps_its_rows_and_resumes(tmp_path: Path) -> None:
    """A real `vsmpc sweep` of a fleet killed with SIGKILL (with its worker), then resumed by the same command."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from vsmpc.sweep import run_row

    out = tmp_path / "killed"
    args = ["sweep", "two-uavs", "--seeds", "0:30", "--steps", "100", "--workers", "1", "--quiet", "--out", str(out)]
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
    kept = path.read_bytes()
    assert 3 <= kept.count(b"\n") < 30
    with open(path, "ab") as f:  # as if the kill had come in the middle of a write
        f.write(b'{"cell":{"horizon":"auto","solver":"dp"},"seed":3')
    assert main(args) == 0
    assert path.read_bytes().startswith(kept)
    rows = file_rows(out)
    assert sorted(r["seed"] for r in rows) == list(range(30))
    f = load("two-uavs")
    expected = [run_row(t) for t in Sweep(f, seeds=(0, 29), steps=100).tasks()]
    assert [r for r in compared(rows) if r["seed"] in (0, 29)] == compared(expected)


def test_stats_pairs_the_two_cells_of_a_fleet_sweep(
    reference: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    out = reference["out"]
    capsys.readouterr()
    assert main(["stats", str(out)]) == 0  # two cells: paired without --pair
    text = capsys.readouterr().out
    assert text.startswith("A: selection=paper\nB: selection=lookahead\n")
    assert "paired by seed: 3 seeds both ran (status ok); none left out" in text
    for name in ("strict", "held", "success", "camera path [m]", "worst tracking error [m]"):
        assert f"\n{name} " in text
    assert main(["stats", str(out), "--pair", "selection=paper", "selection=lookahead"]) == 0
    assert capsys.readouterr().out == text
    assert main(["stats", str(out), "--pair", "lookahead", "paper", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    rows = load_rows(out, repair=False)
    by = {s: [r for r in rows if r["cell"]["controller.selection"] == s] for s in SELECTIONS}
    assert doc == paired.compare(by["lookahead"], by["paper"], "selection=lookahead", "selection=paper").to_dict()
    paths = {s: [sum(r["metrics"]["camera_distance"]) for r in by[s]] for s in SELECTIONS}  # the cameras' paths summed
    assert doc["wilcoxon"]["camera_distance"]["median_a"] == pytest.approx(statistics.median(paths["lookahead"]))
    assert doc["mcnemar"]["success"]["pairs"] == 3
    assert main(["stats", str(out), "--pair", "paper", "greedy"]) == 2
    err = capsys.readouterr().err
    assert "matches no cell" in err and "selection=lookahead" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--controller", "greedy"], "--controller: a fleet flies the MPC on every camera"),
        (["--controller", "mpc,round-robin"], "--controller: a fleet flies the MPC on every camera"),
        (["--engine", "compiled", "--solver", "qp"], "engine: the compiled fleet engine does not run the solver"),
        (["--solver", "cobyla"], "--solver: a fleet's cameras fly with dp or qp"),
        (["--estimator", "paper,oracle"], "estimator.kind: a fleet runs the paper or kalman estimator"),
        (["--set", "cameras.1.sigma=0.05,-1"], "--set cameras.1.sigma: rejected: cameras[1].sigma"),
        (["--set", "camera.sigma=0.05"], "--set camera.sigma: unknown field"),
        (["--set", "landmarks.3.position.0=0.4"], "index out of range"),
    ],
)
def test_what_means_nothing_for_a_fleet_is_one_line(
    args: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "never"
    assert main(["sweep", "two-uavs", "--seeds", "0:2", "--steps", str(STEPS), *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists()


def test_the_library_refuses_the_same(tmp_path: Path) -> None:
    f = load("two-uavs")
    assert isinstance(f, FleetScenario)
    with pytest.raises(InputError, match="a fleet flies the MPC"):
        Sweep(f, seeds=(0,), controllers=("mpc", "greedy"))
    with pytest.raises(InputError, match="compiled fleet engine does not run the estimator"):
        kalman = Sweep(f, seeds=(0,), sets=(parse_set("estimator.kind=kalman", f),), steps=10)
        run_sweep(kalman, tmp_path / "c", workers=1, engine="compiled")
    with pytest.raises(InputError, match="dp or qp"):
        Sweep(f, seeds=(0,), solvers=("cobyla",)).tasks()
    assert not (tmp_path / "c").exists()


def test_cells_over_horizons_solvers_and_fleet_fields() -> None:
    f = load("two-uavs")
    assert isinstance(f, FleetScenario)
    sets = (
        parse_set("estimator.kind=paper,kalman", f),
        parse_set("cameras.1.sigma=0.05,0.1", f),
        parse_set("landmarks.0.position.0=0.45,0.5", f),
    )
    sweep = Sweep(f, seeds=(0,), horizons=(5, "auto"), solvers=("dp", "qp"), sets=sets, steps=10)
    tasks = sweep.tasks()
    assert len(tasks) == 2 * 2 * 2 * 2 * 2
    for t in tasks:
        assert isinstance(t.scenario, FleetScenario)
        assert t.horizon == (5 if t.cell["horizon"] == 5 else fleet_horizon(f))
        assert t.scenario.estimator.kind == t.cell["estimator.kind"]
        assert t.scenario.cameras[1].sigma == t.cell["cameras.1.sigma"] and t.scenario.cameras[0].sigma == 0.07
        assert t.scenario.landmarks[0][0] == t.cell["landmarks.0.position.0"]
    # the settings are the fleet's tables, read back as the same sweep
    again = Sweep.from_settings(json.loads(json.dumps(sweep.settings())))
    assert again.scenario == f and again.tasks() == tasks


def test_a_qp_and_kalman_cell_runs(tmp_path: Path) -> None:
    f = load("two-uavs")
    assert isinstance(f, FleetScenario)
    sweep = Sweep(
        f, seeds=(1,), horizons=(5,), solvers=("qp",), sets=(parse_set("estimator.kind=kalman", f),), steps=10
    )
    (row,) = run_sweep(sweep, tmp_path / "qp", workers=1).rows
    log = FleetLoop(
        f.with_(estimator=dataclasses.replace(f.estimator, kind="kalman")), horizon=5, solver="qp", seed=1, steps=10
    ).run()
    assert row["status"] == "ok" and log.estimator == "kalman"
    assert row["metrics"] == finite_json({k: v for k, v in fleet_metrics(log).items() if k not in WALL_CLOCK})


def test_a_fleet_row_is_checked_as_one(reference: dict[str, Any]) -> None:
    row = file_rows(reference["out"])[0]
    assert check_row(row) is row
    for key in ("max_uncertainty_ratio_robots", "camera_distance", "steps_seen_by_camera", "failed_steps"):
        bad = {**row, "metrics": {k: v for k, v in row["metrics"].items() if k != key}}
        with pytest.raises(ValueError, match=key):
            check_row(bad)


def test_rows_frame_has_a_column_per_camera_and_robot(reference: dict[str, Any]) -> None:
    pytest.importorskip("pandas")
    from vsmpc.sweep import rows_frame

    frame = rows_frame(reference["out"])
    assert len(frame) == 6
    for col in ("camera_distance_camera2", "tracking_error_nominal_robot10", "steps_seen_by_camera_camera2_robot10"):
        assert col in frame.columns, col
    assert frame.attrs["units"]["camera_distance_camera1"] == "m"


@pytest.mark.slow  # a subprocess or figures: several seconds
def test_consistency_on_a_fleet_sweep_gives_every_camera_and_robot(tmp_path, capsys):
    out = tmp_path / "sw"
    argv = ["sweep", "two-uavs", "--seeds", "0:3", "--steps", "40", "--set", "estimator.kind=kalman", "--out", str(out)]
    assert main([*argv, "--quiet"]) == 0
    assert main(["consistency", str(out), "--quiet"]) == 0
    lines = (out / "consistency.csv").read_text().splitlines()
    targets = [line.split(",")[3] for line in lines[1:]]
    assert targets == ["camera 1", "camera 2"] + [f"robot {i}" for i in range(1, 11)]
    assert (out / "nees.png").exists()
