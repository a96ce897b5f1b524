"""The CLI end to end, in-process, on real files in a temporary folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vsmpc.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = (ROOT / "scenarios" / "paper.toml").read_text()


def test_run_writes_folder_and_prints_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--steps", "40", "--out", str(out), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "success" in text and "strict" in text and "solve time" in text
    assert "held (real errors within |delta-| throughout): yes" in text and "max err/|d-|" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["horizon"] == 22 and summary["solver"] == "dp" and summary["seed"] == 0
    assert set(summary["metrics"]) >= {"success", "strict", "tracking_error_nominal", "visits", "solve_time_p99"}
    m = summary["metrics"]
    assert m["held"] is True and len(m["held_ratio"]) == 3 and max(m["held_ratio"]) <= 1
    robot2 = next(line for line in text.splitlines() if line.startswith("robot 2"))
    assert robot2.split()[-1] == f"{m['held_ratio'][2]:.3f}"  # the last column, per target
    assert summary["versions"]["daqp"] != "not installed"
    with np.load(out / "run.npz") as f:
        assert f["camera"].shape == (40, 2)
    assert not list(tmp_path.glob(".run.*"))  # no temporary folder left behind


def test_run_refuses_existing_out_and_force_replaces(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--steps", "10", "--out", str(out), "--no-figures"]) == 0
    before = (out / "summary.json").read_bytes()
    capsys.readouterr()
    assert main(["run", "--steps", "12", "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert (out / "summary.json").read_bytes() == before
    assert main(["run", "--steps", "12", "--out", str(out), "--force", "--no-figures"]) == 0
    assert json.loads((out / "summary.json").read_text())["steps"] == 12


def test_horizon_command(capsys):
    assert main(["horizon"]) == 0
    text = capsys.readouterr().out
    assert "34.188" in text and "39.331" in text and "1.7403" in text and "N = 22" in text
    assert "as printed" in text and "corrected" in text


def test_run_with_scenario_file_and_auto_horizon(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(PAPER.replace("horizon = 22 ", 'horizon = "auto" '))
    out = tmp_path / "r"
    assert main(["run", str(path), "--steps", "10", "--out", str(out), "--no-figures"]) == 0
    assert json.loads((out / "summary.json").read_text())["horizon"] == 22


def test_noise_file_option(tmp_path):
    from vsmpc.simulation import draw_noise

    n = draw_noise(3, 20, 2)
    np.savez(tmp_path / "n.npz", camera=n.camera, robots=n.robots, measurements=n.measurements)
    assert main(["run", "--steps", "20", "--seed", "3", "--out", str(tmp_path / "a"), "--no-figures"]) == 0
    assert (
        main(["run", "--steps", "20", "--noise", str(tmp_path / "n.npz"), "--out", str(tmp_path / "b"), "--no-figures"])
        == 0
    )
    with np.load(tmp_path / "a" / "run.npz") as a, np.load(tmp_path / "b" / "run.npz") as b:
        assert np.array_equal(a["camera"], b["camera"])


BAD_SCENARIOS = {
    "malformed": ("[camera\n", "malformed TOML"),
    "unknown_key": (PAPER.replace("sigma = 0.07 ", "sigma = 0.07\nspeed = 1 "), "camera.speed: unknown key"),
    "missing": (PAPER.replace("sigma = 0.005 ", ""), "sensor.sigma: missing"),
    "nan": (PAPER.replace("sigma = 0.09 ", "sigma = nan "), "robots[0].sigma: must be finite"),
    "negative_sigma": (PAPER.replace("sigma = 0.08 ", "sigma = -0.08 "), "robots[1].sigma: must be > 0"),
    "fov": (PAPER.replace("fov_min = [-0.08, -0.08]", "fov_min = [0.08, -0.08]"), "sensor.fov_min[0]"),
    "velocity": (PAPER.replace("velocity_min = [-2.0, -2.0]", "velocity_min = [-2.0, 3.0]"), "camera.velocity_min[1]"),
    "horizon": (PAPER.replace("horizon = 22 ", "horizon = 0 "), "simulation.horizon"),
    "no_robots": ("robots = []\n" + PAPER.split("[[robots]]")[0], "robots: at least one robot"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENARIOS))
def test_bad_scenarios_exit_2_with_one_line(tmp_path, capsys, case):
    text, fragment = BAD_SCENARIOS[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert fragment in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["run", "--horizon", "0"], "--horizon"),
        (["run", "--horizon", "abc"], "--horizon"),
        (["run", "--solver", "gurobi"], "--solver"),
        (["run", "--steps", "0"], "--steps"),
        (["run", "missing.toml"], "cannot read"),
        (["horizon", "--horizon", "-3"], "--horizon"),
    ],
)
def test_bad_options_exit_2(tmp_path, capsys, argv, fragment, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_help_is_useful(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    assert "run" in text and "horizon" in text and "example" in text
    assert main(["run", "--help"]) == 0
    text = capsys.readouterr().out
    assert "--horizon" in text and "--solver" in text and "--seed" in text


def test_controller_option(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["run", "--controller", "round-robin", "--steps", "50", "--out", str(out), "--no-figures"]) == 0
    assert "controller = round-robin" in capsys.readouterr().out
    assert json.loads((out / "summary.json").read_text())["controller"] == "round-robin"


def test_horizon_rule_warnings(tmp_path, capsys):
    assert main(["run", "--horizon", "40", "--steps", "5", "--out", str(tmp_path / "a"), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "N = 40 > min Nmin_j = 34.19" in err
    slow = tmp_path / "slow.toml"
    slow.write_text(
        PAPER.replace("velocity_min = [-2.0, -2.0]", "velocity_min = [-0.5, -0.5]")
        .replace("velocity_max = [2.0, 2.0]", "velocity_max = [0.5, 0.5]")
        .replace("horizon = 22 ", 'horizon = "auto" ')
    )
    assert main(["run", str(slow), "--steps", "5", "--out", str(tmp_path / "b"), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "the horizon rule fails for this scenario: (27) needs N >= 88" in err
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["horizon"] == 88  # auto picks (27) anyway
    assert main(["horizon", str(slow)]) == 0
    assert "FAILS" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["scenarios"], ["horizon", "crowd"]])
def test_a_closed_pipe_ends_the_command_quietly(argv):
    """`vsmpc scenarios | head`: the reader has gone; no BrokenPipeError traceback, exit 0."""
    import os
    import subprocess
    import sys

    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first line
    code = "import sys; from vsmpc.cli import main; sys.exit(main(sys.argv[1:]))"
    done = subprocess.run([sys.executable, "-c", code, *argv], stdout=write, stderr=subprocess.PIPE, text=True)
    os.close(write)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "BrokenPipe" not in done.stderr, done.stderr


def test_scenario_descriptions_are_cut_at_a_word_to_the_terminal_width(capsys, monkeypatch):
    from vsmpc.scenario_file import PACKAGED

    monkeypatch.setenv("COLUMNS", "90")
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(list(PACKAGED.glob("*.toml"))) + len(list(PACKAGED.glob("fleets/*.toml")))
    for line in lines:
        assert len(line) <= 90, line
        text = line.split("  ")[-1]
        if text.endswith("…"):
            assert text[-2] == " "  # cut between words
    monkeypatch.setenv("COLUMNS", "400")
    main(["scenarios"])
    wide = capsys.readouterr().out
    assert "a double integrator" in wide  # the opening comment's second line joins the first


def test_the_start_up_is_reported_apart_from_the_steps(tmp_path, monkeypatch, capsys):
    """A slow load (a first run's compile) before the first step: in summary.json's startup_time and one
    printed line, not in the steps' wall_time."""
    import json
    import time

    from vsmpc.engine import CompiledLoop

    original = CompiledLoop.run

    def slow_load(self, k_end, *args, **kwargs):
        if k_end == 0:  # the load at reset, before any step
            time.sleep(0.6)
        return original(self, k_end, *args, **kwargs)

    monkeypatch.setattr(CompiledLoop, "run", slow_load)
    out = tmp_path / "r"
    assert main(["run", "--steps", "30", "--no-figures", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "s loading or compiling the solver's code before the first step (not counted)" in printed
    doc = json.loads((out / "summary.json").read_text())
    assert doc["startup_time"] >= 0.6 and doc["metrics"]["wall_time"] < 0.6
