"""vsmpc's build backend: setuptools', and the wheel carries the compiled kernels.

``build_wheel`` builds the wheel with setuptools, then compiles vsmpc's numba kernels from the source
tree (``python -m vsmpc.warm_up --build``, for numba's generic CPU) and adds them to the wheel
as ``vsmpc/_kernels/``: the first run after installing loads them instead of compiling (about 40 s
of compiling moved from the user's first run to the build; see ``vsmpc.kernel_cache``). If that
compilation fails the wheel is still built, without them, and says so: vsmpc then compiles on first
use. Everything else (sdist, editable installs, metadata) is setuptools' own.
"""

from __future__ import annotations

import base64
import hashlib
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F403  (every hook is setuptools' unless defined here)

ROOT = Path(__file__).resolve().parents[1]
KERNEL_BUILD_REQUIRES = ["numpy>=2.0", "scipy>=1.13", "numba>=0.68", "daqp>=0.10"]
"""What compiling the kernels needs besides setuptools: the runtime dependencies the packaged scenarios'
runs import (``tests/test_packaging.py`` holds them to ``pyproject.toml``'s). Only a wheel's build asks
for them: an editable install or an sdist needs setuptools alone."""


def get_requires_for_build_wheel(config_settings: dict | None = None) -> list[str]:
    requires = list(_setuptools.get_requires_for_build_wheel(config_settings))
    if os.environ.get("VSMPC_BUILD_KERNELS", "1") != "0":
        requires += KERNEL_BUILD_REQUIRES
    return requires


def build_wheel(
    wheel_directory: str, config_settings: dict | None = None, metadata_directory: str | None = None
) -> str:
    name = _setuptools.build_wheel(wheel_directory, config_settings, metadata_directory)
    if os.environ.get("VSMPC_BUILD_KERNELS", "1") != "0":
        _add_kernels(Path(wheel_directory) / name)
    return name


def _add_kernels(wheel: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MPLBACKEND": "Agg"}
        env.pop("NUMBA_CPU_NAME", None)
        env.pop("VSMPC_CACHE_DIR", None)
        done = subprocess.run(
            [sys.executable, "-m", "vsmpc.warm_up", "--build", tmp],
            env=env,
            cwd=tmp,
            capture_output=True,
            text=True,
        )
        files = sorted(Path(tmp).glob("*.nb[ic]"))
        if done.returncode != 0 or not files:
            print(
                f"vsmpc: the wheel carries no compiled kernels (they are compiled on first use): {done.stderr[-500:]}",
                file=sys.stderr,
            )
            return
        with zipfile.ZipFile(wheel) as zf:
            entries = {info.filename: zf.read(info) for info in zf.infolist()}
        record = next(n for n in entries if n.endswith(".dist-info/RECORD"))
        lines = entries[record].decode().splitlines()
        for f in files:
            arc = f"vsmpc/_kernels/{f.name}"
            data = f.read_bytes()
            entries[arc] = data
            digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
            lines.insert(len(lines) - 1, f"{arc},sha256={digest},{len(data)}")
        entries[record] = ("\n".join(lines) + "\n").encode()
        tmp_wheel = wheel.with_suffix(".tmp")
        with zipfile.ZipFile(tmp_wheel, "w", zipfile.ZIP_DEFLATED) as zf:
            for arcname in sorted(entries, key=lambda n: (n == record, n)):  # RECORD last
                zf.writestr(arcname, entries[arcname])
        tmp_wheel.replace(wheel)
        print(f"vsmpc: the wheel carries {len(files)} compiled kernel files", file=sys.stderr)
