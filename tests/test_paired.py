"""`vsmpc stats` and :mod:`vsmpc.paired`: McNemar and Wilcoxon on runs paired by seed, cells by name."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.stats import wilcoxon

from vsmpc import paired
from vsmpc.cli import main
from vsmpc.errors import InputError
from vsmpc.stats import wilson
from vsmpc.sweep import load_rows


def row(seed: int, status: str = "ok", **metrics: Any) -> dict[str, Any]:
    m = {
        "strict": True,
        "held": True,
        "success": True,
        "tracking_error_nominal": [0.01, 0.02],
        "camera_distance": 1.0,
    }
    m.update(metrics)
    return {"cell": {}, "seed": seed, "status": status, "metrics": m if status == "ok" else None}


# ----------------------------------------------------------------------------------------
# The tests themselves


def test_mcnemar_is_the_exact_binomial_test_on_the_discordant_pairs() -> None:
    # 3 pairs pass in both, 1 only in A, 7 only in B, 2 fail in both
    a = [True] * 3 + [True] + [False] * 7 + [False] * 2
    b = [True] * 3 + [False] + [True] * 7 + [False] * 2
    t = paired.mcnemar(a, b, "strict")
    assert (t.a_only, t.b_only, t.n) == (1, 7, 13)
    # two-sided, p = 1/2: 2 P(X <= 1) for X ~ Bin(8, 1/2) = 2 (1 + 8) / 256
    assert t.pvalue == pytest.approx(18 / 256, rel=1e-12)
    assert (t.a.k, t.b.k) == (4, 10)
    assert (t.a.lo, t.a.hi) == wilson(4, 13)
    swapped = paired.mcnemar(b, a)
    assert (swapped.a_only, swapped.b_only) == (7, 1) and swapped.pvalue == pytest.approx(t.pvalue)
    assert paired.mcnemar([False] * 5 + [True], [True] * 5 + [True]).pvalue == pytest.approx(2 / 32)
    assert paired.mcnemar([True, False], [True, False]).pvalue == 1.0
    with pytest.raises(ValueError):
        paired.mcnemar([True], [True, False])


def test_signed_rank_is_scipys_wilcoxon() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=14)
    b = a + rng.normal(0.4, 1.0, size=14)
    r = paired.signed_rank(a, b, "path")
    ref = wilcoxon(a, b)
    assert r.pvalue == pytest.approx(float(ref.pvalue), rel=1e-12)
    assert r.statistic == pytest.approx(float(ref.statistic))
    assert (r.n, r.nonzero) == (14, 14)
    assert r.median_a == pytest.approx(np.median(a)) and r.median_b == pytest.approx(np.median(b))
    assert r.median_difference == pytest.approx(np.median(a - b))
    b[:3] = a[:3]  # zero differences: dropped by the test (scipy's default), counted apart
    r = paired.signed_rank(a, b)
    assert r.nonzero == 11 and r.pvalue == pytest.approx(float(wilcoxon(a, b).pvalue), rel=1e-12)
    same = paired.signed_rank([1.0, 2.0], [1.0, 2.0])
    assert (same.pvalue, same.nonzero, same.median_difference) == (1.0, 0, 0.0)
    assert math.isnan(paired.signed_rank([], []).pvalue)


def test_runs_are_paired_by_seed_leaving_out_missing_and_error_rows() -> None:
    rows_a = [row(s, strict=s % 2 == 0) for s in range(5)] + [row(5, "error")]
    rows_b = [row(s, strict=False, camera_distance=2.0 + s) for s in (5, 4, 2, 1)] + [row(3, "error")]
    rows_b.append(row(1, strict=True))  # a second row of a seed: the first counts, as load_rows keeps it
    p = paired.pair_by_seed(rows_a, rows_b)
    assert p.seeds == (1, 2, 4)
    assert (p.only_a, p.only_b, p.errors_a, p.errors_b) == ((0, 3), (5,), (5,), (3,))
    c = paired.compare(rows_a, rows_b, "a", "b")
    assert (c.strict.a.k, c.strict.b.k, c.strict.n) == (2, 0, 3)  # seeds 2 and 4 strict in A only
    assert (c.strict.a_only, c.strict.b_only) == (2, 0)
    assert c.camera_path.median_b == 4.0 and c.camera_path.median_difference == -3.0
    text = c.format()
    assert "3 seeds both ran" in text and "ok in A only 0, 3" in text and "errors in B 3" in text
    assert json.loads(json.dumps(c.to_dict(), allow_nan=False))["pairing"]["seeds"] == [1, 2, 4]


def test_held_and_path_are_counted_on_the_pairs_that_record_them() -> None:
    rows_a = [row(0), row(1), row(2)]
    rows_b = [row(0), row(1), row(2)]
    del rows_a[0]["metrics"]["held"], rows_b[1]["metrics"]["camera_distance"]  # rows of an older vsmpc
    c = paired.compare(rows_a, rows_b)
    assert (c.strict.n, c.held.n, c.camera_path.n, c.tracking_error.n) == (3, 2, 2, 3)
    assert "held (of 2 pairs)" in c.format()


def test_no_common_seed_is_an_input_error() -> None:
    with pytest.raises(InputError, match="no seed that both cells ran"):
        paired.compare([row(0), row(1, "error")], [row(1), row(2)])


# ----------------------------------------------------------------------------------------
# Cells by name

PARAMETERS = (
    ("horizon", (22,)),
    ("solver", ("dp",)),
    ("controller.selection", ("paper", "lookahead")),
    ("controller.search", (False, True)),
    ("estimator.kind", ("paper",)),
)


def sweep_cells(parameters: Any = PARAMETERS) -> paired.SweepCells:
    import itertools

    names = [n for n, _ in parameters]
    cells = tuple(dict(zip(names, c, strict=True)) for c in itertools.product(*(v for _, v in parameters)))
    return paired.SweepCells(Path("DIR"), parameters, cells, ())


@pytest.mark.parametrize(
    ("spec", "selection", "search"),
    [
        ("selection=lookahead,search=true", "lookahead", True),
        ("controller.selection=lookahead, controller.search=on", "lookahead", True),
        ("lookahead,search=false", "lookahead", False),
        ("selection=paper,search=off,horizon=22.0", "paper", False),
        ("estimator=paper,selection=lookahead,search=no", "lookahead", False),  # estimator.kind by its first part
    ],
)
def test_a_cell_is_named_by_its_fields_short_names_and_values(spec: str, selection: str, search: bool) -> None:
    cell = paired.select_cell(sweep_cells(), spec)
    assert (cell["controller.selection"], cell["controller.search"]) == (selection, search)
    assert paired.select_cell(sweep_cells(), paired.cell_label(cell, PARAMETERS)) == cell


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ("selection=greedy", "matches no cell of DIR (cells: selection=paper,search=false; "),
        ("selection=paper", "matches 2 cells of DIR: selection=paper,search=false; selection=paper,search=true"),
        ("paper", "matches 2 cells"),  # the selection (the estimator, paper too, does not vary)
        ("foo=1", "'foo' names no field of DIR (fields: horizon, solver, controller.selection"),
        ("controller=paper", "names several fields: controller.selection, controller.search"),
    ],
)
def test_a_cell_that_matches_none_or_several_is_refused_with_the_cells(spec: str, needle: str) -> None:
    with pytest.raises(InputError, match=r"^--pair: ") as info:
        paired.select_cell(sweep_cells(), spec)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_labels_show_the_fields_that_vary() -> None:
    assert paired.cell_label({"horizon": 22, "controller.search": True}, (("horizon", (1, 22)),)) == "horizon=22"
    one = (("controller", ("round-robin",)), ("horizon", (22,)))
    assert paired.cell_label({"controller": "round-robin", "horizon": 22}, one) == "controller=round-robin,horizon=22"


# ----------------------------------------------------------------------------------------
# The command, on real sweeps

SEEDS_MPC, SEEDS_RR = "0:5", "0:7"


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("stats")
    common = ["--steps", "30", "--workers", "1", "--quiet"]
    mpc, rr = root / "mpc", root / "rr"
    assert (
        main(["sweep", "paper", "--seeds", SEEDS_MPC, "--selection", "paper,lookahead", *common, "--out", str(mpc)])
        == 0
    )
    assert main(["sweep", "paper", "--seeds", SEEDS_RR, "--controller", "round-robin", *common, "--out", str(rr)]) == 0
    return mpc, rr


def test_cli_pairs_two_cells_of_a_sweep(sweeps: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    mpc, _ = sweeps
    capsys.readouterr()
    assert main(["stats", str(mpc), "--pair", "selection=paper", "selection=lookahead"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("A: selection=paper\nB: selection=lookahead\n")
    assert "paired by seed: 5 seeds both ran (status ok); none left out" in out
    for name in ("strict", "held", "success", "camera path [m]", "worst tracking error [m]"):
        assert f"\n{name} " in out
    # the same numbers as the library on the rows, and as scipy on the metrics
    assert main(["stats", str(mpc), "--pair", "paper", "lookahead", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    rows = load_rows(mpc, repair=False)
    by = {s: [r for r in rows if r["cell"]["controller.selection"] == s] for s in ("paper", "lookahead")}
    assert doc == paired.compare(by["paper"], by["lookahead"], "selection=paper", "selection=lookahead").to_dict()
    path = {s: [r["metrics"]["camera_distance"] for r in sorted(by[s], key=lambda r: r["seed"])] for s in by}
    assert doc["wilcoxon"]["camera_distance"]["pvalue"] == pytest.approx(
        float(wilcoxon(path["paper"], path["lookahead"]).pvalue)
    )
    assert doc["pairing"]["seeds"] == [0, 1, 2, 3, 4] and set(doc["mcnemar"]) == {"strict", "held", "success"}
    assert set(doc["wilcoxon"]) == {"camera_distance", "worst_tracking_error"}
    assert main(["stats", str(mpc)]) == 0  # a sweep of two cells: --pair may be left out
    assert capsys.readouterr().out == out


def test_cli_pairs_a_baseline_sweep_with_an_mpc_sweep(
    sweeps: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mpc, rr = sweeps
    capsys.readouterr()
    assert main(["stats", str(rr), str(mpc), "--pair", "round-robin", "selection=lookahead"]) == 0
    captured = capsys.readouterr()
    assert f"A: controller=round-robin,horizon=22,solver=dp ({rr})\nB: selection=lookahead ({mpc})\n" in captured.out
    assert "5 seeds both ran (status ok); left out: ok in A only 5, 6" in captured.out
    assert captured.err == ""  # the same scenario and steps: no warning
    other = tmp_path / "rr-longer"
    shutil.copytree(rr, other)
    doc = json.loads((other / "sweep.json").read_text())
    doc["settings"]["steps"] = 60
    (other / "sweep.json").write_text(json.dumps(doc))
    assert main(["stats", str(other), str(mpc), "--pair", "round-robin", "lookahead"]) == 0
    assert capsys.readouterr().err == (
        "warning: the two sweeps ran different steps (60 and 30): runs of the same seed are not paired runs "
        "of one setting\n"
    )


def test_cli_errors_are_one_line_and_exit_2(
    sweeps: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mpc, rr = sweeps
    broken = tmp_path / "errors"
    shutil.copytree(mpc, broken)
    lines = (broken / "results.jsonl").read_text().splitlines()
    out = []
    for line in lines:  # every lookahead run an error row
        r = json.loads(line)
        if r["cell"]["controller.selection"] == "lookahead":
            r.update(status="error", error="RuntimeError: crafted", metrics=None)
        out.append(json.dumps(r))
    (broken / "results.jsonl").write_text("\n".join(out) + "\n")
    cases = [
        ([str(tmp_path / "none"), "--pair", "a", "b"], "SWEEP_DIR: not a sweep folder (not a folder)"),
        ([str(tmp_path), "--pair", "a", "b"], "SWEEP_DIR: not a sweep folder (no sweep.json)"),
        ([str(mpc), str(tmp_path), "--pair", "a", "b"], "SWEEP_DIR2: not a sweep folder (no sweep.json)"),
        ([str(mpc), "--pair", "kalman", "paper"], "--pair CELL_A: matches no cell of"),
        ([str(mpc), "--pair", "paper", "horizon=22"], "--pair CELL_B: matches 2 cells of"),
        ([str(mpc), "--pair", "paper", "paper"], "--pair: both name the cell selection=paper"),
        ([str(rr)], "--pair: required:"),
        ([str(mpc), str(rr)], "--pair: required:"),
        ([str(broken), "--pair", "paper", "lookahead"], "no seed that both cells ran to the end"),
    ]
    for args, needle in cases:
        capsys.readouterr()
        assert main(["stats", *args]) == 2, args
        err = capsys.readouterr().err
        assert err.startswith("vsmpc: error: ") and needle in err and err.count("\n") == 1, (args, err)
