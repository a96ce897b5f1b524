"""Kernels compiled without numba's reference counting (vsmpc.compiled.bare_jit): the same numbers as the plain
Python function, a bare kernel that would allocate refused at compile time, its cache entries apart from a
counted kernel's, and the hot kernels bare."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vsmpc import kernel_cache
from vsmpc.backends import chain, dp
from vsmpc.compiled import NUMBA_ERROR, bare_jit, jit
from vsmpc.controllers import routes
from vsmpc.engine import policies, prediction
from vsmpc.fleet import kernels as fleet_kernels

pytestmark = pytest.mark.skipif(NUMBA_ERROR is not None, reason="numba is a dependency; these test its kernels")


def _problem(rng: np.random.Generator, n: int) -> tuple:
    """A chain problem of the paper's magnitudes (h = 6, W = 6000, τu± = ±0.12 m) with a box around a walk."""
    walk = rng.uniform(-3.0, 3.0) + np.cumsum(rng.normal(0.0, 0.05, n))
    f = -2.0 * (walk + rng.normal(0.0, 0.3, n))
    lo, hi = walk - rng.uniform(0.0, 0.3), walk + rng.uniform(0.0, 0.3)
    olo, ohi = walk - 0.5 + rng.normal(0.0, 0.3, n), walk + 0.5 + rng.normal(0.0, 0.3, n)
    return 6.0, f, 6000.0, lo, hi, olo, ohi, bool(rng.integers(2)), float(rng.uniform(-3, 3)), -0.12, 0.12


@pytest.mark.parametrize("seed", range(6))
def test_the_bare_chain_solver_gives_the_python_function_s_numbers_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 22
    args = _problem(rng, n)
    solve: Any = chain.dp_axis
    work, c = np.empty(chain.workspace_size(n)), np.empty(n)
    solve(*args, work, c)
    work_py, c_py = np.empty(chain.workspace_size(n)), np.empty(n)
    solve.py_func(*args, work_py, c_py)
    assert np.array_equal(c, c_py)


def test_a_bare_kernel_that_allocates_is_refused_when_it_compiles() -> None:
    @bare_jit
    def allocates(n: int) -> float:
        return float(np.zeros(n).sum())

    from numba.core.errors import NumbaError

    with pytest.raises(NumbaError):  # the array cannot be created without the reference counts
        allocates(3)


def test_a_bare_kernel_reads_and_writes_its_caller_s_arrays_and_views() -> None:
    @bare_jit
    def scale(x: np.ndarray, out: np.ndarray) -> None:
        half = x[: x.size // 2]
        for i in range(half.size):
            out[i] = 2.0 * half[i]

    @jit
    def caller(n: int) -> np.ndarray:
        x = np.arange(n) * 1.0
        out = np.zeros(n // 2)
        scale(x, out)
        return out

    assert np.array_equal(caller(10), 2.0 * np.arange(5))


def test_bare_and_counted_entries_of_one_kernel_are_kept_apart() -> None:
    def f(x: float) -> float:
        return x

    bare = kernel_cache.kernel_cache(f, bare=True)._impl.locator.get_disambiguator()
    counted = kernel_cache.kernel_cache(f)._impl.locator.get_disambiguator()
    assert bare != counted and bare.endswith("-bare")


@pytest.mark.parametrize(
    "kernel",
    [
        chain.dp_axis,
        chain._add_jump,
        dp._lean_step,
        dp._lean_solve,
        dp._box,
        dp.cuts,
        prediction.start_prediction,
        routes.legs_into,
        routes.evaluate_orders,
        routes.orders_into,
        routes.stable_order,
        routes.search_budget_into,
        policies._viewpoint,
        policies.viewpoints,
        policies.lookahead,
        policies.lookahead_choose,
        policies.deadlines,
        policies.search_step,
        policies.search_walk,
        fleet_kernels._shared_parts,
        fleet_kernels._shared_lean_step,
        fleet_kernels._views,
        fleet_kernels._observe,
    ],
    ids=lambda k: k.py_func.__qualname__,
)
def test_the_step_s_hot_kernels_are_bare(kernel: object) -> None:
    assert kernel.targetoptions.get("_nrt") is False  # type: ignore[attr-defined]
