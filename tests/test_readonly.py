"""vsmpc runs from an installation it cannot write to: a read-only package directory and a HOME that
cannot hold a cache (a system-wide install, a container image, an HPC software module)."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import vsmpc

PACKAGE = Path(vsmpc.__file__).parent


def _listing(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _read_only_copy(tmp_path: Path) -> Path:
    """The package copied into ``tmp_path/site`` and made read-only (for root, whom permissions do not
    stop, the test also checks that nothing was written there)."""
    site = tmp_path / "site"
    shutil.copytree(PACKAGE, site / "vsmpc", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for p in [site, *site.rglob("*")]:
        mode = p.stat().st_mode
        p.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    return site


def _run(site: Path, tmp_path: Path, extra_env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")  # a path below a file cannot be created, even by root
    out = tmp_path / "work"
    out.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k not in ("VSMPC_CACHE_DIR", "XDG_CACHE_HOME", "PYTHONPATH")}
    env.update(PYTHONPATH=str(site), HOME=str(blocker / "home"), **extra_env)
    code = "import sys; from vsmpc.launch import main; sys.exit(main(sys.argv[1:]))"
    args = ["run", "paper", "--steps", "30", "--no-figures", "--out", str(out / "r")]
    return subprocess.run(
        [sys.executable, "-c", code, *args], cwd=out, env=env, capture_output=True, text=True, timeout=900
    )


@pytest.mark.slow
def test_a_read_only_package_and_home_still_run(tmp_path: Path) -> None:
    site = _read_only_copy(tmp_path)
    before = _listing(site)
    done = _run(site, tmp_path, {})
    assert done.returncode == 0, done.stderr
    assert "success" in done.stdout and (tmp_path / "work" / "r" / "run.npz").exists()
    assert _listing(site) == before  # nothing written into the installation
    assert not (tmp_path / "not-a-folder").is_dir()


@pytest.mark.slow
def test_with_no_writable_cache_folder_at_all_it_runs_and_says_so_once(tmp_path: Path) -> None:
    site = _read_only_copy(tmp_path)
    done = _run(site, tmp_path, {"VSMPC_CACHE_DIR": str(tmp_path / "not-a-folder" / "kernels")})
    assert done.returncode == 0, done.stderr
    notices = [line for line in done.stderr.splitlines() if "no writable folder for the compiled kernels" in line]
    assert len(notices) == 1, done.stderr
