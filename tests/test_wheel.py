"""The package as a user gets it: the sdist carries its tests, the wheel installs and runs elsewhere."""

from __future__ import annotations

import os
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def dist(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    subprocess.run(
        [sys.executable, "-m", "build", "--sdist", "--wheel", "-o", str(out), str(ROOT)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    return out


@pytest.mark.slow
def test_the_sdist_carries_what_its_tests_need(dist):
    (sdist,) = dist.glob("vsmpc-*.tar.gz")
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for needed in (
        "tests/conftest.py",
        "tests/helpers.py",
        "tests/data/bad/manifest.toml",
        "scenarios/paper.toml",
        "src/vsmpc/scenarios/paper.toml",
        "LICENSE",
        "CITATION.cff",
        "CHANGELOG.md",
        "Makefile",
    ):
        assert needed in names, needed
    assert not any("__pycache__" in n or n.endswith((".nbi", ".nbc")) for n in names)


@pytest.mark.slow
def test_the_wheel_installs_in_a_fresh_venv_and_runs_from_another_folder(dist, tmp_path):
    (wheel,) = dist.glob("vsmpc-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", str(wheel)]
    subprocess.run(pip, check=True, timeout=900, capture_output=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    with zipfile.ZipFile(wheel) as zf:
        shipped = [n for n in zf.namelist() if n.startswith("vsmpc/_kernels/") and n.endswith(".nbc")]
    assert len(shipped) >= 20  # the kernels compiled at build time (build_backend/vsmpc_build.py)
    home = tmp_path / "home"  # a user with an empty cache: the first run must compile nothing
    env = dict(os.environ, HOME=str(home), XDG_CACHE_HOME=str(home / ".cache"))
    env.pop("VSMPC_CACHE_DIR", None)
    for args in (
        ["run", "paper", "--steps", "20", "--no-figures", "--out", "out"],
        ["run", "paper", "--steps", "20", "--no-figures", "--engine", "python", "--out", "out-py"],
        [
            "run",
            "paper",
            "--steps",
            "20",
            "--no-figures",
            "--estimator",
            "kalman",
            "--selection",
            "lookahead",
            "--search",
            "on",
            "--out",
            "out-la",
        ],
    ):
        run = subprocess.run(
            [str(venv / "bin" / "vsmpc"), *args], cwd=elsewhere, capture_output=True, text=True, timeout=600, env=env
        )
        assert run.returncode == 0, run.stderr
        assert "success" in run.stdout
    assert (elsewhere / "out" / "summary.json").exists()
    compiled = list((home / ".cache" / "vsmpc" / "kernels").glob("*.nbc"))
    assert compiled == [], [p.name for p in compiled]
    listed = subprocess.run(
        [str(venv / "bin" / "vsmpc"), "scenarios"], cwd=elsewhere, capture_output=True, text=True, timeout=300
    )
    assert "three-robots" in listed.stdout
    # the sdist's tests run against the installed wheel
    (sdist,) = dist.glob("vsmpc-*.tar.gz")
    with tarfile.open(sdist) as tar:
        tar.extractall(tmp_path / "sdist", filter="data")
    (src,) = (tmp_path / "sdist").iterdir()
    subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "pytest", "hypothesis"],
        check=True,
        timeout=600,
        capture_output=True,
    )
    tests = subprocess.run(
        [
            str(venv / "bin" / "python"),
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "tests/test_scenario.py",
            "tests/test_bad_inputs.py",
            "tests/test_trajectories.py",
        ],
        cwd=src,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert tests.returncode == 0, tests.stdout[-2000:]
    assert "passed" in tests.stdout
