"""Fleets of cameras and landmarks (vsmpc.fleet): a fleet of one is the paper, the file format, the estimators'
invariants, the assignments, the CLI."""

from __future__ import annotations

import dataclasses
import json
import tomllib

import numpy as np
import pytest

from vsmpc import ClosedLoop, paper_scenario
from vsmpc.cli import main
from vsmpc.errors import InputError
from vsmpc.fleet.assignment import ASSIGNMENTS, partition
from vsmpc.fleet.estimation import fleet_thresholds
from vsmpc.fleet.file import dumps, from_dict, load, to_dict
from vsmpc.fleet.log import closest_approach, fleet_metrics, read_fleet_run
from vsmpc.fleet.loop import FleetLoop
from vsmpc.fleet.scenario import FleetScenario
from vsmpc.fleet.world import draw_fleet_noise
from vsmpc.noise import draw_noise
from vsmpc.scenario_file import fleet_names
from vsmpc.scenario_file import to_dict as single_to_dict
from vsmpc.uncertainty import thresholds

PAIRS = {  # single-camera array -> (fleet array, how to take camera 0 of it)
    "camera": ("cameras", lambda a: a[:, 0]),
    "camera_model": ("cameras_model", lambda a: a[:, 0]),
    "u_camera": ("u_cameras", lambda a: a[:, 0]),
    "robots": ("robots", lambda a: a),
    "robots_model": ("robots_model", lambda a: a),
    "uncertainty": ("uncertainty", lambda a: a),
    "uncertainty_predicted": ("uncertainty_predicted", lambda a: a[:, 0]),
    "selected": ("assigned", lambda a: a[:, 0]),
    "robots_nominal": ("robots_nominal", lambda a: a),
    "threshold": ("threshold", lambda a: a),
}


def one(s=None) -> FleetScenario:
    s = s or paper_scenario()
    return FleetScenario(s, (s.camera,), (s.sensor,), (s.landmark,))


@pytest.mark.parametrize("solver", ["dp", "qp"])
@pytest.mark.parametrize("horizon", [1, 22])
@pytest.mark.parametrize("seed", [0, 3])
def test_a_fleet_of_one_is_the_paper_bit_for_bit(solver, horizon, seed):
    s = paper_scenario()
    single = ClosedLoop(s, horizon=horizon, solver=solver, seed=seed, engine="python")
    single.run()
    a = single.log().arrays
    b = FleetLoop(one(s), horizon=horizon, solver=solver, seed=seed).run().arrays
    for name, (other, take) in PAIRS.items():
        assert np.array_equal(a[name], take(b[other])), name
    assert np.array_equal(a["seen"][:, 0], b["seen_landmarks"][:, 0, 0])
    assert np.array_equal(a["seen"][:, 1:], b["seen_robots"][:, 0])
    assert np.array_equal(a["measurement"][:, 0], b["measurement_landmarks"][:, 0, 0])


def test_a_fleet_of_one_on_a_packaged_scenario_with_lookahead_and_search_is_the_single_camera():
    from vsmpc.scenario_file import load as load_single

    s = load_single("crowd")
    s = s.with_(controller=dataclasses.replace(s.controller, selection="lookahead", search=True))
    single = ClosedLoop(s, seed=1, engine="python")
    single.run()
    a = single.log().arrays
    b = FleetLoop(one(s), seed=1, assignment="lookahead").run().arrays
    for name in ("camera", "robots_model", "selected", "uncertainty"):
        other, take = PAIRS[name]
        assert np.array_equal(a[name], take(b[other])), name
    assert np.array_equal(a["search"], b["search"][:, 0])


def test_the_fleet_noise_starts_with_the_single_cameras_draws():
    n = draw_fleet_noise(7, 50, 3, 4, 2)
    s = draw_noise(7, 50, 4)
    assert np.array_equal(n.cameras[:, 0], s.camera) and np.array_equal(n.robots, s.robots)
    assert np.array_equal(n.landmark_measurements[:, 0, 0], s.measurements[:, 0])
    assert np.array_equal(n.robot_measurements[:, 0], s.measurements[:, 1:])
    assert n.cameras.shape == (50, 3, 2) and n.landmark_measurements.shape == (50, 3, 2, 2)


