"""The compiled engine against the Python loop: the same log, bit for bit, wherever it runs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import vsmpc
from vsmpc import engine
from vsmpc.errors import InputError
from vsmpc.scenario_file import packaged_names


def _same(a, b) -> list[str]:
    """The arrays of two logs that differ (solve_time apart: a clock)."""
    return [
        k for k in b.arrays if k != "solve_time" and not np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f")
    ]


SUPPORTED = [
    n
    for n in packaged_names()
    if vsmpc.ClosedLoop(vsmpc.load(n), steps=2, solver=vsmpc.backends.default_solver(vsmpc.load(n))).engine
    == "compiled"
]


def test_the_engine_runs_the_paper_s_models():
    assert {"paper", "three-robots", "patrol", "crowd"} <= set(SUPPORTED)
    assert not {"agile-uav", "altitude", "unicycles"} & set(SUPPORTED)


@pytest.mark.parametrize("name", SUPPORTED)
@pytest.mark.parametrize("estimator", ["paper", "kalman"])
@pytest.mark.parametrize("policy", ["paper", "lookahead+search", "round-robin", "greedy"])
def test_compiled_equals_python_bit_for_bit(name, estimator, policy):
    s = vsmpc.load(name)
    selection, _, search = policy.partition("+")
    s = s.with_(
        estimator=dataclasses.replace(s.estimator, kind=estimator),
        controller=dataclasses.replace(s.controller, selection=selection, search=bool(search)),
    )
    for seed in (0, 7):
        a = vsmpc.simulate(s, seed=seed, steps=150, engine="compiled")
        b = vsmpc.simulate(s, seed=seed, steps=150, engine="python")
        assert not _same(a, b), (seed, _same(a, b))


@pytest.mark.parametrize("controller", ["round-robin", "greedy"])
@pytest.mark.parametrize("estimator", ["paper", "kalman"])
def test_the_baselines_compiled_equal_python(controller, estimator):
    s = vsmpc.load("crowd")
    s = s.with_(estimator=dataclasses.replace(s.estimator, kind=estimator))
    a = vsmpc.simulate(s, seed=3, steps=200, controller=controller, engine="compiled")
    b = vsmpc.simulate(s, seed=3, steps=200, controller=controller, engine="python")
    assert not _same(a, b)


def test_overrides_step_by_step_equal_python():
    """ClosedLoop's step API on the compiled engine: overridden targets and velocities, a reset."""
    plan = [None, 2, None, (None, [0.3, -0.2]), 1, None, (1, [2.5, 0.0])] * 12
    logs = []
    for eng in ("compiled", "python"):
        loop = vsmpc.ClosedLoop(vsmpc.load("three-robots"), seed=4, steps=len(plan), engine=eng)
        records = []
        for action in plan:
            if isinstance(action, tuple):
                records.append(loop.step(target=action[0], velocity=action[1]))
            else:
                records.append(loop.step(target=action))
        logs.append((loop.log(), records, loop.observation if not loop.done else None))
        loop.reset(seed=5)
        loop.run()
        logs.append((loop.log(), [], None))
    assert not _same(logs[0][0], logs[2][0]) and not _same(logs[1][0], logs[3][0])
    for a, b in zip(logs[0][1], logs[2][1], strict=True):
        assert a.target == b.target and np.array_equal(a.u_camera, b.u_camera)
        assert np.array_equal(a.command.robots, b.command.robots)


def test_the_loop_s_public_state_follows_the_engine():
    loops = [vsmpc.ClosedLoop(vsmpc.paper_scenario(), seed=2, steps=40, engine=e) for e in ("compiled", "python")]
    for _ in range(17):
        for loop in loops:
            loop.step()
    a, b = loops
    assert a.k == b.k == 17
    assert np.array_equal(a.world.camera, b.world.camera) and np.array_equal(a.world.robots, b.world.robots)
    assert np.array_equal(a.estimator.uncertainty, b.estimator.uncertainty)
    oa, ob = a.observation, b.observation
    for field in ("camera_model", "robots_model", "uncertainty", "uncertainty_predicted", "thresholds", "seen"):
        assert np.array_equal(getattr(oa, field), getattr(ob, field)), field


def test_what_the_engine_does_not_run_runs_on_python():
    for kwargs, reason in ((dict(solver="qp"), "solver 'qp'"), (dict(estimator="oracle"), "estimator 'oracle'")):
        loop = vsmpc.ClosedLoop(vsmpc.paper_scenario(), steps=5, **kwargs)
        assert loop.engine == "python" and reason in engine.refusal(loop)
    assert vsmpc.ClosedLoop(vsmpc.load("unicycles"), steps=5).engine == "python"
    assert vsmpc.ClosedLoop(vsmpc.paper_scenario(), steps=5, engine="python").engine == "python"
    with pytest.raises(InputError, match=r"^engine: the compiled engine does not run the solver 'qp'"):
        vsmpc.ClosedLoop(vsmpc.paper_scenario(), steps=5, solver="qp", engine="compiled")
    with pytest.raises(InputError, match=r"^engine: unknown engine"):
        vsmpc.ClosedLoop(vsmpc.paper_scenario(), steps=5, engine="fast")


