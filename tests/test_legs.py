"""Leg times from the camera model (issue 26): the double integrator's time-optimal flight, the paper's
camera's legs unchanged, and the look-ahead asking the model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vsmpc
from vsmpc.controllers.lookahead import LookaheadSelection
from vsmpc.controllers.routes import accel_legs, legs, stop_time
from vsmpc.models import camera_model

A, V = 8.0, 2.0


def simulate_stop(d: float, u: float, dt: float = 1e-4) -> float:
    """The bang-bang profile flown numerically: accelerate towards the goal (within V) while the
    stopping distance is short of it, else brake; the time until stopped at the goal."""
    x, v, t = 0.0, u, 0.0
    while t < 10.0:
        stop = v * abs(v) / (2 * A)  # signed: where it would stop from here braking hard
        a = A if x + stop < d else -A
        v = min(max(v + a * dt, -V), V)
        x += v * dt
        t += dt
        if abs(x - d) < 1e-3 and abs(v) < A * dt * 2:
            return t
    return math.inf


def test_rest_to_rest_is_the_textbook_formula():
    assert stop_time(0.3, 0.0, V, A) == pytest.approx(2 * math.sqrt(0.3 / A), rel=1e-15)
    assert stop_time(1.0, 0.0, V, A) == pytest.approx(1.0 / V + V / A, rel=1e-15)
    edge = V * V / A  # the two forms meet where the peak reaches V
    assert stop_time(edge, 0.0, V, A) == pytest.approx(2 * math.sqrt(edge / A), rel=1e-12)


@pytest.mark.parametrize(("d", "u"), [(0.3, 0.0), (0.3, 2.0), (0.3, -1.0), (0.05, 2.0), (1.2, 1.0), (0.6, -2.0)])
def test_stop_time_matches_the_profile_flown_numerically(d, u):
    assert stop_time(d, u, V, A) == pytest.approx(simulate_stop(d, u), abs=5e-3)


@settings(max_examples=200, deadline=None)
@given(d=st.floats(0.0, 5.0), u=st.floats(-V, V))
def test_stop_time_is_at_least_the_distance_over_the_speed_and_grows_with_distance(d, u):
    t = stop_time(d, u, V, A)
    assert t >= d / V - 1e-12 and t >= 0.0
    if u <= 0.0:  # (moving towards a goal it would overshoot, a farther goal can be quicker)
        assert stop_time(d + 0.1, u, V, A) >= t - 1e-12
    if u >= 0.0 and u * u / (2 * A) <= d:  # moving towards the goal, able to stop on it: never slower than from rest
        assert t <= stop_time(d, 0.0, V, A) + 1e-12


def test_the_paper_camera_s_legs_are_the_first_version_s_bit_for_bit():
    s = vsmpc.paper_scenario()
    rng = np.random.default_rng(3)
    here, places = rng.uniform(0, 1, 2), rng.uniform(0, 1, (3, 2))
    half = np.array([0.08, 0.08])
    step = s.tau * np.minimum(-np.array(s.camera.velocity_min), np.array(s.camera.velocity_max))
    first, between = camera_model(s).leg_steps(here, places, half, 1.0, {})
    ref_first, ref_between = legs(here, places, half, step, 1.0)
    assert np.array_equal(first, ref_first) and np.array_equal(between, ref_between)


def test_the_double_integrator_s_legs_are_longer_and_use_its_velocity():
    s = vsmpc.load("agile-uav")
    cam = camera_model(s)
    here, places, half = np.zeros(2), np.array([[0.38, 0.0], [0.0, 0.0]]), np.array([0.08, 0.08])
    first, between = cam.leg_steps(here, places, half, 0.0, {"camera_velocity": np.zeros(2)})
    assert first[0] == pytest.approx(2 * math.sqrt(0.3 / A) / s.tau)  # 9.7 steps, where 0.3 / 0.08 = 3.75
    assert first[1] == 0.0 and between[1, 0] == pytest.approx(first[0])
    towards, _ = cam.leg_steps(here, places, half, 0.0, {"camera_velocity": np.array([1.0, 0.0])})
    away, _ = cam.leg_steps(here, places, half, 0.0, {"camera_velocity": np.array([-1.0, 0.0])})
    assert towards[0] < first[0] < away[0]
    direct = accel_legs(here, np.zeros(2), places, half, np.full(2, V), np.full(2, A), s.tau, 0.0)
    assert np.array_equal(direct[0], first)


def test_the_lookahead_asks_the_camera_model_and_its_settle():
    assert LookaheadSelection(vsmpc.paper_scenario()).settle == 1.0
    agile = LookaheadSelection(vsmpc.load("agile-uav"))
    assert agile.settle == camera_model(vsmpc.load("agile-uav")).settle_steps == 5.0
    assert LookaheadSelection(vsmpc.load("agile-uav"), settle=2.0).settle == 2.0


def test_the_search_budget_leaves_a_search_only_when_it_costs_a_deadline_it_can_keep():
    from vsmpc.controllers.routes import permutation_table, search_budget

    perms, counts = permutation_table(5)
    between = np.full((3, 3), 2.0)
    first = np.array([3.0, 2.0, 3.0])
    deadline = np.array([10.0, 100.0, 40.0])  # the landmark (0) first
    assert search_budget(1, 4.0, deadline, first, between, perms, counts, 5) == 1  # the search ends in time
    assert search_budget(1, 50.0, deadline, first, between, perms, counts, 5) == 0  # it would cost the landmark
    late = np.array([10.0, 100.0, 4.0])  # robot 2 (target 2) first, then the landmark, then search again
    assert search_budget(1, 50.0, late, first, between, perms, counts, 5) == 2
    soon = np.array([10.0, 30.0, 40.0])  # leaving would cost the searched robot itself (a whole search again)
    assert search_budget(1, 50.0, soon, first, between, perms, counts, 5) == 1
    tight = np.array([1.0, 100.0, 40.0])  # not even leaving now keeps the landmark: search on
    assert search_budget(1, 50.0, tight, first, between, perms, counts, 5) == 1
    assert search_budget(0, 50.0, np.array([1.0]), first[:1], between[:1, :1], perms, counts, 5) == 0


def test_the_search_budget_is_the_same_in_both_engines_on_a_searching_run():
    """crowd with look-ahead + search: the compiled loop and the Python loop fly the same run (the budget's
    kernel is shared), and the Python policy is attached to the controller's search."""
    import dataclasses

    from vsmpc.closed_loop import ClosedLoop

    s0 = vsmpc.load("crowd")
    s = s0.with_(controller=dataclasses.replace(s0.controller, selection="lookahead", search=True))
    logs = []
    for engine in ("compiled", "python"):
        loop = ClosedLoop(s, seed=5, steps=150, engine=engine)
        loop.reset(seed=5)
        loop.run()
        logs.append(loop.log())
        if engine == "python":
            assert loop.controller.selection.search is loop.controller.search
            assert loop.controller.selection.cell_steps > 0
    for name in ("selected", "search", "u_camera", "camera"):
        assert np.array_equal(logs[0][name], logs[1][name]), name


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.sampled_from([0.0, -0.0, 1.0, math.inf, -math.inf, math.nan]),
            st.floats(-1e3, 1e3).map(lambda x: round(x, 1)),
        ),
        min_size=1,
        max_size=70,
    )
)
def test_the_compiled_stable_order_is_numpy_s_stable_argsort(values: list[float]) -> None:
    """Ties, signed zeros, infinities and NaN (last) included: a stable sort's order is unique."""
    from vsmpc.controllers.routes import stable_order

    v = np.array(values)
    out, tmp = np.empty(v.size, dtype=np.int64), np.empty(v.size, dtype=np.int64)
    stable_order(v, out, tmp)
    assert np.array_equal(out, np.argsort(v, kind="stable"))


