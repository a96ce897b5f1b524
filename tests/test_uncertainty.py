"""Prediction (19), selection (20) and tolerances (22) on hand-made cases."""

from __future__ import annotations

import numpy as np

from vsmpc.problem import tolerances
from vsmpc.uncertainty import predict, propagate, select

P_MAX = np.array([1.0, 2.0, 3.0])


def test_select_largest_excess_when_some_exceed():
    assert select(np.array([1.5, 2.2, 3.1]), P_MAX) == 0  # excesses 0.5, 0.2, 0.1
    assert select(np.array([0.5, 2.9, 3.1]), P_MAX) == 1


def test_select_threshold_reached_exactly_counts_as_exceeded():
    assert select(np.array([0.1, 2.0, 0.2]), P_MAX) == 1  # p = p_max: excess 0 >= 0


def test_select_smallest_when_none_exceed():
    assert select(np.array([0.9, 0.3, 2.0]), P_MAX) == 1


def test_ties_go_to_lowest_index():
    assert select(np.array([0.3, 0.3, 0.3]), P_MAX) == 0
    assert select(np.array([0.2, 0.1, 0.1]), P_MAX) == 1
    assert select(np.array([1.5, 2.5, 3.5]), P_MAX) == 0  # equal excesses 0.5


def test_tolerances():
    assert list(tolerances(2, 3, -0.08, 2.0)) == [2.0, 2.0, -0.08]
    assert list(tolerances(0, 1, -0.08, 2.0)) == [-0.08]


def test_predict_literal_19_and_propagate_18():
    p = np.array([0.1, 0.2, 0.3])
    sig = np.array([1.0, 2.0, 3.0])
    seen = np.array([False, True, False])
    out = predict(p, seen, 5, 0.1, sig, 0.5)
    assert np.allclose(out, [0.1 + 5 * 0.01 * 1.0, 0.25, 0.3 + 5 * 0.01 * 9.0])
    assert np.allclose(propagate(p, 0.1, sig), p + 0.01 * sig**2)
