"""Hardening II: --force safety, outputs, signals, sweeps under races and full disks, read-back, sizes.

Each case of the adversarial pass is a test here (the malformed scenario files are in
``tests/data/bad``, run by ``test_bad_inputs.py``).
"""

from __future__ import annotations

import errno
import json
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vsmpc.cli import main
from vsmpc.results import Staging
from vsmpc.scenario import paper_scenario
from vsmpc.scenario_file import to_dict
from vsmpc.sweep import Sweep, parse_seeds, run_sweep
from vsmpc.sweep.store import _Appender

VSMPC = [sys.executable, "-m", "vsmpc"]


def _one_line(err: str) -> None:
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


def _listing(folder: Path) -> list[tuple[str, int]]:
    return sorted((str(p.relative_to(folder)), p.stat().st_size) for p in folder.rglob("*"))


# ---------------------------------------------------------------------------- --force
def test_force_never_replaces_a_folder_that_is_not_a_run(tmp_path, capsys):
    thesis = tmp_path / "work"
    (thesis / "chapter").mkdir(parents=True)
    (thesis / "thesis.txt").write_text("years of work")
    before = _listing(thesis)
    assert main(["run", "--steps", "5", "--out", str(thesis), "--force", "--no-figures", "--quiet"]) == 2
    err = capsys.readouterr().err
    _one_line(err)
    assert "is not a vsmpc run folder" in err and _listing(thesis) == before
    os.chdir(tmp_path)
    assert main(["run", "--steps", "5", "--out", ".", "--force", "--no-figures", "--quiet"]) == 2
    assert _listing(thesis) == before


def test_force_replaces_a_run_folder_or_an_empty_one_and_nothing_else(tmp_path):
    run = tmp_path / "run"
    assert main(["run", "--steps", "5", "--out", str(run), "--no-figures", "--quiet"]) == 0
    assert main(["run", "--steps", "6", "--seed", "1", "--out", str(run), "--force", "--no-figures", "--quiet"]) == 0
    assert json.loads((run / "summary.json").read_text())["seed"] == 1
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["run", "--steps", "5", "--out", str(empty), "--force", "--no-figures", "--quiet"]) == 0
    (run / "notes.txt").write_text("mine")  # a run folder with a user's file in it is not ours to delete
    assert main(["run", "--steps", "5", "--out", str(run), "--force", "--no-figures", "--quiet"]) == 2
    assert (run / "notes.txt").read_text() == "mine"
    link = tmp_path / "link"
    link.symlink_to(run)
    assert main(["run", "--steps", "5", "--out", str(link), "--force", "--no-figures", "--quiet"]) == 2


def test_a_scenario_name_cannot_put_the_default_folder_outside_runs(tmp_path, capsys):
    text = (Path(__file__).parents[1] / "scenarios" / "paper.toml").read_text()
    bad = tmp_path / "evil.toml"
    bad.write_text(text.replace('name = "paper"', 'name = "../../victim"'))
    os.chdir(tmp_path)
    # any printable text is a name (Hardening III); the default folder is made of a safe form of it
    assert main(["run", str(bad), "--steps", "5", "--force", "--no-figures", "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evil.toml", "runs"]
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["victim-N22-dp-s0"]


# ---------------------------------------------------------------------------- outputs
@pytest.mark.parametrize("kind", ["too-long", "symlink-loop", "under-a-file", "proc"])
def test_an_unwritable_out_fails_before_the_simulation(kind, tmp_path, capsys):
    if kind == "too-long":
        out = tmp_path / ("x" * 300)
    elif kind == "symlink-loop":
        (tmp_path / "a").symlink_to(tmp_path / "b")
        (tmp_path / "b").symlink_to(tmp_path / "a")
        out = tmp_path / "a" / "run"
    elif kind == "under-a-file":
        (tmp_path / "file").write_text("")
        out = tmp_path / "file" / "run"
    else:
        out = Path("/proc/vsmpc-run")
    start = time.perf_counter()
    rc = main(["run", "--steps", "200000", "--out", str(out), "--no-figures", "--quiet"])
    assert rc == 2 and time.perf_counter() - start < 5.0  # refused before 200 000 steps ran
    _one_line(capsys.readouterr().err)
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())