@pytest.mark.parametrize("seed", range(8))
def test_the_orders_and_the_search_budget_into_workspaces_are_the_allocating_ones(seed: int) -> None:
    """deadline_orders (NumPy's stable argsort, as the Python look-ahead builds its orders) against orders_into
    in reused workspaces larger than the call's, and search_budget against search_budget_into."""
    from vsmpc.controllers.routes import (
        deadline_orders,
        orders_into,
        permutation_table,
        search_budget,
        search_budget_into,
    )
    from vsmpc.engine.policies import lookahead_workspace

    rng = np.random.default_rng(seed)
    perms, counts = permutation_table(4)
    vec, mat, work, orders = lookahead_workspace(12, perms)
    for _ in range(20):
        n = int(rng.integers(1, 10))
        deadline = rng.choice([1.0, 2.0, 5.0, math.inf, -3.0], n) if seed % 2 else rng.normal(30, 20, n)
        exclude = int(rng.integers(-1, n))
        by = np.argsort(deadline, kind="stable")
        by = by[by != exclude]
        h = min(4, by.size)
        expected = np.array([[*by[list(p)], *by[h:]] for p in perms[h, : counts[h], :h]], dtype=np.int64)
        got = deadline_orders(deadline, exclude, perms, counts, 4)
        assert np.array_equal(got.reshape(expected.shape), expected)
        count = orders_into(deadline, exclude, perms, counts, 4, work, orders)
        assert np.array_equal(orders[:count, : by.size].reshape(expected.shape), expected)
        first, between = rng.uniform(1, 9, n), rng.uniform(1, 9, (n, n))
        current, left = int(rng.integers(n)), float(rng.uniform(0, 40))
        assert search_budget(current, left, deadline, first, between, perms, counts, 4) == search_budget_into(
            current, left, deadline, first, between, perms, counts, 4, vec[2:], mat[1], work, orders
        )
