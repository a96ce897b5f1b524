"""Run folders: metrics definitions, atomic writes, fault counts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vsmpc.controllers import MPCController
from vsmpc.results import metrics, read_run, visits, write_run
from vsmpc.scenario import paper_scenario
from vsmpc.simulation import simulate


def test_visits_counts_runs_of_consecutive_steps():
    seen = np.array([[1, 0], [1, 0], [0, 1], [1, 1], [0, 0], [1, 1]], dtype=bool)
    assert list(visits(seen)) == [3, 2]


def test_write_run_is_atomic_when_interrupted(tmp_path):
    log = simulate(paper_scenario(), steps=10)
    out = write_run(log, tmp_path / "run")
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def crash(folder):
        (folder / "half.png").write_bytes(b"\x89PNG half")
        raise KeyboardInterrupt  # killed while writing the figures

    with pytest.raises(KeyboardInterrupt):
        write_run(simulate(paper_scenario(), steps=12), out, force=True, also=crash)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the previous state, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary left behind
    assert read_run(out)["t"].shape == (10,)


def test_run_folder_permissions_follow_umask(tmp_path):
    out = write_run(simulate(paper_scenario(), steps=5), tmp_path / "run")
    assert out.stat().st_mode & 0o755 == 0o755


def test_summary_counts_faults_by_kind(tmp_path):
    from helpers import FaultyBackend
    from vsmpc.backends.qp import QPBackend

    s = paper_scenario()
    ctrl = MPCController(s, 22)
    kinds = {1: "raise", 2: "nan", 3: "failed", 4: "overrun"}  # in turn, on calls 1-4 of every 10
    ctrl.backend = FaultyBackend(QPBackend(ctrl.problem), lambda c: kinds.get(c % 10))
    log = simulate(s, steps=100, controller=ctrl)
    counts = metrics(log)["status_counts"]
    assert counts["FALLBACK"] == 30 and counts["FAILED"] == 30  # kinds 1, 2, 3 on 10 calls each
    assert counts["OVERRUN"] == 10 and counts["TIME_CAP"] == 10  # kept, not a fallback
    assert np.all(np.abs(log["u_camera"]) <= 2.0)
    out = write_run(log, tmp_path / "f")
    assert json.loads((out / "summary.json").read_text())["metrics"]["status_counts"]["FALLBACK"] == 30