def test_a_run_whose_folder_appeared_meanwhile_does_not_replace_it(tmp_path):
    """Two commands into the same new folder: the second to finish fails and leaves the first's result."""
    from vsmpc.errors import InputError
    from vsmpc.results import write_run
    from vsmpc.simulation import simulate

    out = tmp_path / "same"
    a, b = Staging(out), Staging(out)
    a.open()
    b.open()
    log = simulate(paper_scenario(), steps=5)
    write_run(log, out, staging=a)
    first = _listing(out)
    with pytest.raises(InputError, match="appeared while the run was running"):
        write_run(log, out, staging=b)
    assert _listing(out) == first and sorted(p.name for p in tmp_path.iterdir()) == ["same"]


def test_sigterm_and_sigkill_leave_no_temporary_folder_behind(tmp_path):
    out = tmp_path / "run"
    cmd = [*VSMPC, "run", "--steps", "400000", "--out", str(out), "--no-figures", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: any(p.name.startswith(".run.") for p in tmp_path.iterdir()))
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: any(p.name.startswith(".run.") for p in tmp_path.iterdir()))
    proc.kill()
    proc.wait(timeout=30)
    stale = [p for p in tmp_path.iterdir() if p.name.startswith(".run.")]
    assert len(stale) == 1  # SIGKILL cannot be caught: the next command cleans it up and says so
    done = subprocess.run(
        [*VSMPC, "run", "--steps", "5", "--out", str(out), "--no-figures", "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and f"removed {stale[0]}" in done.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def _wait_for(cond: Any, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.05)


def test_summary_json_is_strict_json(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "--steps", "5", "--out", str(out), "--no-figures", "--quiet"]) == 0
    json.loads((out / "summary.json").read_text(), parse_constant=_no_constant)


def _no_constant(name: str) -> None:
    raise AssertionError(f"{name} in JSON")


# ---------------------------------------------------------------------------- sweeps
def _small(seeds: str = "0:4", **kw: Any) -> Sweep:
    return Sweep(paper_scenario(), seeds=parse_seeds(seeds), horizons=(5,), steps=40, **kw)


def test_a_full_disk_stops_the_sweep_promptly_and_it_resumes_to_identical_rows(tmp_path, monkeypatch):
    ref = run_sweep(_small("0:6"), tmp_path / "ref", workers=1, summarise=False)
    out = tmp_path / "full"
    real = _Appender.append
    calls = {"n": 0}

    def full(self: _Appender, row: dict[str, Any]) -> None:
        calls["n"] += 1
        if calls["n"] > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, row)

    monkeypatch.setattr(_Appender, "append", full)
    start = time.perf_counter()
    with pytest.raises(OSError, match="No space left"):
        run_sweep(_small("0:6"), out, workers=2, summarise=False)
    assert time.perf_counter() - start < 60
    import multiprocessing

    _wait_for(lambda: not multiprocessing.active_children(), 20)  # the pool was stopped, nothing hangs
    monkeypatch.setattr(_Appender, "append", real)
    again = run_sweep(_small("0:6"), out, workers=2, summarise=False)
    assert again.ran == 4 and again.skipped == 2
    strip = [{k: v for k, v in r.items() if k != "timing"} for r in ref.rows]
    assert [{k: v for k, v in r.items() if k != "timing"} for r in again.rows] == strip


def test_a_full_disk_is_one_line_and_exit_1_on_the_command_line(tmp_path, monkeypatch, capsys):
    def full(self: _Appender, row: dict[str, Any]) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(_Appender, "append", full)
    assert (
        main(["sweep", "--seeds", "0:2", "--steps", "20", "--workers", "1", "--quiet", "--out", str(tmp_path / "s")])
        == 1
    )
    _one_line(capsys.readouterr().err)


@pytest.mark.slow  # (12 s and 9 s here: make test-slow, in CI)
def test_two_sweeps_started_together_never_mix(tmp_path):
    """Four trials of two sweeps with different settings started at the same instant into one
    folder: one writes, the other is refused; the folder holds one sweep's settings and its rows."""
    for trial in range(4):
        out = tmp_path / f"t{trial}"
        cmds = [
            [
                *VSMPC,
                "sweep",
                "--seeds",
                "0:3",
                "--steps",
                "30",
                "--horizon",
                str(n),
                "--workers",
                "1",
                "--quiet",
                "--out",
                str(out),
            ]
            for n in (5, 7)
        ]
        procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c in cmds]
        results = [(p.wait(timeout=180), p.stderr.read() if p.stderr else "") for p in procs]
        codes = sorted(rc for rc, _ in results)
        assert codes in ([0, 2], [0, 0]), results  # [0, 0]: the second started after the first ended
        settings = json.loads((out / "sweep.json").read_text())["settings"]
        horizon = settings["parameters"][0][1][0]
        rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
        assert rows and all(r["horizon"] == horizon for r in rows)
        for rc, err in results:
            if rc == 2:
                _one_line(err)
                assert "another sweep is writing" in err or "different settings" in err


