"""Packaging and the first steps of a new user: one version, the packaged scenarios, their names."""

from __future__ import annotations

import tomllib
from importlib import metadata
from pathlib import Path

import vsmpc
from vsmpc.cli import main
from vsmpc.scenario_file import load, packaged_names

ROOT = Path(__file__).parents[1]


def test_the_version_is_written_in_one_place():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "vsmpc.__version__"}
    assert metadata.version("vsmpc") == vsmpc.__version__
    assert f"version: {vsmpc.__version__}" in (ROOT / "CITATION.cff").read_text()
    assert f"## {vsmpc.__version__}" in (ROOT / "CHANGELOG.md").read_text()
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


def test_scenarios_lists_and_copies_without_overwriting(tmp_path, capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in packaged_names()) and "robots" in out
    dest = tmp_path / "mine.toml"
    assert main(["scenarios", "--copy", "patrol", str(dest)]) == 0
    assert load(dest) == load("patrol")
    dest.write_text("my edits")
    assert main(["scenarios", "--copy", "paper", str(dest)]) == 2
    assert dest.read_text() == "my edits"
    assert main(["scenarios", "--copy", "three_robots", str(tmp_path)]) == 2
    assert "did you mean 'three-robots'?" in capsys.readouterr().err
    assert main(["scenarios", "--copy", "crowd", str(tmp_path)]) == 0  # a folder: NAME.toml inside it
    assert (tmp_path / "crowd.toml").exists()
    assert main(["scenarios", "--copy", "crowd", str(tmp_path / "no" / "x.toml")]) == 2
