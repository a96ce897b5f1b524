"""Scheduling beyond rule (20): the look-ahead policy, the search on a miss, their settings."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import vsmpc
from vsmpc.cli import main
from vsmpc.controllers import LookaheadSelection, Observation
from vsmpc.controllers.lookahead import transit_steps
from vsmpc.controllers.search import Search, square_rings
from vsmpc.errors import InputError
from vsmpc.noise import draw_noise
from vsmpc.results import metrics
from vsmpc.scenario_file import from_dict, load, to_dict
from vsmpc.sweep.spec import apply_set


def _obs(camera, robots, seen, p=None, k=0) -> Observation:
    n = len(seen)
    p = np.full(n, 1e-4) if p is None else np.asarray(p, dtype=float)
    return Observation(
        k,
        np.asarray(camera, dtype=float),
        np.asarray(robots, dtype=float),
        p,
        p,
        np.full(n, 5e-4),
        np.asarray(seen, dtype=bool),
        np.zeros((22, n - 1, 2)),
    )


def test_square_rings_are_rings_nearest_cells_first():
    one = square_rings(1)
    assert len(one) == 8 and set(map(tuple, one)) == {(x, y) for x in (-1, 0, 1) for y in (-1, 0, 1)} - {(0, 0)}
    assert np.all(np.abs(one[:4]).sum(axis=1) == 1)  # the four edge neighbours before the corners
    two = square_rings(2)
    assert len(two) == 24 and np.all(np.abs(two[8:]).max(axis=1) == 2)


def test_search_starts_after_m_steps_on_the_model_and_walks_the_cells():
    s = vsmpc.paper_scenario()
    search = Search(s, after=3)
    robots = np.array([[0.5, 0.7], [1.0, 0.7]])
    on = robots[0]  # the camera model where robot 1 would be seen (centred field of view)
    seen = [False, False, False]
    offsets = [search.offset(_obs(on, robots, seen), 1) for _ in range(3)]
    assert offsets[:2] == [None, None] and offsets[2] is not None and search.phases == 1
    first = offsets[2]
    assert np.allclose(first, square_rings(1)[0] * search.cell)
    # the camera reaches the first cell: the next one is asked for
    nxt = search.offset(_obs(on + first, robots, seen), 1)
    assert nxt is not None and np.allclose(nxt, square_rings(1)[1] * search.cell)
    # seen: the search ends and forgets its state
    assert search.offset(_obs(on + first, robots, [False, True, False]), 1) is None and not search.active
    # away from the model, nothing starts
    far = Search(s, after=1)
    assert far.offset(_obs([0.0, 0.0], robots, seen), 1) is None and not far.active


def test_search_ring_one_sees_just_beyond_the_edge_and_near_the_model():
    """Why the cells are 0.6 fields of view apart: a missed target lies just beyond the view's edge,
    or near the model when the camera sat off-centre; some cell of ring 1 sees either. Cells 0.9
    apart (the first version) leave a target 0.3 half-views off the model unseen by ring 1."""
    s = vsmpc.paper_scenario()
    for spacing, near_seen in ((0.6, True), (0.9, False)):
        search = Search(s, spacing=spacing)
        h = search.half_view
        assert np.allclose(search.cell, spacing * 2 * h)
        cells = square_rings(1) * search.cell
        for along in (0.3, 1.1, 1.9):
            for axis in (0, 1):
                target = np.zeros(2)
                target[axis] = along * h[axis]
                seen = bool(np.any(np.all(np.abs(cells - target) <= h, axis=1)))
                assert seen == (near_seen or along > 0.5), (spacing, along, axis)
    # the rings of the default spacing overlap: no offset within ring 2 is missed on an axis
    search = Search(s)
    cells = square_rings(2) * search.cell
    for along in np.linspace(0.0, 3.4, 35):
        target = np.array([along * search.half_view[0], 0.0])
        assert np.any(np.all(np.abs(cells - target) <= search.half_view + 1e-12, axis=1)) or along <= 1.0


def test_search_shifts_only_what_the_mpc_aims_at():
    obs = _obs([0.7, 0.6], [[0.5, 0.7], [1.0, 0.7]], [False, False, False])
    off = np.array([0.1, -0.2])
    r = Search.shifted(obs, 2, off)
    assert np.allclose(r.robots_model[1], [1.1, 0.5]) and np.array_equal(r.robots_model[0], obs.robots_model[0])
    assert np.allclose(obs.robots_model[1], [1.0, 0.7])  # the loop's observation is untouched
    lm = Search.shifted(obs, 0, off)
    assert np.allclose(lm.camera_model, [0.6, 0.8])


def test_a_robot_that_jumped_is_found_by_the_search_and_not_without_it():
    """Robot 1 is pushed 0.25 m off its model at step 60 (a huge noise draw); the model does not
    know. Without the search the camera waits on the model; with it, it finds the robot."""
    s = vsmpc.paper_scenario()
    noise = draw_noise(0, s.steps, s.n_robots)
    robots = noise.robots.copy()
    robots[60, 0] = [0.25 / (s.tau * s.robots[0].sigma), 0.0]
    noise = dataclasses.replace(noise, robots=robots)
    runs = {}
    for search in (False, True):
        sc = s.with_(controller=dataclasses.replace(s.controller, search=search))
        runs[search] = vsmpc.simulate(sc, noise=noise, selection="round-robin")
    seen_after = {k: np.flatnonzero(v["seen"][61:, 1]) for k, v in runs.items()}
    assert runs[True]["search"].any() and not runs[False]["search"].any()
    assert seen_after[True].size and (not seen_after[False].size or seen_after[True][0] < seen_after[False][0])
    m = metrics(runs[True])
    assert m["search_phases"] >= 1 and m["search_steps"] >= m["search_phases"]


def test_lookahead_meets_the_deadlines_where_rule_20_does_not():
    """three-robots, seeds 300-309 (not used for tuning): the look-ahead policy is strict in every
    run and flies less than round-robin; rule (20) is not strict in most."""
    s = load("three-robots")
    la = [metrics(vsmpc.simulate(s, seed=seed, selection="lookahead")) for seed in range(300, 310)]
    rr = [metrics(vsmpc.simulate(s, seed=seed, controller="round-robin")) for seed in range(300, 310)]
    paper = [metrics(vsmpc.simulate(s, seed=seed)) for seed in range(300, 310)]
    assert sum(m["strict"] for m in la) >= 9 and sum(m["strict"] for m in paper) <= 8
    assert np.median([m["camera_distance"] for m in la]) < np.median([m["camera_distance"] for m in rr])


def test_lookahead_keeps_its_target_until_seen():
    s = vsmpc.paper_scenario()
    policy = LookaheadSelection(s)
    robots = np.array([[0.5, 0.7], [1.0, 0.7]])
    j = policy.select(_obs([0.7, 0.6], robots, [False, False, False], p=[2.5e-5, 3e-4, 2.5e-5]))
    assert policy.select(_obs([0.7, 0.6], robots, [False, False, False], p=[2.9e-4, 2.5e-5, 2.5e-5])) == j


def test_transit_steps_from_a_log():
    sel = np.array([0, 0, 1, 1, 1, 2, 2])
    seen = np.zeros((7, 3), dtype=bool)
    seen[4, 1] = seen[5, 2] = True
    assert transit_steps(sel, seen) == [2, 0]


def test_controller_table_in_scenario_files_and_its_errors():
    d = to_dict(vsmpc.paper_scenario())
    assert d["controller"] == {"selection": "paper", "search": False, "search_after": 2, "search_spacing": 0.6}
    d["controller"] = {"selection": "lookahead", "search": True}
    s = from_dict(d)
    assert s.controller.selection == "lookahead" and s.controller.search
    loop = vsmpc.ClosedLoop(s, steps=3)
    assert loop.controller.selection.name == "lookahead" and loop.controller.search is not None
    assert np.allclose(loop.controller.search.cell, 0.6 * 0.16)  # the default spacing, paper's 0.16 m view
    wide = apply_set(s, "controller.search_spacing", 0.9)  # a sweep axis, as --set controller.search_spacing=...
    assert np.allclose(vsmpc.ClosedLoop(wide, steps=3).controller.search.cell, 0.9 * 0.16)
    for bad, field in (
        ({"selection": "tsp"}, "controller.selection"),
        ({"search": "yes"}, "controller.search"),
        ({"search_after": 0}, "controller.search_after"),
        ({"search_spacing": 1.5}, "controller.search_spacing"),
        ({"search_spacing": 0.0}, "controller.search_spacing"),
    ):
        d["controller"] = bad
        with pytest.raises(InputError, match=field.replace(".", r"\.")):
            from_dict(d)


def test_defaults_are_the_paper_controller():
    s = vsmpc.paper_scenario()
    loop = vsmpc.ClosedLoop(s, steps=3)
    assert loop.controller.selection.name == "paper" and loop.controller.search is None
    log = vsmpc.simulate(s, steps=40)
    assert not log["search"].any()


def test_run_and_sweep_take_selection_and_search(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(
            [
                "run",
                "--selection",
                "lookahead",
                "--search",
                "on",
                "--steps",
                "40",
                "--out",
                str(out),
                "--no-figures",
                "--quiet",
            ]
        )
        == 0
    )
    doc = json.loads((out / "summary.json").read_text())
    assert doc["scenario"]["controller"]["selection"] == "lookahead" and doc["scenario"]["controller"]["search"]
    assert "search_phases" in doc["metrics"]
    assert main(["run", "--selection", "lookahead", "--controller", "round-robin", "--out", str(tmp_path / "x")]) == 2
    assert "applies to the MPC controller" in capsys.readouterr().err
    sweep = tmp_path / "sweep"
    assert (
        main(
            [
                "sweep",
                "--seeds",
                "0:2",
                "--steps",
                "30",
                "--selection",
                "paper,lookahead",
                "--search",
                "off,on",
                "--workers",
                "1",
                "--quiet",
                "--out",
                str(sweep),
            ]
        )
        == 0
    )
    rows = [json.loads(line) for line in (sweep / "results.jsonl").read_text().splitlines()]
    cells = {(r["cell"]["controller.selection"], r["cell"]["controller.search"]) for r in rows}
    assert cells == {("paper", False), ("paper", True), ("lookahead", False), ("lookahead", True)}
    assert main(["sweep", "--seeds", "0:2", "--search", "maybe", "--out", str(tmp_path / "y")]) == 2
    assert (
        main(
            [
                "sweep",
                "--seeds",
                "0:2",
                "--selection",
                "paper",
                "--set",
                "controller.selection=lookahead",
                "--out",
                str(tmp_path / "z"),
            ]
        )
        == 2
    )
    assert not (tmp_path / "y").exists() and not (tmp_path / "z").exists()


def test_scenario_toml_documents_the_controller_table():
    text = (Path(__file__).parents[1] / "scenarios" / "paper.toml").read_text()
    assert "[controller]" in text and "lookahead" in text and "search" in text


def test_search_tries_first_where_it_last_found_a_robot():
    """Misses share a cause: the next search of a robot starts at the offset the last one found."""
    s = vsmpc.paper_scenario()
    robots = np.array([[0.5, 0.7], [1.0, 0.7]])
    for learn in (True, False):
        search = Search(s, after=1, learn=learn)
        unseen = [False, False, False]
        assert search.offset(_obs(robots[0], robots, unseen), 1) is not None  # search 1 begins
        jump = np.array([0.03, -0.09])  # robot 1 seen: its model jumps there
        moved = robots.copy()
        moved[0] += jump
        assert search.offset(_obs(robots[0] + [0.1, 0.0], moved, [False, True, False]), 1) is None
        # later robot 2 is missed: its search starts at the learnt offset, then walks the rings
        first = search.offset(_obs(moved[1], moved, unseen), 2)
        if learn:
            assert np.allclose(search.found, jump) and np.allclose(first, jump)
        else:
            assert search.found is None and np.allclose(first, square_rings(1)[0] * search.cell)
        # the landmark's search never uses it (its model does not jump)
        lm = Search(s, after=1, learn=learn)
        lm.found = jump
        cell = lm.offset(_obs(np.array(s.landmark), moved, unseen), 0)
        assert np.allclose(cell, square_rings(1)[0] * lm.cell)


def test_lookahead_takes_the_estimators_own_growth():
    """The deadlines use the growth of the estimator's uncertainty: τ²σ_j² for the paper's (bit for bit
    the look-ahead's own), τ²(σ_c² + σ_i²) for the Kalman filter's relative variances. With the paper's
    growth the Kalman runs of `crowd` were strict in 0 of 100 tuning seeds."""
    s = load("crowd")
    for est in ("paper", "kalman"):
        loop = vsmpc.ClosedLoop(s, seed=0, estimator=est, steps=5)
        assert np.array_equal(loop.observation.uncertainty_growth, loop.estimator.growth)
    policy = LookaheadSelection(s)
    paper = vsmpc.ClosedLoop(s, seed=0, steps=5)
    assert np.array_equal(policy.growth, paper.observation.uncertainty_growth)
    sc = s.with_(controller=dataclasses.replace(s.controller, selection="lookahead", search=True))
    for seed in (0, 1):
        assert metrics(vsmpc.simulate(sc, seed=seed, estimator="kalman"))["strict"]