def test_sigterm_stops_a_sweep_cleanly(tmp_path):
    out = tmp_path / "s"
    proc = subprocess.Popen(
        [*VSMPC, "sweep", "--seeds", "0:400", "--workers", "2", "--quiet", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for(lambda: (out / "results.jsonl").exists() and (out / "results.jsonl").stat().st_size > 0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (1, 130) and "Traceback" not in err and "BrokenPipe" not in err, err


@pytest.mark.parametrize(
    ("args", "expect"),
    [
        (["--timeout", "inf"], "--timeout: must be > 0"),
        (["--timeout", "nan"], "--timeout: must be > 0"),
        (["--seeds", "0:10000000000"], "--seeds: at most 1000000 seeds"),
        (["--scheduler", "tcp://no such host"], "--scheduler: expected tcp://HOST:PORT"),
        (["--scheduler", "tcp://localhost:99999"], "--scheduler: expected tcp://HOST:PORT"),
    ],
)
def test_bad_sweep_options_are_one_line_and_leave_nothing(args, expect, tmp_path, capsys):
    argv = ["sweep", "--seeds", "0:2", "--steps", "10", "--out", str(tmp_path / "s"), *args]
    if "--seeds" in args:
        argv = ["sweep", "--steps", "10", "--out", str(tmp_path / "s"), *args]
    start = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - start < 5
    err = capsys.readouterr().err
    _one_line(err)
    assert expect in err and not (tmp_path / "s").exists()


# ---------------------------------------------------------------------------- read back
def _tamper(src: Path, dst: Path, name: str, value: np.ndarray) -> None:
    import shutil

    shutil.copytree(src, dst)
    with np.load(src / "run.npz") as f:
        arrays = {k: f[k] for k in f.files}
    arrays[name] = value
    np.savez_compressed(dst / "run.npz", **arrays)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rb") / "run"
    assert main(["run", "--steps", "30", "--out", str(out), "--no-figures", "--quiet"]) == 0
    return out


@pytest.mark.parametrize(
    ("name", "make", "expect"),
    [
        ("camera", lambda a: np.where(np.arange(a.size).reshape(a.shape) == 3, np.nan, a), "run.npz[camera]"),
        ("robots", lambda a: a[:, :1], "run.npz[robots]"),
        ("selected", lambda a: a + 7, "run.npz[selected]"),
        ("seen", lambda a: a.astype(float), "run.npz[seen]"),
        ("uncertainty", lambda a: -a, "run.npz[uncertainty]"),
        ("t", lambda a: a[:0], "run.npz[t]"),
        ("threshold", lambda a: a.astype(str), "run.npz[threshold]"),
    ],
)
@pytest.mark.parametrize("command", ["plot", "animate", "compare"])
def test_tampered_run_folders_are_one_line(name, make, expect, command, run_dir, tmp_path, capsys):
    with np.load(run_dir / "run.npz") as f:
        value = make(f[name])
    bad = tmp_path / "bad"
    _tamper(run_dir, bad, name, value)
    argv = {
        "plot": ["plot", str(bad)],
        "animate": ["animate", str(bad), "--quiet"],
        "compare": ["compare", str(run_dir), str(bad), "--out", str(tmp_path / "c.png")],
    }[command]
    before = _listing(bad)
    assert main(argv) == 2
    err = capsys.readouterr().err
    _one_line(err)
    assert expect in err and _listing(bad) == before


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--stride", "1000000000"),
        ("--stride", "0"),
        ("--fps", "1e9"),
        ("--fps", "nan"),
        ("--dpi", "100000"),
        ("--stride", "31"),
    ],
)
def test_absurd_animation_options_are_refused(option, value, run_dir, capsys):
    assert main(["animate", str(run_dir), option, value, "--quiet"]) == 2
    _one_line(capsys.readouterr().err)
    assert not (run_dir / "animation.gif").exists()


# ---------------------------------------------------------------------------- sizes
@pytest.mark.parametrize(
    ("argv", "expect"),
    [
        (["run", "--steps", "1000000000000"], "simulation.steps: the run would need about"),
        (["run", "--horizon", "10000", "--solver", "qp"], "simulation.horizon: the run would need about"),
        (["run", "--horizon", "10001"], "simulation.horizon: must be <= 10000"),
    ],
)
def test_runs_too_large_for_memory_are_refused_before_they_start(argv, expect, tmp_path, capsys):
    start = time.perf_counter()
    assert main([*argv, "--out", str(tmp_path / "r"), "--no-figures"]) == 2
    assert time.perf_counter() - start < 5
    err = capsys.readouterr().err
    _one_line(err)
    assert expect in err


def test_a_noise_file_is_checked_member_by_member_before_loading(tmp_path, capsys):
    """A member whose header promises (375, 2) but which unzips to 64 MB, and one whose header
    promises 10^9 rows: both refused after reading their headers."""
    import io

    from numpy.lib import format as npformat

    def member(shape: tuple[int, ...]) -> bytes:
        buf = io.BytesIO()
        np.save(buf, np.zeros(shape))
        return buf.getvalue()

    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("robots.npy", member((375, 2, 2)))
        zf.writestr("measurements.npy", member((375, 3, 2)))
        with zf.open("camera.npy", "w", force_zip64=True) as f:
            npformat.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False, "shape": (375, 2)})
            chunk = bytes(2**20)
            for _ in range(64):
                f.write(chunk)
    assert bomb.stat().st_size < 2**20
    assert main(["run", "--noise", str(bomb), "--out", str(tmp_path / "r"), "--no-figures"]) == 2
    err = capsys.readouterr().err
    _one_line(err)
    assert "--noise[camera]" in err and "larger than its shape says" in err
    huge = tmp_path / "huge.npz"
    with zipfile.ZipFile(huge, "w") as zf:
        zf.writestr("robots.npy", member((375, 2, 2)))
        zf.writestr("measurements.npy", member((375, 3, 2)))
        with zf.open("camera.npy", "w") as f:
            npformat.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 2)})
    assert main(["run", "--noise", str(huge), "--out", str(tmp_path / "r"), "--no-figures"]) == 2
    assert "--noise[camera]: expected shape (375, 2)" in capsys.readouterr().err


