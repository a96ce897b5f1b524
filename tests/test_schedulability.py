"""The schedulability test (docs/interpretation.md §17): its bounds on scenarios whose answer is known."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from vsmpc import simulate
from vsmpc.cli import main
from vsmpc.horizon import report
from vsmpc.results import metrics
from vsmpc.scenario import EstimatorSettings, paper_scenario
from vsmpc.scenario_file import load, packaged_names
from vsmpc.schedulability import check, warning
from vsmpc.sweep import Sweep

FAR_APART = """\
# Two robots 3.2 m apart on small circles, the landmark halfway: the horizon rule (27)-(28) holds
# (N = 62 <= min Nmin_j = 62.39), yet no schedule revisits both robots in time.
name = "far-apart"

[simulation]
tau = 0.04
steps = 375
horizon = "auto"

[camera]
position = [0.5, 0.5]
velocity_min = [-2.0, -2.0]
velocity_max = [2.0, 2.0]
sigma = 0.05

[landmark]
position = [0.5, 0.5]

[sensor]
fov_min = [-0.08, -0.08]
fov_max = [0.08, 0.08]
sigma = 0.005

[tolerance]
delta_plus = 4.0
delta_minus = -0.08

[[robots]]
position = [-1.1, 0.45]
sigma = 0.068
gain = 1.0
[robots.trajectory]
kind = "circle"
centre = [-1.1, 0.5]
radius = 0.05
angular_speed = 1.0
phase = -1.5707963267948966

[[robots]]
position = [2.1, 0.55]
sigma = 0.068
gain = 1.0
[robots.trajectory]
kind = "circle"
centre = [2.1, 0.5]
radius = 0.05
angular_speed = 1.0
phase = 1.5707963267948966
"""


@pytest.fixture(scope="module")
def far_apart(tmp_path_factory):
    path = tmp_path_factory.mktemp("far") / "far-apart.toml"
    path.write_text(FAR_APART)
    return path


def with_selection(s, selection, search=False):
    return s.with_(controller=dataclasses.replace(s.controller, selection=selection, search=search))


def test_paper_is_schedulable():
    r = check(paper_scenario())
    assert r.estimator == "paper" and r.steps == 375
    # D_j = floor(Nmin_j) + 1 exactly: Nmin = 34.188, 34.188, 39.331 (docs/interpretation.md §5)
    assert r.deadline == r.deadline_low == (35.0, 35.0, 40.0)
    assert r.after_sighting == ((0.005**2,) * 3, (0.005**2,) * 3)
    assert r.necessary_holds and r.long_run_holds and r.violated == ""
    assert r.sufficient_holds and r.periodic and r.reason == ""
    assert sorted(r.cycle) == [0, 1, 2] and r.period == 27
    assert all(0 < g <= d for g, d in zip(r.gaps, r.deadline_low, strict=True))
    # the cycle's period is the sum of its legs' upper bounds
    legs = sum(r.leg_max[a][b] for a, b in zip(r.cycle, [*r.cycle[1:], r.cycle[0]], strict=True))
    assert legs == r.period
    assert all(r.leg_min[i][j] <= r.leg_max[i][j] for i in range(3) for j in range(3))
    assert warning(paper_scenario()) is None


def test_deadline_is_the_last_step_within_the_threshold():
    s = paper_scenario()
    r = check(s)
    g = np.array(r.growth)
    for j, d in enumerate(r.deadline):
        p = 0.005**2 + np.arange(int(d) + 1) * g[j]  # the logged p_j 0, 1, ... steps after a sighting
        assert p[int(d) - 1] <= r.thresholds[j] < p[int(d)]  # seen again D steps later: D − 1 unseen steps


def test_far_apart_is_refused_by_the_necessary_condition(far_apart):
    s = load(far_apart)
    rep = report(s)
    assert rep.corrected_check and rep.n_auto == 62  # the horizon rule has nothing against it
    r = check(s)
    assert not r.necessary_holds and not r.long_run_holds
    assert r.violated.startswith("pairwise bound: robot")
    assert r.leg_min[1][2] + r.leg_min[2][1] > min(r.deadline[1], r.deadline[2]) == 63
    assert not r.sufficient_holds and "missed" in r.reason
    assert "no schedule can keep every target" in (warning(s) or "")
    # in a run too short for both robots to need a second sighting, the pairwise bound does not bind
    short = check(s, steps=100)
    assert short.necessary_holds and not short.long_run_holds and "binds from 188 steps" in short.violated


def test_lower_legs_hold_in_real_runs(far_apart):
    """Every flight between two sightings of different targets takes at least the lower bound."""
    s = with_selection(load(far_apart), "lookahead")
    r = check(s)
    for seed in range(3):
        seen = simulate(s, seed=seed)["seen"]
        last = None
        for k in range(seen.shape[0]):
            for j in np.flatnonzero(seen[k]):
                if last is not None and last[0] != j:
                    assert k - last[1] >= r.leg_min[last[0]][j] - 1e-9
                last = (int(j), k)


def test_horizon_prints_the_schedulability(far_apart, capsys):
    assert main(["horizon"]) == 0
    text = capsys.readouterr().out
    assert "schedulability (docs/interpretation.md §17)" in text
    assert "necessary (if it fails, no policy is strict): holds" in text
    assert "a cycle for ever: robot 1 -> camera/landmark -> robot 2, period 27 steps" in text
    assert main(["horizon", str(far_apart)]) == 0
    text = capsys.readouterr().out
    assert "(28) corrected,   N <= min Nmin_j = 62.387: holds" in text
    assert "necessary (if it fails, no policy is strict): FAILS" in text and "violated: pairwise bound" in text
    assert "not shown schedulable (not a proof of infeasibility)" in text


def test_run_and_sweep_warn_once(far_apart, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(far_apart), "--steps", "200", "--out", str(out), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert err.count("no schedule can keep every target within its threshold") == 1
    assert main(["run", str(far_apart), "--steps", "100", "--out", str(tmp_path / "b"), "--no-figures"]) == 0
    assert "no schedule" not in capsys.readouterr().err  # a run too short for the bound to bind
    from vsmpc.cli.sweep import schedulability_warning

    s = load(far_apart)
    line = schedulability_warning(Sweep(scenario=s, seeds=(0,), sets=(("robots.0.sigma", (0.01, 0.068)),)))
    assert line is not None and line.startswith("in 2 of 2 cells (robots.0.sigma=0.01 first): no schedule")
    assert schedulability_warning(Sweep(scenario=paper_scenario(), seeds=(0,))) is None


@pytest.mark.parametrize("name", packaged_names())
def test_packaged_scenarios_pass_the_necessary_condition(name):
    r = check(load(name))
    assert r.necessary_holds and r.long_run_holds, r.violated
    n = len(r.deadline)
    assert all(r.leg_min[i][j] <= r.leg_max[i][j] for i in range(n) for j in range(n))


def test_a_schedule_of_the_run_keeps_every_deadline():
    """crowd has no cycle with the legs' bounds over the run, but a schedule of its 375 steps."""
    r = check(load("crowd"))
    assert r.sufficient_holds and not r.periodic and r.schedule
    for j, (d0, d) in enumerate(zip(r.first_deadline_low, r.deadline_low, strict=True)):
        times = [t for v, t in r.schedule if v == j]
        assert times and times[0] <= d0 and r.steps - times[-1] <= d
        assert all(b - a <= d for a, b in itertools.pairwise(times))
    assert all(b[1] > a[1] for a, b in itertools.pairwise(r.schedule))


