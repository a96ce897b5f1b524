"""`vsmpc run` figures, `vsmpc plot`, `vsmpc animate`, `vsmpc compare` on real (short) run folders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from vsmpc.cli import main

STEPS = "30"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "r"
    assert main(["run", "--steps", STEPS, "--out", str(out), "--quiet"]) == 0
    return out


def test_run_writes_both_figures_by_default(run_dir):
    names = {p.name for p in run_dir.iterdir()}
    assert {"figure.png", "top_view.png", "run.npz", "summary.json"} <= names
    assert not any(n.startswith(".") for n in names)
    with Image.open(run_dir / "figure.png") as im:  # 10 × 9.2 in at 100 dpi; matplotlib versions round ±1 px
        assert abs(im.size[0] - 1000) <= 1 and abs(im.size[1] - 920) <= 1


def test_run_no_figures_writes_no_png(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "--steps", "10", "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert (out / "run.npz").is_file() and not list(out.glob("*.png"))


def test_run_animate_writes_the_gif(tmp_path):
    out = tmp_path / "r"
    argv = ["run", "--steps", "8", "--horizon", "1", "--out", str(out), "--quiet", "--animate", "--no-figures"]
    assert main(argv) == 0
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 8


def test_plot_redraws_a_run_folder(run_dir, tmp_path, capsys):
    assert main(["plot", str(run_dir), "--out-dir", str(tmp_path)]) == 0
    assert {p.name for p in tmp_path.iterdir()} == {"figure.png", "top_view.png"}
    assert "figure.png" in capsys.readouterr().out


def _one_line_error(capsys, *needles: str) -> None:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vsmpc: error: RUN_DIR"), err
    for n in needles:
        assert n in err


def test_plot_missing_folder_is_exit_2(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nope")]) == 2
    _one_line_error(capsys, "nope")


def test_plot_corrupt_npz_is_exit_2(tmp_path, capsys):
    (tmp_path / "run.npz").write_bytes(b"not a zip file")
    assert main(["plot", str(tmp_path)]) == 2
    _one_line_error(capsys, "run.npz")
    assert not list(tmp_path.glob("*.png"))


def test_plot_corrupt_summary_is_exit_2(run_dir, tmp_path, capsys):
    with np.load(run_dir / "run.npz") as f:
        np.savez(tmp_path / "run.npz", **{k: f[k] for k in f.files})
    (tmp_path / "summary.json").write_text("{not json", encoding="utf-8")
    assert main(["plot", str(tmp_path)]) == 2
    _one_line_error(capsys, "summary.json")


def test_animate_and_compare(run_dir, tmp_path, capsys):
    gif = tmp_path / "a.gif"
    assert main(["animate", str(run_dir), "--out", str(gif), "--stride", "10", "--dpi", "40", "--quiet"]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == 3
    png = tmp_path / "c.png"
    assert main(["compare", str(run_dir), str(run_dir), "--out", str(png)]) == 0
    with Image.open(png) as im:
        assert im.size == (1200, 700)
    assert not list(tmp_path.glob(".*"))  # no temporary files left


def test_animate_bad_options_are_exit_2(run_dir, tmp_path, capsys):
    assert main(["animate", str(run_dir), "--out", str(tmp_path / "a.avi")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["animate", str(run_dir), "--stride", "0"]) == 2
    assert "--stride" in capsys.readouterr().err
    assert main(["animate", str(tmp_path / "missing")]) == 2
    _one_line_error(capsys, "missing")
