"""Plug-ins of another distribution, through the entry-point group ``vsmpc.plugins``.

The test writes a distribution as pip would install it (a module and its ``.dist-info`` with
``entry_points.txt``) into a folder of its own, puts that folder on ``PYTHONPATH`` of fresh
processes, and runs the command line there: the plug-ins' names are valid in a scenario file,
in ``--solver``/``--selection``/``--estimator``, in the help and in a sweep, and the public
checks of :mod:`vsmpc.testing` pass on them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

PLUGIN = '''
"""A plug-in distribution for vsmpc: a robot model, a selection policy, a solver and an estimator."""
import numpy as np

from vsmpc.backends.qp import QPBackend
from vsmpc.controllers.selection import GreedySelection
from vsmpc.estimators.paper import PaperEstimator
from vsmpc.models.robot.point import PointRobots, _Spec


class _Slow(_Spec):
    def build(self, scenario):
        rs = scenario.robots
        return PointRobots(scenario.tau, np.array([r.gain for r in rs]),
                           np.array([r.position for r in rs], dtype=float), np.array([r.sigma for r in rs]),
                           name="fake-point")


MODEL = _Slow(kind="robot", name="fake-point", summary="the paper's point robots, under another name")


class Nearest(GreedySelection):
    name = "nearest"


def nearest(scenario):
    return Nearest()


class FakeQP(QPBackend):
    name = "fake-qp"


def fake_qp(problem, settings):
    return FakeQP(problem)


class Plain(PaperEstimator):
    name = "plain"
'''

ENTRY_POINTS = """\
[vsmpc.plugins]
robot.fake-point = vsmpc_fake_plugin:MODEL
selection.nearest = vsmpc_fake_plugin:nearest
solver.fake-qp = vsmpc_fake_plugin:fake_qp
estimator.plain = vsmpc_fake_plugin:Plain
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    (root / "vsmpc_fake_plugin.py").write_text(textwrap.dedent(PLUGIN))
    info = root / "vsmpc_fake_plugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: vsmpc-fake-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    scenario = (Path(__file__).parent / "models" / "robot-point.toml").read_text()
    (root / "fake.toml").write_text(
        scenario.replace('name = "robot-point"', 'name = "fake"').replace(
            "gain = 1.0", 'gain = 1.0\nmodel = "fake-point"'
        )
    )
    return root


def _run(site: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, *args], cwd=site, env=env, capture_output=True, text=True, timeout=600)


def test_plugins_run_from_vsmpc_run(site):
    help_text = _run(site, "-m", "vsmpc", "run", "--help").stdout
    for name in ("fake-qp", "nearest", "plain"):
        assert name in help_text
    r = _run(
        site,
        "-m",
        "vsmpc",
        "run",
        "fake.toml",
        "--solver",
        "fake-qp",
        "--selection",
        "nearest",
        "--estimator",
        "plain",
        "--steps",
        "40",
        "--no-figures",
        "--out",
        "run",
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads((site / "run" / "summary.json").read_text())
    assert doc["solver"] == "fake-qp" and doc["scenario"]["robots"][0]["model"] == "fake-point"
    assert doc["scenario"]["estimator"]["kind"] == "plain"


def test_plugins_run_in_a_sweep_on_two_workers(site):
    r = _run(
        site,
        "-m",
        "vsmpc",
        "sweep",
        "fake.toml",
        "--seeds",
        "0:2",
        "--solver",
        "fake-qp,dp",
        "--selection",
        "nearest,paper",
        "--steps",
        "30",
        "--workers",
        "2",
        "--quiet",
        "--out",
        "sweep",
    )
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in (site / "sweep" / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 8 and all(row["status"] == "ok" for row in rows)


def test_an_unknown_name_lists_the_plugins_and_the_checks_pass(site):
    r = _run(
        site, "-m", "vsmpc", "run", "fake.toml", "--steps", "5", "--no-figures", "--out", "x", "--selection", "nope"
    )
    assert r.returncode == 2 and "nearest" in r.stderr
    check = """
import vsmpc
from vsmpc import testing
testing.check_model("robot", "fake-point", vsmpc.load("fake.toml"))
testing.check_selection("nearest")
testing.check_estimator("plain")
testing.check_backend("fake-qp", horizons=(5,), steps=30)
print(vsmpc.ROBOT_MODELS.origin("fake-point"))
"""
    r = _run(site, "-c", check)
    assert r.returncode == 0, r.stderr
    assert "plug-in of vsmpc-fake-plugin" in r.stdout