def test_kalman_thresholds_and_altitude_widening(capsys):
    s = paper_scenario().with_(estimator=EstimatorSettings(kind="kalman"))
    r = check(s)
    assert r.estimator == "kalman"
    assert r.thresholds[1] == pytest.approx(0.005**2 + 0.08**2 / 9, rel=1e-12)  # σ_s² + δ⁻²/9 (§11)
    assert r.after_sighting[0][1] < 0.005**2 and r.deadline[0] >= r.deadline_low[0]
    assert r.necessary_holds and r.sufficient_holds
    alt = report(load("altitude"))
    assert alt.widening == pytest.approx(math.sqrt(2) * 0.08, rel=1e-12)  # the box at h_max = 2 m: 0.16 − 0.08
    assert main(["horizon", "altitude"]) == 0
    assert "the widest over altitude 1 ... 2" in capsys.readouterr().out


STRICT_SEEDS = (0, 1, 2)


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.slow) if n in ("agile-uav", "altitude") else n for n in packaged_names()],
)
def test_a_strict_run_never_violates_the_necessary_condition(name):
    from vsmpc.backends import default_solver

    s = load(name)
    holds = check(s).necessary_holds
    for selection in ("paper", "lookahead"):
        for seed in STRICT_SEEDS:
            log = simulate(with_selection(s, selection), seed=seed, solver=default_solver(s))
            if metrics(log)["strict"]:
                assert holds, (name, selection, seed)


@pytest.mark.slow
def test_the_far_apart_scenario_has_no_strict_run(far_apart):
    s = load(far_apart)
    assert not check(s).necessary_holds
    for selection, search in (("paper", False), ("lookahead", True)):
        runs = [simulate(with_selection(s, selection, search), seed=seed) for seed in range(200)]
        assert not any(metrics(log)["strict"] for log in runs), selection
