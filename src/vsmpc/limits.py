"""Ranges of a scenario's numbers and the two checks every number and integer goes through.

A leaf module (it imports only :mod:`vsmpc.errors`), shared by :mod:`vsmpc.scenario`,
the models (:mod:`vsmpc.models`) and the scenario file reader, which re-export these names.
"""

from __future__ import annotations

import math
import re
import unicodedata
from typing import Any

from vsmpc.errors import InputError

MAX_HORIZON = 10_000
MAX_ROBOTS = 200
"""Most robots a scenario may have. The benchmarks go to 100 (a ``dp`` step at N = 400 takes 2–3 ms)."""
MAX_STEPS = 10_000_000
MEMORY_LIMIT = 4 * 2**30
"""Most memory one run may need [bytes] (4 GiB): its log, noise and desired paths, and the solver's
matrices. Past it a run is refused before it starts (a 2-core, 24 GiB machine runs two at once)."""
FORCED_TABLE_BYTES = 64 * 2**20
"""Largest table of the robots' forced predictions a compiled fleet loop keeps [bytes]
(``vsmpc.fleet.engine._forced_table``; past it each step computes them)."""
SOLVER_BYTES_PER_N2 = {"qp": 800, "cobyla": 100, "dp": 0, "baseline": 0}
"""The backends' dense matrices per N² (DAQP: four workspaces of (3N)×(5N) and (3N)²)."""


MAX_LENGTH = 1e6
"""Largest magnitude of a position, size, tolerance or field-of-view bound [m]."""
MAX_SPEED = 1e3
"""Largest magnitude of a velocity, velocity bound or noise level σ [m/s]."""
MIN_SPEED = 1e-6
"""Smallest magnitude of a camera velocity bound [m/s]."""
MAX_ANGULAR = 1e3
"""Largest angular speed or frequency of a trajectory [rad/s]; the smallest non-zero one is 1e-6."""
MAX_TIME = 1e9
"""Largest magnitude of a waypoint time [s] (times may be negative: a path defined before t₀)."""
MIN_TAU, MAX_TAU = 1e-4, 10.0
"""Range of the sampling period τ [s]."""
MAX_PHASE = 1e6
"""Largest magnitude of a phase [rad]."""
MIN_SIGMA = 1e-9
"""Smallest noise level σ [m/s or m]: below it, variances p_j (≈ σ²) underflow the thresholds' precision."""
_RANGES: dict[str, tuple[float, float]] = {
    "length": (-MAX_LENGTH, MAX_LENGTH),
    "speed": (-MAX_SPEED, MAX_SPEED),
    "angular": (-MAX_ANGULAR, MAX_ANGULAR),
    "time": (-MAX_TIME, MAX_TIME),
    "phase": (-MAX_PHASE, MAX_PHASE),
}


def check_number(
    field: str, value: Any, *, positive: bool = False, limit: float | None = None, minimum: float | None = None
) -> float:
    """A real number, finite (and > 0 if ``positive``, abs(v) ≤ ``limit``, v ≥ ``minimum``), as ``float``;
    else InputError naming ``field``.

    The one rule for every number of a scenario, shared by the TOML reader and :func:`validate`.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(field, value, "expected a number")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the float range
        raise InputError(field, f"{str(value)[:20]}…", "too large") from None
    if not math.isfinite(value):
        raise InputError(field, value, "must be finite")
    if positive and value <= 0:
        raise InputError(field, value, "must be > 0")
    if minimum is not None and value < minimum:
        raise InputError(field, value, f"must be >= {minimum:g}")
    if limit is not None and abs(value) > limit:
        low = minimum if minimum is not None else 0.0 if positive else -limit
        problem = f"must be <= {limit:g}" if low >= 0 else f"must be between {low:g} and {limit:g}"
        raise InputError(field, value, problem)
    return value


def check_integer(field: str, value: Any, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (not a bool), at least ``minimum`` and at most ``maximum``; else InputError naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(field, value, "expected an integer")
    if minimum is not None and value < minimum:
        raise InputError(field, value, f"must be >= {minimum}")
    if maximum is not None and value > maximum:
        raise InputError(field, value if value < 10**20 else f"{str(value)[:20]}…", f"must be <= {maximum}")
    return value


MAX_NAME = 200
"""Longest scenario name [characters]."""
MAX_FOLDER_NAME = 64
"""Longest folder name derived from a scenario's name (:func:`folder_name`)."""
_SAFE = re.compile(r"[A-Za-z0-9._-]{1,64}")


def check_name(field: str, value: Any) -> str:
    """A scenario's name: any printable text (letters of every script, spaces, punctuation), 1 to
    :data:`MAX_NAME` characters, no control or other non-printable characters; else InputError.

    The name is not a path: the default run folder is made of :func:`folder_name`."""
    if not isinstance(value, str):
        raise InputError(field, value, "expected a string")
    if not 1 <= len(value) <= MAX_NAME or not value.isprintable():
        raise InputError(field, value, f"expected printable text of 1 to {MAX_NAME} characters (no control characters)")
    return value


def folder_name(name: str) -> str:
    """A safe folder name for the scenario name ``name`` (the start of its default run folder,
    ``runs/<folder_name>-N…``): only ASCII letters, digits and ``._-``, never a path.

    A name made of those already (every name of earlier versions) is kept as it is. Any other is
    decomposed (NFKD: ``ü`` → ``u`` and a diaeresis, which is dropped), every run of other
    characters becomes one ``-``, leading and trailing ``.`` and ``-`` are dropped, and it is cut
    to :data:`MAX_FOLDER_NAME` characters; nothing left gives ``scenario``. ``Szenario ü 日本`` →
    ``Szenario-u``, ``../../x`` → ``x``.
    """
    if _SAFE.fullmatch(name) and name not in (".", ".."):
        return name
    text = "".join(c for c in unicodedata.normalize("NFKD", name) if not unicodedata.combining(c))
    text = re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip(".-")
    return text[:MAX_FOLDER_NAME].rstrip(".-") or "scenario"