def test_a_file_with_one_camera_and_one_landmark_reads_as_the_plain_scenario():
    d = single_to_dict(paper_scenario())
    cam, sensor, lm = d.pop("camera"), d.pop("sensor"), d.pop("landmark")
    d["cameras"] = [{**cam, "sensor": sensor}]
    d["landmarks"] = [lm]
    assert from_dict(d, "paper") == paper_scenario()


@pytest.mark.parametrize("name", ["two-uavs", "fleet", "corridor"])
def test_packaged_fleets_read_back_equal(name, tmp_path):
    f = load(name)
    assert isinstance(f, FleetScenario) and name in fleet_names()
    assert from_dict(to_dict(f), f.name) == f
    p = tmp_path / "f.toml"
    p.write_text(dumps(f))
    assert load(p) == f
    assert tomllib.loads(dumps(f))["cameras"][0]["sensor"]["fov_max"] == list(f.sensors[0].fov_max)


def test_fleet_thresholds_of_one_camera_are_the_papers():
    s = paper_scenario()
    p_cam, p_rob, n_min = fleet_thresholds(one(s))
    th = thresholds(s)
    assert np.array_equal(np.concatenate([p_cam, p_rob]), th.p_max)
    assert np.array_equal(n_min[0], th.n_min)


def test_robot_thresholds_use_the_noisiest_camera():
    f = load("two-uavs")
    loud = f.cameras[1].__class__(**{**f.cameras[1].__dict__, "sigma": 0.2})
    g = f.with_(cameras=(f.cameras[0], loud))
    _, p_quiet, _ = fleet_thresholds(f)
    _, p_loud, n = fleet_thresholds(g)
    assert np.all(p_loud < p_quiet)  # Nmin_i over the noisier camera
    assert n[0, 0] > n[1, 0]  # each camera's own Nmin_0 over its own sigma


def _run(name="two-uavs", **kw):
    kw.setdefault("steps", 150)
    return FleetLoop(load(name), **kw).run()


def test_corrections_only_where_a_camera_sees_and_through_that_cameras_model():
    log = _run("fleet", steps=200, assignment="paper")
    a = log.arrays
    s2 = np.array([s.sigma for s in log.fleet.sensors]) ** 2
    nc = log.fleet.n_cameras
    unc = a["uncertainty"]
    for k in range(1, a["t"].size):
        for i in range(log.fleet.n_robots):
            seen = a["seen_robots"][k, :, i]
            if seen.any():
                p_cam = a["uncertainty"][k, :nc]
                c = int(np.argmin(np.where(seen, p_cam, np.inf)))
                expect = a["measurement_robots"][k, c, i] + a["cameras_model"][k, c]
                assert np.array_equal(a["robots_model"][k, i], expect)
                assert unc[k, nc + i] == s2[c]
            else:
                assert unc[k, nc + i] > unc[k - 1, nc + i]  # grows (18) while no camera sees it
        for c in range(nc):
            if not a["seen_landmarks"][k, c].any():
                assert unc[k, c] > unc[k - 1, c]


def test_the_paper_assignment_never_gives_one_robot_to_two_cameras():
    a = _run("fleet", steps=150, assignment="paper").arrays["assigned"]
    for row in a:
        robots = row[row > 0]
        assert robots.size == np.unique(robots).size


@pytest.mark.parametrize("assignment", ["round-robin", "lookahead"])
def test_partitioned_assignments_keep_each_camera_on_its_share(assignment):
    log = _run("fleet", steps=150, assignment=assignment)
    shares = log.shares
    assert sorted(i for s in shares for i in s) == list(range(log.fleet.n_robots))
    for c, share in enumerate(shares):
        flown = set(log.arrays["assigned"][:, c].tolist())
        assert flown <= {0, *(i + 1 for i in share)}


def test_partition_is_balanced_and_deterministic():
    f = load("fleet")
    desired = FleetLoop(f, steps=5).desired
    a, b = partition(f, desired), partition(f, desired)
    assert a == b and all(len(s) == 5 for s in a)