# ---------------------------------------------------------------------------- any value in any field
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def _toml(doc: dict[str, Any]) -> str:
    lines = [f"name = {_toml_value(doc['name'])}"]
    for key, table in doc.items():
        if isinstance(table, dict):
            lines.append(f"[{key}]")
            lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in table.items()]
    for robot in doc["robots"]:
        lines.append("[[robots]]")
        lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in robot.items() if k != "trajectory"]
        lines.append("[robots.trajectory]")
        lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in robot["trajectory"].items()]
    return "\n".join(lines) + "\n"


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in _paths(v, (*prefix, k))]
    if isinstance(node, list):
        return [p for i, v in enumerate(node) for p in _paths(v, (*prefix, i))]
    return [prefix]


_DOC = to_dict(paper_scenario())
_DOC["simulation"]["horizon"] = 22
FIELDS = _paths(_DOC)
VALUES = st.one_of(
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 5e-324, 2.0**63, 1e-300, 0.0, -0.0, 2**63, 10**30]),
    st.text(max_size=12),
    st.booleans(),
    st.lists(st.floats(allow_nan=False, width=32), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(path=st.sampled_from(FIELDS), value=VALUES)
def test_any_value_in_any_field_is_exit_2_or_a_finite_run(path, value, tmp_path_factory):
    """A random value of any type and magnitude written into one field of the scenario file:
    exit 2 with one line, or a run whose outputs are finite and strict JSON; never a traceback."""
    import copy
    import io
    from contextlib import redirect_stderr, redirect_stdout

    doc = copy.deepcopy(_DOC)
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    folder = tmp_path_factory.mktemp("prop")
    (folder / "s.toml").write_text(_toml(doc))
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = main(
            ["run", str(folder / "s.toml"), "--steps", "4", "--out", str(folder / "run"), "--no-figures", "--quiet"]
        )
    assert rc in (0, 2), (path, value, err.getvalue())
    if rc == 2:
        _one_line(err.getvalue())
        assert not (folder / "run").exists()
    else:
        doc_out = json.loads((folder / "run" / "summary.json").read_text(), parse_constant=_no_constant)
        assert doc_out["metrics"]["steps_seen"]
        with np.load(folder / "run" / "run.npz") as f:
            for name in ("camera", "robots", "uncertainty", "u_camera"):
                assert np.all(np.isfinite(f[name])), name


def test_a_full_disk_during_run_is_exit_1_one_line_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    import vsmpc.npz

    def full(*args: Any, **kwargs: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(vsmpc.npz, "save_compressed", full)  # run.npz's writer
    assert main(["run", "--steps", "5", "--out", str(tmp_path / "r"), "--no-figures", "--quiet"]) == 1
    _one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []
