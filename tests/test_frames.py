"""Runs and sweeps as tables (vsmpc.frames): RunLog.to_dataframe(), RunLog.to_xarray(), vsmpc.sweep.rows_frame()."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from vsmpc.results import metrics, read_run, write_run
from vsmpc.scenario import paper_scenario
from vsmpc.scenario_file import load
from vsmpc.simulation import simulate

pd = pytest.importorskip("pandas")
xr = pytest.importorskip("xarray")


@pytest.fixture(scope="module")
def log():
    return simulate(paper_scenario(), steps=15, seed=1)


def test_a_run_as_a_dataframe_has_one_row_per_step_and_named_columns(log):
    df = log.to_dataframe()
    a = log.arrays
    assert len(df) == 15 and df.index.name == "step" and list(df.index) == list(range(15))
    assert list(df.columns[:3]) == ["t", "camera_x", "camera_y"]
    assert np.array_equal(df["t"], a["t"])
    assert np.array_equal(df["robots_robot2_y"], a["robots"][:, 1, 1])
    assert np.array_equal(df["uncertainty_landmark"], a["uncertainty"][:, 0])
    assert np.array_equal(df["uncertainty_robot1"], a["uncertainty"][:, 1])
    assert np.array_equal(df["covariance_camera_xy"], a["covariance"][:, 0, 0, 1])
    assert np.array_equal(df["covariance_robot2_yx"], a["covariance"][:, 2, 1, 0])
    assert df["seen_robot1"].dtype == bool and df["selected"].dtype == a["selected"].dtype
    per_step = sum(int(np.prod(v.shape[1:])) for k, v in a.items() if v.shape[:1] == (15,))
    assert df.shape[1] == per_step  # every per-step array, flattened, once (t included)
    units = df.attrs["units"]
    assert units["t"] == "s" and units["camera_x"] == "m" and units["u_camera_y"] == "m/s"
    assert units["uncertainty_robot2"] == "m²" and units["seen_landmark"] == ""
    assert set(units) >= set(df.columns)
    consts = df.attrs["constants"]
    assert consts["landmark_x"] == 0.5 and consts["threshold_robot2"] == a["threshold"][2]
    assert df.attrs["descriptions"]["camera"].startswith("real camera position")
    assert (df.attrs["scenario"], df.attrs["seed"], df.attrs["horizon"], df.attrs["solver"]) == (
        "paper",
        1,
        log.horizon,
        log.solver,
    )


def test_a_run_of_other_models_names_their_arrays_and_units():
    df = simulate(load("unicycles"), steps=4).to_dataframe()
    assert df.attrs["units"]["robots_heading_robot2"] == "rad"
    assert {"robots_input_robot1_0", "robots_input_robot1_1"} <= set(df.columns)  # (v, ω): not x and y
    assert df.attrs["units"]["robots_input_robot1_0"] == "m/s, rad/s"


def test_a_run_as_an_xarray_dataset(log):
    ds = log.to_xarray()
    assert ds.sizes == {"t": 15, "axis": 2, "robot": 2, "target": 3, "state": 3, "axis2": 2}
    assert list(ds["target"].values) == ["landmark", "robot1", "robot2"]
    assert list(ds["state"].values) == ["camera", "robot1", "robot2"]
    assert ds["robots"].dims == ("t", "robot", "axis")
    assert ds["covariance"].dims == ("t", "state", "axis", "axis2")
    assert ds["threshold"].dims == ("target",)
    assert np.array_equal(ds["t"], log["t"]) and ds["t"].attrs["units"] == "s"
    assert np.array_equal(ds["step"], np.arange(15))
    assert float(ds["robots"].sel(robot="robot2", axis="y").isel(t=3)) == log["robots"][3, 1, 1]
    assert ds["uncertainty"].attrs["units"] == "m²" and "p_j" in ds["uncertainty"].attrs["description"]
    assert set(ds.data_vars) == set(log.arrays) - {"t"}
    assert ds.attrs["scenario"] == "paper" and ds.attrs["seed"] == 1


def test_a_run_folder_read_back_gives_the_same_tables(log, tmp_path):
    back = read_run(write_run(log, tmp_path / "run"))
    pd.testing.assert_frame_equal(back.to_dataframe(), log.to_dataframe())
    xr.testing.assert_identical(back.to_xarray(), log.to_xarray())


def test_a_sweep_as_a_dataframe_one_row_per_run(tmp_path):
    from vsmpc.sweep import Sweep, parse_seeds, rows_frame, run_sweep

    out = tmp_path / "sweep"
    outcome = run_sweep(Sweep(paper_scenario(), seeds=parse_seeds("0:2"), horizons=(1, 5), steps=10), out, workers=1)
    df = rows_frame(out)
    assert len(df) == 4 and sorted(zip(df["cell.horizon"], df["seed"], strict=True)) == [(1, 0), (1, 1), (5, 0), (5, 1)]
    assert set(df["status"]) == {"ok"} and df["success"].dtype == bool
    row = next(r for r in outcome.rows if r["cell"]["horizon"] == 5 and r["seed"] == 1)
    got = df[(df["cell.horizon"] == 5) & (df["seed"] == 1)].iloc[0]
    m = row["metrics"]
    assert got["visits_landmark"] == m["visits"][0] and got["visits_robot2"] == m["visits"][2]
    assert got["tracking_error_nominal_robot1"] == m["tracking_error_nominal"][0]
    assert got["status_counts_VIOLATION"] == m["status_counts"]["VIOLATION"]
    assert got["wall_time"] == row["timing"]["wall_time"]
    assert df.attrs["units"]["tracking_error_desired_robot2"] == "m" and df.attrs["units"]["wall_time"] == "s"
    assert got["cell"] == '{"horizon":5,"solver":"dp"}' and got["cell.solver"] == "dp"
    with pytest.raises(Exception, match="SWEEP_DIR"):
        rows_frame(tmp_path / "absent")


def test_without_the_extra_the_error_is_one_line_naming_it(log, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "pandas", None)  # as if not installed: importing it fails
    monkeypatch.setitem(sys.modules, "xarray", None)
    for call, module in ((log.to_dataframe, "pandas"), (log.to_xarray, "xarray")):
        with pytest.raises(ImportError) as info:
            call()
        assert str(info.value) == f"RunLog.{call.__name__}() needs {module}: pip install 'vsmpc[frames]'"
    from vsmpc.sweep import rows_frame

    with pytest.raises(ImportError, match=r"^vsmpc.sweep.rows_frame\(\) needs pandas: pip install 'vsmpc\[frames\]'$"):
        rows_frame(tmp_path)
    assert metrics(log)["steps_seen"]  # the rest works without them