def test_camera_landmark_need_flies_to_the_nearest_landmark_viewpoint():
    log = _run("corridor", steps=300, assignment="lookahead")
    a = log.arrays
    used = a["landmark_used"]
    assert len(np.unique(used[:, 0])) >= 1 and set(np.unique(used).tolist()) <= set(range(log.fleet.n_landmarks))
    seen_l = a["seen_landmarks"]  # a landmark a camera corrects itself on is one it can see: near its path
    for k, c in zip(*np.nonzero(seen_l.any(axis=2)), strict=True):
        lm = int(np.argmax(seen_l[k, c]))
        assert np.abs(a["cameras"][k, c] - a["landmarks"][lm]).max() < 0.2


@pytest.mark.parametrize("start", [None, 1e-10])
def test_kalman_fleet_of_one_matches_the_single_camera_filter(start):
    s = paper_scenario().with_(estimator=paper_scenario().estimator.__class__(kind="kalman", start_variance=start))
    single = ClosedLoop(s, seed=2, engine="python")
    single.run()
    a = single.log().arrays
    b = FleetLoop(one(s), seed=2).run().arrays
    assert np.array_equal(a["selected"], b["assigned"][:, 0])
    np.testing.assert_allclose(b["uncertainty"], a["uncertainty"], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(b["robots_model"], a["robots_model"], rtol=0, atol=1e-12)


def test_the_fleet_filter_starts_from_the_start_variance():
    f = load("fleet")
    f = f.with_(estimator=dataclasses.replace(f.estimator, kind="kalman", start_variance=2e-9))
    est = FleetLoop(f, steps=3).estimator
    n = f.n_cameras + f.n_robots
    est.reset()
    assert np.array_equal(est.P, 2e-9 * np.eye(n))
    assert load("fleet").estimator.start_variance == 1e-10  # the packaged fleets' exact start
    unset = f.with_(estimator=dataclasses.replace(f.estimator, start_variance=None))
    default = FleetLoop(unset, steps=3).estimator
    default.reset()
    assert np.array_equal(default.P, np.diag(np.full(n, 0.005**2)))  # the paper's σ_s² (every camera's 0.005)


def test_closest_approach_and_metrics():
    cams = np.zeros((3, 3, 2))
    cams[:, 1, 0] = [5.0, 1.0, 3.0]
    cams[:, 2, 0] = [9.0, 9.0, 9.0]
    assert closest_approach(cams) == (1.0, 1, 0, 1)
    m = fleet_metrics(_run(steps=60))
    assert set(m) >= {"strict", "held", "success", "camera_distance", "closest_approach"}
    assert len(m["camera_distance"]) == 2 and m["closest_approach"]["distance"] >= 0


def test_step_overrides_are_checked():
    loop = FleetLoop(load("two-uavs"), steps=5)
    for bad in (3, "ab", [1], [1, 99], [1, -1], [1.5, 0], None.__class__):
        with pytest.raises(InputError):
            loop.step(targets=bad)
    assert loop.step(targets=[0, 3]) == [0, 3]


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_every_assignment_runs_a_fleet_with_kalman(assignment):
    f = load("two-uavs")
    log = FleetLoop(f, steps=60, assignment=assignment, estimator="kalman").run()
    assert np.isfinite(log.arrays["uncertainty"]).all() and log.estimator == "kalman"


def test_cli_runs_a_fleet_and_writes_a_fleet_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "two-uavs", "--steps", "40", "--seed", "4", "--out", str(out), "--no-figures", "--quiet"]
    assert main(argv) == 0
    doc = json.loads((out / "summary.json").read_text())
    assert doc["fleet"]["cameras"] == 2 and doc["assignment"] == "lookahead" and doc["seed"] == 4
    log = read_fleet_run(out)
    ref = FleetLoop(load("two-uavs"), seed=4, steps=40).run()
    for key, value in ref.arrays.items():
        if key != "solve_time":
            assert np.array_equal(log.arrays[key], value), key
    assert main(argv) == 2  # an existing folder without --force
    assert "exists" in capsys.readouterr().err
    assert main(["run", "two-uavs", "--steps", "20", "--out", str(tmp_path / "p"), "--selection", "paper"]) == 0
    text = capsys.readouterr().out
    assert "assignment = paper" in text and "closest approach between cameras" in text


