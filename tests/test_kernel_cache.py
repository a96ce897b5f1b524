"""The kernel cache (vsmpc.kernel_cache): stamped by the content of a kernel's sources and its callees',
loaded by later processes, robust to damaged entries and to a folder it cannot write."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from vsmpc import kernel_cache

CALLEE = """
from vsmpc.compiled import jit

@jit
def callee(x):
    return x + {add}
"""
CALLER = """
from vsmpc.compiled import jit
from kpkg.callee import callee

@jit
def caller(x):
    return 2.0 * callee(x)
"""
SCRIPT = """
import kpkg.caller as m
value = m.caller(1.0)
d = m.caller
print(value, sum(d.stats.cache_hits.values()), sum(d.stats.cache_misses.values()))
"""


@pytest.fixture()
def pkg(tmp_path: Path) -> Path:
    root = tmp_path / "src"
    (root / "kpkg").mkdir(parents=True)
    (root / "kpkg" / "__init__.py").write_text("")
    (root / "kpkg" / "callee.py").write_text(CALLEE.format(add=1.0))
    (root / "kpkg" / "caller.py").write_text(CALLER)
    return root


def run(pkg: Path, cache: Path | str) -> tuple[float, int, int, str]:
    env = dict(
        os.environ, PYTHONPATH=f"{pkg}{os.pathsep}{os.environ.get('PYTHONPATH', '')}", VSMPC_CACHE_DIR=str(cache)
    )
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    value, hits, misses = done.stdout.split()
    return float(value), int(hits), int(misses), done.stderr


def test_the_stamp_covers_the_callees_and_ignores_file_times(pkg: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(pkg))
    import kpkg.caller as m

    files = {p.name for p in kernel_cache.dependencies(m.caller.py_func)}
    assert files == {"caller.py", "callee.py"}
    before = kernel_cache.kernel_stamp(m.caller.py_func)
    os.utime(pkg / "kpkg" / "callee.py", (1, 1))
    kernel_cache.source_stamp.cache_clear()
    assert kernel_cache.kernel_stamp(m.caller.py_func) == before
    (pkg / "kpkg" / "callee.py").write_text(CALLEE.format(add=2.0))
    kernel_cache.source_stamp.cache_clear()
    assert kernel_cache.kernel_stamp(m.caller.py_func) != before


def test_the_engine_s_stamp_covers_the_dp_and_the_policies() -> None:
    from vsmpc.engine import kernels

    names = {p.relative_to(kernel_cache.PACKAGE).as_posix() for p in kernel_cache.dependencies(kernels.run.py_func)}
    assert {"engine/kernels.py", "backends/chain.py", "backends/dp.py", "controllers/routes.py"} <= names


@pytest.mark.slow  # (subprocesses, 4 s: make test-slow, in CI)
def test_a_later_process_loads_and_an_edited_callee_recompiles_the_caller(pkg: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    assert run(pkg, cache)[:3] == (4.0, 0, 1)  # compiled, saved
    assert any(cache.glob("*caller*.nbc")) and any(cache.glob("*callee*.nbc"))
    assert run(pkg, cache)[:3] == (4.0, 1, 0)  # loaded
    (pkg / "kpkg" / "callee.py").write_text(CALLEE.format(add=2.0))
    assert run(pkg, cache)[:3] == (6.0, 0, 1)  # numba's own cache would have run the old inlined callee: 4.0


@pytest.mark.slow  # (subprocesses, 4 s: make test-slow, in CI)
def test_a_damaged_entry_is_compiled_again_and_replaced(pkg: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    run(pkg, cache)
    for entry in cache.glob("*caller*.nbc"):
        entry.write_bytes(b"not a kernel")
    assert run(pkg, cache)[:3] == (4.0, 0, 1)
    assert run(pkg, cache)[:3] == (4.0, 1, 0)


@pytest.mark.slow  # (subprocesses, 4 s: make test-slow, in CI)
def test_an_entry_swapped_with_another_kernel_s_is_compiled_again_and_replaced(pkg: Path, tmp_path: Path) -> None:
    """A cache file holding another kernel of the same signature (swapped, or copied over): the loader sees
    the other function's name in it, discards it and compiles the right one (before: a wrong kernel ran,
    or ``TypeError: _lean_step expected 8 arguments, got 5``)."""
    cache = tmp_path / "cache"
    run(pkg, cache)
    (caller,) = cache.glob("*caller*.nbc")
    (callee,) = cache.glob("*callee*.nbc")
    caller.write_bytes(callee.read_bytes())
    assert run(pkg, cache)[:3] == (4.0, 0, 1)  # callee's code would give 2.0
    assert run(pkg, cache)[:3] == (4.0, 1, 0)


def test_no_writable_folder_compiles_in_the_process_and_says_so(pkg: Path, tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    value, _, _, err = run(pkg, blocker / "kernels")  # a folder below a file cannot be made, even by root
    assert value == 4.0
    assert "no writable folder for the compiled kernels" in err
    assert len(err.strip().splitlines()) == 1


def test_a_compile_is_announced_once_and_a_load_is_not(
    pkg: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The first run's long first step is explained: one line before the first kernel compiles, none when
    every kernel loads from the cache."""
    monkeypatch.delenv("VSMPC_QUIET_COMPILE", raising=False)
    cache = tmp_path / "cache"
    first = run(pkg, cache)
    assert first[2] == 1 and first[3].count("vsmpc: compiling the solver's kernels") == 1, first[3]
    second = run(pkg, cache)
    assert second[1] == 1 and "compiling" not in second[3], second[3]