def test_a_step_left_to_python_reruns_the_run_there():
    """When the engine meets a step it leaves to Python, the run is run again on Python with the same overrides."""
    loop = vsmpc.ClosedLoop(vsmpc.paper_scenario(), seed=1, steps=60, engine="compiled")
    for k in range(20):
        loop.step(target=1 if k == 5 else None)
    loop._to_python(loop.k)
    assert loop._python
    loop.run()
    ref = vsmpc.ClosedLoop(vsmpc.paper_scenario(), seed=1, steps=60, engine="python")
    for k in range(60):
        ref.step(target=1 if k == 5 else None)
    assert not _same(loop.log(), ref.log())


def test_numba_s_product_is_numpy_s_bit_for_bit():
    """The prediction operator's product on the shapes the engine uses (the premise of its bit-identity)."""
    import numba

    from vsmpc import dynamics

    @numba.njit
    def dot(a, b):
        return np.dot(a, b)

    rng = np.random.default_rng(0)
    for n, nr in ((1, 2), (5, 2), (22, 2), (22, 3), (22, 8), (40, 5)):
        _, op = dynamics.robot_prediction_operator(n, 0.04, 1.0)
        for _ in range(50):
            w = rng.uniform(-2, 2, (n, 2 * nr))
            assert np.array_equal(dot(op, w), np.matmul(op, w)), (n, nr)


# ----------------------------------------------------------------------------------------------- command line
def test_run_engine_python_writes_the_same_run(tmp_path, capsys):
    from vsmpc.cli import main

    logs = []
    for engine_name in ("auto", "python"):
        out = tmp_path / engine_name
        assert main(["run", "--steps", "120", "--engine", engine_name, "--out", str(out), "--no-figures"]) == 0
        logs.append(np.load(out / "run.npz"))
    a, b = logs
    assert [k for k in a.files if k != "solve_time" and not np.array_equal(a[k], b[k], equal_nan=True)] == []


def test_run_engine_compiled_refuses_what_it_cannot_run_in_one_line(tmp_path, capsys):
    from vsmpc.cli import main

    out = tmp_path / "r"
    assert main(["run", "agile-uav", "--steps", "5", "--engine", "compiled", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("vsmpc: error: engine: the compiled engine does not run the camera model") and "\n" not in err
    assert not out.exists()


def test_the_summary_is_printed_before_the_figures_are_drawn(tmp_path, capsys, monkeypatch):
    from vsmpc import plotting
    from vsmpc.cli import main

    drawn = plotting.write_figures

    def marked(*args, **kwargs):
        print("DRAWING")
        return drawn(*args, **kwargs)

    monkeypatch.setattr(plotting, "write_figures", marked)
    assert main(["run", "--steps", "40", "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert out.index("success:") < out.index("solve time:") < out.index("DRAWING") < out.index("figure.png")


def test_sweep_engine_python_gives_the_same_rows_and_compiled_refuses_before_writing(tmp_path, capsys):
    import json

    from vsmpc.cli import main

    rows = []
    for engine_name in ("auto", "python"):
        out = tmp_path / engine_name
        args = ["sweep", "--seeds", "0:3", "--horizon", "1,22", "--steps", "80", "--workers", "1"]
        assert main([*args, "--engine", engine_name, "--out", str(out), "--quiet"]) == 0
        lines = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
        rows.append(sorted((json.dumps(r["cell"]), r["seed"], json.dumps(r["metrics"])) for r in lines))
    assert rows[0] == rows[1] and len(rows[0]) == 6
    out = tmp_path / "refused"
    args = ["sweep", "agile-uav", "--seeds", "0:2", "--steps", "5", "--engine", "compiled", "--out", str(out)]
    assert main(args) == 2
    assert "the compiled engine does not run" in capsys.readouterr().err
    assert not out.exists()


_LOADED = """
import vsmpc
from vsmpc.backends import dp
from vsmpc.engine import kernels
loop = vsmpc.ClosedLoop(vsmpc.paper_scenario(), steps=3, engine={engine!r})
print(len(dp._lean_step.overloads), len(kernels.run.overloads))
"""


@pytest.mark.parametrize(("engine_name", "expected"), [("python", "1 0"), ("auto", "0 1")])
def test_a_loop_loads_its_compiled_code_before_the_first_step_and_only_that(engine_name, expected):
    """The Python loop loads the dp lean step when it is built (no step's solve_time includes it); the
    compiled loop loads its run kernel at reset and leaves the Python step's code alone."""
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", _LOADED.format(engine=engine_name)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == expected.split()