def test_cli_horizon_prints_every_camera(capsys):
    assert main(["horizon", "fleet"]) == 0
    out = capsys.readouterr().out
    assert all(f"camera {c}" in out for c in range(1, 5)) and "robot 20" in out


@pytest.mark.slow  # figures and an animation of two runs: ~6 s idle, 13 s on a loaded machine
def test_plot_animate_compare_and_replay_work_on_fleet_run_folders(tmp_path, capsys):
    import vsmpc

    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", "two-uavs", "--steps", "30", "--out", str(a), "--quiet"]) == 0
    assert {p.name for p in a.iterdir()} >= {"run.npz", "summary.json", "figure.png", "top_view.png", "assignment.png"}
    argv = ["run", "two-uavs", "--steps", "30", "--out", str(b), "--quiet", "--no-figures", "--estimator", "kalman"]
    assert main(argv) == 0
    assert main(["plot", str(b)]) == 0 and (b / "assignment.png").exists()
    assert main(["animate", str(b), "--stride", "3"]) == 0 and (b / "animation.gif").exists()
    assert main(["animate", str(b), "--out", str(tmp_path / "x.mp4")]) == 2  # a fleet: GIF only
    out = tmp_path / "cmp.png"
    assert main(["compare", str(a), str(b), "--out", str(out)]) == 0 and out.exists()
    capsys.readouterr()
    single = tmp_path / "single"
    assert main(["run", "paper", "--steps", "20", "--out", str(single), "--quiet", "--no-figures"]) == 0
    assert main(["compare", str(a), str(single), "--out", str(tmp_path / "c2.png")]) == 2
    assert "not one of each" in capsys.readouterr().err
    for folder in (a, b):  # the agent answers the logged measurements with the run's commands, bit for bit
        assert vsmpc.replay(folder).differences() == []


def test_replay_of_a_fleet_log_finds_a_changed_command():
    from vsmpc.fleet.loop import replay_fleet

    log = FleetLoop(load("two-uavs"), seed=1, steps=60).run()
    assert replay_fleet(log).differences() == []
    log.arrays["u_cameras"] = log.arrays["u_cameras"].copy()
    log.arrays["u_cameras"][10, 1, 0] += 1e-9
    assert replay_fleet(log).differences() == ["u_cameras"]


def test_the_lookahead_plans_a_landmark_need_with_the_landmark_the_camera_then_flies_to():
    """Each time a camera takes its landmark need, its legs were planned to the landmark it then flies to (the
    nearest one at that step; before this was fixed, 2 of fleet's 12 on seed 0 were planned to another)."""
    loop = FleetLoop(load("fleet"), seed=0, assignment="lookahead")
    took, before = 0, [-1] * loop.fleet.n_cameras
    while not loop.done:
        chosen = loop.step()
        for c, j in enumerate(chosen):
            if j == 0 and before[c] != 0:
                took += 1
                planned = loop.assignment.policies[c].views.landmark  # the viewpoint its legs were planned with
                assert np.array_equal(planned, loop.assignment.own[c][loop.landmark[c]].landmark)
        before = chosen
    assert took >= 10


def test_the_fleet_memory_estimate_bounds_what_a_run_holds():
    from vsmpc.fleet.scenario import fleet_run_memory

    f = load("fleet")
    loop = FleetLoop(f, steps=200)
    log = loop.run()
    held = sum(a.nbytes for a in log.arrays.values()) + sum(a.nbytes for a in loop._log.values())
    held += sum(a.nbytes for a in dataclasses.astuple(loop.noise) if isinstance(a, np.ndarray))
    need = fleet_run_memory(f, 200, loop.horizon)
    assert held <= need <= 4 * held, (held, need)
    with pytest.raises(InputError, match=r"simulation\.steps.*4 cameras, 20 robots"):
        FleetLoop(f, steps=400_000)
