"""The corpus of malformed inputs in tests/data/bad: each gives one clear line, exit 2, no output."""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

import pytest

from vsmpc.cli import main

BAD = Path(__file__).parent / "data" / "bad"
CASES = tomllib.loads((BAD / "manifest.toml").read_text())["case"]


def _listing(folder: Path) -> list[tuple[str, int]]:
    return sorted((str(p.relative_to(folder)), p.stat().st_size) for p in folder.rglob("*"))


def test_corpus_is_large_enough():
    assert len(CASES) >= 40
    files = {c["file"] for c in CASES if "file" in c}
    assert files <= {p.name for p in BAD.iterdir()}


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.get("file") or c["command"])
def test_malformed_input_is_one_clear_line(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    words = case["command"].split()
    if words[0] == "plot":
        target = tmp_path / case["file"]
        shutil.copytree(BAD / case["file"], target)
        before = _listing(target)
        argv = ["plot", str(target)]
    else:
        argv = list(words)
        if "file" in case:
            argv.append(str(BAD / case["file"]))
        argv += ["--out", str(out), "--no-figures"]
        before = None
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert case["expect"] in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    if before is None:
        assert not out.exists()
        assert list(tmp_path.iterdir()) == []
    else:
        assert _listing(target) == before


SCENARIO_CASES = [c for c in CASES if c.get("file", "").endswith(".toml") and c["command"] == "run"]


@pytest.mark.parametrize("case", SCENARIO_CASES, ids=lambda c: c["file"])
def test_sweep_and_horizon_refuse_what_run_refuses(case, tmp_path, capsys):
    """One validator for every command: a scenario file `run` refuses, `sweep` refuses too (before
    writing anything), and `horizon` too unless only a run's size is the problem."""
    out = tmp_path / "s"
    assert main(["sweep", str(BAD / case["file"]), "--seeds", "0:2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists()
    rc = main(["horizon", str(BAD / case["file"])])
    err = capsys.readouterr().err
    if "would need about" in case["expect"]:
        assert rc == 0
    else:
        assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
