"""Packaging and the first steps of a new user: one version, the packaged scenarios, their names."""

from __future__ import annotations

import tomllib
from importlib import metadata
from pathlib import Path

import pytest

import vsmpc
from vsmpc.cli import main
from vsmpc.scenario_file import load, packaged_names

ROOT = Path(__file__).parents[1]


def test_the_version_is_written_in_one_place():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "vsmpc._version.__version__"}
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


def test_help_texts_say_each_default_once():
    import argparse

    from vsmpc.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in sub.choices.items():
        formatter = command._get_formatter()
        for action in command._actions:
            text = (formatter._get_help_string(action) or "").replace("%(default)s", str(action.default))
            assert text.count("(default") <= 1 and text.count("default:") <= 1, (name, action.dest, text)


def test_compare_writes_next_to_its_runs(tmp_path, monkeypatch):
    run = tmp_path / "runs" / "a"
    assert main(["run", "--steps", "20", "--out", str(run), "--no-figures", "--quiet"]) == 0
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["compare", str(run), str(run)]) == 0
    assert (tmp_path / "runs" / "compare-a-vs-a.png").exists() and list(elsewhere.iterdir()) == []


def test_many_targets_keep_distinct_colours_and_two_digit_labels():
    import matplotlib

    matplotlib.use("Agg")
    from vsmpc.plotting import RunView, paper_figure, target_color

    assert len({target_color(j) for j in range(28)}) == 28
    s = load("crowd")
    log = vsmpc.simulate(s, steps=20)
    fig = paper_figure(RunView.from_log(log))
    labels = [t.get_text() for ax in fig.axes for t in (ax.get_legend().get_texts() if ax.get_legend() else [])]
    assert "$p_{10}$ robot 10" in labels
    assert any(ax.get_ylabel() == "robot 10, $r_{10}-c$ [m]" for ax in fig.axes)


def test_the_summary_explains_violation_and_warns_on_failures(capsys):
    from vsmpc.cli.run import print_summary
    from vsmpc.results import metrics

    log = vsmpc.simulate(vsmpc.paper_scenario(), steps=50)
    m = metrics(log)
    assert m["steps_solved_by"] == {"dp": 50, "qp": 0, "fallback": 0}
    m["status_counts"] = dict(m["status_counts"], VIOLATION=30, FALLBACK=10)
    m["steps_solved_by"] = {"dp": 36, "qp": 4, "fallback": 10}
    print_summary(log, m)
    captured = capsys.readouterr()
    assert "VIOLATION 30: steps whose plan cannot reach" in captured.out
    assert "steps solved by: dp 36, qp 4, fallback 10" in captured.out
    assert "WARNING: the chosen solver dp failed on 14 of 50 steps (28%); steps solved by: qp 4, fallback 10" in (
        captured.err
    )
    m["steps_solved_by"] = {"dp": 45, "qp": 5, "fallback": 0}  # 10 %: not "kept failing"
    print_summary(log, m)
    assert "WARNING" not in capsys.readouterr().err


def test_piped_output_gets_a_progress_line(tmp_path, monkeypatch, capsys):
    import vsmpc.progress as prog

    monkeypatch.setattr(prog, "PERIOD", 0.0)  # a line at every update
    assert main(["run", "--steps", "5", "--out", str(tmp_path / "r"), "--no-figures"]) == 0
    err = capsys.readouterr().err  # pytest's capture is not a terminal
    assert "paper N=22 dp: 5/5 steps (100%)" in err and "\r" not in err


def test_the_lowest_constraints_pin_exactly_the_declared_minimums():
    import re

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = dict(re.fullmatch(r"([a-z0-9_-]+)>=([0-9.]+)", d).groups() for d in project["dependencies"])
    text = (ROOT / "constraints-lowest.txt").read_text()
    own, _, transitive = text.partition("# transitive")  # pins of dependencies' dependencies follow the marker
    pinned = dict(line.split("==") for line in own.splitlines() if line and not line.startswith("#"))
    assert set(pinned) == set(declared)
    others = dict(line.split("==") for line in transitive.splitlines()[1:] if line and not line.startswith("#"))
    assert others and not set(others) & set(declared)
    assert all(
        tuple(map(int, pinned[k].split("."))) == tuple(map(int, (declared[k] + ".0.0").split(".")[:3]))
        for k in declared
    )


def test_the_wheel_build_asks_for_runtime_dependencies_at_their_declared_minimums():
    import ast

    src = (ROOT / "build_backend" / "vsmpc_build.py").read_text()
    node = next(
        n for n in ast.parse(src).body if isinstance(n, ast.Assign) and n.targets[0].id == "KERNEL_BUILD_REQUIRES"
    )
    kernel_requires = set(ast.literal_eval(node.value))
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert kernel_requires <= set(project["project"]["dependencies"])
    assert {r.split(">=")[0] for r in kernel_requires} == {"numpy", "scipy", "numba", "daqp"}
    assert project["build-system"]["requires"] == ["setuptools>=77"]  # editable installs need no numba


def test_the_distribution_says_who_what_and_under_which_licence():
    """`pip show vsmpc` has an author, a licence, keywords and classifiers (read from pyproject.toml, the
    one source the installed metadata is built from)."""
    import tomllib
    from pathlib import Path

    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["authors"] and project["license"] == "MIT" and len(project["keywords"]) >= 3
    assert any(c.startswith("Programming Language :: Python :: 3.11") for c in project["classifiers"])
    ignored = (Path(__file__).parents[1] / ".gitignore").read_text(encoding="utf-8").split()
    assert ".venv-lowest/" in ignored


@pytest.mark.slow
def test_the_sdist_carries_no_built_site(tmp_path):
    """Built after `make docs`, the sdist still leaves out the built site and the generated pages (it was
    5.3 of 8 MB once)."""
    import subprocess
    import sys
    import tarfile
    from pathlib import Path

    root = Path(__file__).parents[1]
    subprocess.run(
        [sys.executable, "-m", "build", "--sdist", "--outdir", str(tmp_path), str(root)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    (sdist,) = tmp_path.glob("vsmpc-*.tar.gz")
    names = tarfile.open(sdist).getnames()
    assert not [n for n in names if "/docs/_build/" in n or "/docs/generated/" in n or "sg_execution_times" in n]
    assert any(n.endswith("/docs/interpretation.md") for n in names)  # the docs the README links to are in
    assert sdist.stat().st_size < 4 * 2**20
