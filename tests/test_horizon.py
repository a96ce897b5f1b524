"""Thresholds (23)-(26), d_max (31)-(33), N from (27), check (28): the paper's values."""

from __future__ import annotations

import math

import pytest

from vsmpc.horizon import report, resolve
from vsmpc.scenario import paper_scenario
from vsmpc.uncertainty import thresholds


def test_nmin_reference_values():
    th = thresholds(paper_scenario())
    # Nmin_1 = 0.08² / (9·0.04²·(0.07² + 0.09²)), Nmin_2 with 0.08; Nmin_0 = min
    assert th.n_min[1] == pytest.approx(34.188, abs=5e-4)
    assert th.n_min[2] == pytest.approx(39.331, abs=5e-4)
    assert th.n_min[0] == th.n_min[1]


def test_pmax_reference_values():
    th = thresholds(paper_scenario())
    sig = [0.07, 0.09, 0.08]
    for j in range(3):
        assert th.p_max[j] == pytest.approx(0.005**2 + th.n_min[j] * 0.04**2 * sig[j] ** 2, rel=1e-12)
    assert th.p_max[1] == pytest.approx(4.68077e-4, rel=1e-5)


def test_dmax_and_horizon():
    rep = report(paper_scenario())
    # numeric legs against (32), (33); sampling error <= 2 R (1 - cos(pi/1440)) ~ 1e-6 m
    assert rep.d_r == pytest.approx(0.4 + math.hypot(0.5, 0.4), abs=2e-6)
    assert rep.d_m == pytest.approx(0.7, abs=2e-6)
    assert (rep.leg_m.a, rep.leg_m.b) == (0, 2)  # the landmark's farthest robot is robot 2
    assert rep.leg_r is not None and (rep.leg_r.a, rep.leg_r.b) == (1, 2)
    assert rep.d_max_closed_form == pytest.approx(0.7 + 0.4 + math.hypot(0.5, 0.4), rel=1e-12)
    assert rep.d_max == pytest.approx(rep.d_max_closed_form, abs=4e-6)
    assert rep.d_max == pytest.approx(1.7403, abs=5e-5)
    assert rep.n_ratio == pytest.approx(21.754, abs=1e-3)
    assert rep.n_auto == 22
    assert resolve(paper_scenario().with_(horizon="auto")) == 22


def test_check_28_both_readings():
    rep = report(paper_scenario())
    assert not rep.printed_check  # 22 >= 34.19 is false: the printed (28) contradicts the paper
    assert rep.corrected_check  # 22 <= 34.19
    assert not report(paper_scenario().with_(horizon=40)).corrected_check
