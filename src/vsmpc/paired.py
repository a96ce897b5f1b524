"""Paired statistics between two cells of sweeps: the runs of the same seed, compared (``vsmpc stats``).

Every cell of a sweep runs every seed, and the same seed gives the same noise in every cell and in
every sweep of the same scenario (:mod:`vsmpc.sweep`), so two cells are compared on **pairs of
runs**: the seeds that both cells ran to the end (``status`` ``ok``); a seed that one cell lacks or
whose run raised is left out of both, and :class:`Pairing` says which.

On those pairs:

- ``strict``, ``held`` and ``success``: each cell's count with its 95 % Wilson interval
  (:func:`vsmpc.stats.wilson`), and McNemar's exact test (:func:`mcnemar`): the two-sided binomial
  test, p = 1/2, on the discordant pairs (the seeds one cell passes and the other fails). ``held``
  is counted on the pairs whose two rows record it (rows of a vsmpc before ``held`` have none);
- the camera's path length (``camera_distance``; a fleet's cameras' paths summed) and the worst
  tracking error (per run, the largest over robots of max_k ``|r_i − r_i,nominal|``, the largest of
  ``tracking_error_nominal``): the medians,
  the median of the paired differences A − B, and Wilcoxon's signed-rank test (:func:`signed_rank`,
  :func:`scipy.stats.wilcoxon`: zero differences dropped, the exact distribution for small samples
  without ties, the normal approximation otherwise).

From Python: :func:`compare` on two lists of rows (``results.jsonl``'s, :func:`vsmpc.sweep.load_rows`),
or :func:`compare_cells` on two sweep folders and two cell specifications (:func:`select_cell`). Every
result is a frozen dataclass; ``to_dict()`` gives its JSON form (NaN as None), ``format()`` the text
that ``vsmpc stats`` prints.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vsmpc.errors import InputError
from vsmpc.stats import wilson

__all__ = [
    "McNemar",
    "PairedComparison",
    "Pairing",
    "Proportion",
    "SignedRank",
    "SweepCells",
    "cell_label",
    "compare",
    "compare_cells",
    "compare_sweeps",
    "differences",
    "mcnemar",
    "pair_by_seed",
    "read_sweep",
    "select_cell",
    "signed_rank",
]

FLAGS = ("strict", "held", "success")
"""The pass/fail metrics compared with McNemar's test, in the order printed."""


LABELS = {"camera_distance": "camera path [m]", "worst_tracking_error": "worst tracking error [m]"}
"""The printed names of the signed-rank tests' metrics (their keys in ``to_dict()``)."""


def _json(v: Any) -> Any:
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


@dataclass(frozen=True)
class Proportion:
    """``k`` of ``n`` runs, with the 95 % Wilson interval [lo, hi] (NaN when n = 0)."""

    k: int
    n: int
    lo: float
    hi: float

    @classmethod
    def of(cls, flags: Sequence[bool] | np.ndarray) -> Proportion:
        k, n = int(np.sum(np.asarray(flags, dtype=bool))), len(flags)
        return cls(k, n, *wilson(k, n))

    @property
    def rate(self) -> float:
        return self.k / self.n if self.n else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {"k": self.k, "n": self.n, "rate": _json(self.rate), "lo": _json(self.lo), "hi": _json(self.hi)}

    def format(self) -> str:
        if not self.n:
            return "-"
        return f"{self.k}/{self.n} = {self.rate:.3f} [{self.lo:.3f}, {self.hi:.3f}]"


@dataclass(frozen=True)
class McNemar:
    """McNemar's exact test on paired pass/fail results: ``a_only`` pairs pass in A and fail in B,
    ``b_only`` the reverse; ``pvalue`` is the two-sided binomial test of ``a_only`` out of
    ``a_only + b_only`` with p = 1/2 (1 when no pair is discordant)."""

    metric: str
    a: Proportion
    b: Proportion
    a_only: int
    b_only: int
    pvalue: float

    @property
    def n(self) -> int:
        """The number of pairs."""
        return self.a.n

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "pairs": self.n,
            "a": self.a.to_dict(),
            "b": self.b.to_dict(),
            "a_only": self.a_only,
            "b_only": self.b_only,
            "pvalue": _json(self.pvalue),
        }


def mcnemar(a: Sequence[bool] | np.ndarray, b: Sequence[bool] | np.ndarray, metric: str = "") -> McNemar:
    """McNemar's exact test on the paired booleans ``a[i]``, ``b[i]`` (the same seed)."""
    from scipy.stats import binomtest

    x, y = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"need two 1-D sequences of the same length, got shapes {x.shape} and {y.shape}")
    a_only, b_only = int(np.sum(x & ~y)), int(np.sum(~x & y))
    p = 1.0 if a_only + b_only == 0 else float(binomtest(a_only, a_only + b_only, 0.5).pvalue)
    return McNemar(metric, Proportion.of(x), Proportion.of(y), a_only, b_only, p)


@dataclass(frozen=True)
class SignedRank:
    """Wilcoxon's signed-rank test on paired values: the medians of A and B over the ``n`` pairs,
    the median of the differences A − B, the number of nonzero differences (the test drops the
    zeros), the statistic and the two-sided p-value (1 when every difference is zero; NaN when n = 0)."""

    metric: str
    n: int
    median_a: float
    median_b: float
    median_difference: float
    nonzero: int
    statistic: float
    pvalue: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "pairs": self.n,
            "median_a": _json(self.median_a),
            "median_b": _json(self.median_b),
            "median_difference": _json(self.median_difference),
            "nonzero": self.nonzero,
            "statistic": _json(self.statistic),
            "pvalue": _json(self.pvalue),
        }


def signed_rank(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray, metric: str = "") -> SignedRank:
    """Wilcoxon's signed-rank test on the paired values ``a[i]``, ``b[i]`` (:func:`scipy.stats.wilcoxon`)."""
    from scipy.stats import wilcoxon

    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"need two 1-D sequences of the same length, got shapes {x.shape} and {y.shape}")
    n = x.size
    if n == 0:
        nan = math.nan
        return SignedRank(metric, 0, nan, nan, nan, 0, nan, nan)
    d = x - y
    nonzero = int(np.count_nonzero(d))
    if nonzero == 0:
        statistic, p = 0.0, 1.0
    else:
        res = wilcoxon(x, y)
        statistic, p = float(res.statistic), float(res.pvalue)
    return SignedRank(metric, n, float(np.median(x)), float(np.median(y)), float(np.median(d)), nonzero, statistic, p)


# ----------------------------------------------------------------------------------------
# Pairing rows by seed


@dataclass(frozen=True)
class Pairing:
    """The runs of two cells paired by seed: ``seeds`` (ascending) that both ran with status ok, and
    their ``metrics`` in that order; the ok seeds of one cell only; the error rows of each."""

    seeds: tuple[int, ...]
    metrics_a: tuple[Mapping[str, Any], ...]
    metrics_b: tuple[Mapping[str, Any], ...]
    only_a: tuple[int, ...]
    only_b: tuple[int, ...]
    errors_a: tuple[int, ...]
    errors_b: tuple[int, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "pairs": len(self.seeds),
            "seeds": list(self.seeds),
            "only_a": list(self.only_a),
            "only_b": list(self.only_b),
            "errors_a": list(self.errors_a),
            "errors_b": list(self.errors_b),
        }


def pair_by_seed(rows_a: Iterable[Mapping[str, Any]], rows_b: Iterable[Mapping[str, Any]]) -> Pairing:
    """Pair two cells' rows (``results.jsonl`` rows: ``seed``, ``status``, ``metrics``) by seed.

    A seed is paired when both cells have an ``ok`` row for it (the first row of a seed counts, as
    :func:`vsmpc.sweep.load_rows` keeps it); the other seeds are reported, not used."""

    def split(rows: Iterable[Mapping[str, Any]]) -> tuple[dict[int, Mapping[str, Any]], set[int]]:
        ok: dict[int, Mapping[str, Any]] = {}
        errors: set[int] = set()
        for r in rows:
            seed = int(r["seed"])
            if seed in ok or seed in errors:
                continue
            if r.get("status") == "ok":
                ok[seed] = r["metrics"]
            else:
                errors.add(seed)
        return ok, errors

    ok_a, err_a = split(rows_a)
    ok_b, err_b = split(rows_b)
    seeds = tuple(sorted(set(ok_a) & set(ok_b)))
    return Pairing(
        seeds=seeds,
        metrics_a=tuple(ok_a[s] for s in seeds),
        metrics_b=tuple(ok_b[s] for s in seeds),
        only_a=tuple(sorted(set(ok_a) - set(ok_b))),
        only_b=tuple(sorted(set(ok_b) - set(ok_a))),
        errors_a=tuple(sorted(err_a)),
        errors_b=tuple(sorted(err_b)),
    )


def _worst_tracking(m: Mapping[str, Any]) -> float:
    return float(max(m["tracking_error_nominal"]))


def _path(m: Mapping[str, Any]) -> float:
    """The camera's path length; a fleet run's (one per camera, :mod:`vsmpc.fleet.sweep`) summed."""
    v = m["camera_distance"]
    return float(sum(v)) if isinstance(v, list) else float(v)


# ----------------------------------------------------------------------------------------
# The comparison


@dataclass(frozen=True)
class PairedComparison:
    """Cell A against cell B on the seeds both ran (:func:`compare`)."""

    a: str
    b: str
    pairing: Pairing
    strict: McNemar
    held: McNemar
    success: McNemar
    camera_path: SignedRank
    tracking_error: SignedRank

    @property
    def tests(self) -> tuple[McNemar, McNemar, McNemar]:
        return (self.strict, self.held, self.success)

    @property
    def ranks(self) -> tuple[SignedRank, SignedRank]:
        return (self.camera_path, self.tracking_error)

    def to_dict(self) -> dict[str, Any]:
        return {
            "a": self.a,
            "b": self.b,
            "pairing": self.pairing.to_dict(),
            "mcnemar": {t.metric: t.to_dict() for t in self.tests},
            "wilcoxon": {r.metric: r.to_dict() for r in self.ranks},
        }

    def format(self) -> str:
        """The comparison as text: the pairing, the counts and McNemar's tests, the signed-rank tests."""
        p = self.pairing
        out = [f"A: {self.a}", f"B: {self.b}"]
        left = []
        for name, seeds in (
            ("ok in A only", p.only_a),
            ("ok in B only", p.only_b),
            ("errors in A", p.errors_a),
            ("errors in B", p.errors_b),
        ):
            if seeds:
                left.append(f"{name} {_seed_list(seeds)}")
        out.append(
            f"paired by seed: {len(p.seeds)} seed{'s' if len(p.seeds) != 1 else ''} both ran (status ok)"
            + (f"; left out: {', '.join(left)}" if left else "; none left out")
        )
        out.append("")
        rows = [["", "A [95% CI]", "B [95% CI]", "A only", "B only", "McNemar p"]]
        for t in self.tests:
            if t.n == 0:
                rows.append([t.metric, "-", "-", "-", "-", "-"])
                continue
            pairs = "" if t.n == len(p.seeds) else f" (of {t.n} pairs)"
            rows.append([t.metric + pairs, t.a.format(), t.b.format(), str(t.a_only), str(t.b_only), f"{t.pvalue:.3g}"])
        out += _aligned(rows)
        out.append("")
        rows = [["", "median A", "median B", "median(A-B)", "nonzero", "W", "Wilcoxon p"]]
        for r in self.ranks:
            if r.n == 0:
                rows.append([LABELS.get(r.metric, r.metric), "-", "-", "-", "-", "-", "-"])
                continue
            pairs = "" if r.n == len(p.seeds) else f" (of {r.n} pairs)"
            rows.append(
                [
                    LABELS.get(r.metric, r.metric) + pairs,
                    f"{r.median_a:.4g}",
                    f"{r.median_b:.4g}",
                    f"{r.median_difference:+.4g}",
                    str(r.nonzero),
                    f"{r.statistic:g}",
                    f"{r.pvalue:.3g}",
                ]
            )
        out += _aligned(rows)
        return "\n".join(out)


def _aligned(rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return [
        "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))).rstrip()
        for r in rows
    ]


def _seed_list(seeds: Sequence[int], limit: int = 10) -> str:
    shown = ", ".join(str(s) for s in seeds[:limit])
    more = f", … ({len(seeds)} seeds)" if len(seeds) > limit else ""
    return shown + more


def compare(
    rows_a: Iterable[Mapping[str, Any]], rows_b: Iterable[Mapping[str, Any]], a: str = "A", b: str = "B"
) -> PairedComparison:
    """Cell A (``rows_a``, its rows of ``results.jsonl``) against cell B on the seeds both ran.

    InputError when no seed is paired (a comparison on nothing)."""
    p = pair_by_seed(rows_a, rows_b)
    if not p.seeds:
        raise InputError(
            "--pair",
            f"{a} / {b}",
            f"no seed that both cells ran to the end (ok seeds: A {len(p.only_a)}, B {len(p.only_b)})",
        )
    tests = {}
    for name in FLAGS:
        both = [
            (ma[name], mb[name]) for ma, mb in zip(p.metrics_a, p.metrics_b, strict=True) if name in ma and name in mb
        ]
        tests[name] = mcnemar([x for x, _ in both], [y for _, y in both], name)
    path = [
        (_path(ma), _path(mb))
        for ma, mb in zip(p.metrics_a, p.metrics_b, strict=True)
        if "camera_distance" in ma and "camera_distance" in mb
    ]
    track_a = [_worst_tracking(m) for m in p.metrics_a]
    track_b = [_worst_tracking(m) for m in p.metrics_b]
    return PairedComparison(
        a=a,
        b=b,
        pairing=p,
        strict=tests["strict"],
        held=tests["held"],
        success=tests["success"],
        camera_path=signed_rank([x for x, _ in path], [y for _, y in path], "camera_distance"),
        tracking_error=signed_rank(track_a, track_b, "worst_tracking_error"),
    )


# ----------------------------------------------------------------------------------------
# Sweep folders and cells


@dataclass(frozen=True)
class SweepCells:
    """A sweep folder's parameters (name, values), its cells (in sweep order) and its rows."""

    folder: Path
    parameters: tuple[tuple[str, tuple[Any, ...]], ...]
    cells: tuple[dict[str, Any], ...]
    rows: tuple[dict[str, Any], ...]
    scenario: Any = None
    """The base scenario as ``sweep.json`` records it (a dict)."""
    steps: Any = None

    def rows_of(self, cell: Mapping[str, Any]) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["cell"] == cell]

    def label(self, cell: Mapping[str, Any]) -> str:
        return cell_label(cell, self.parameters)


def read_sweep(folder: Path, option: str = "SWEEP_DIR") -> SweepCells:
    """The parameters, cells and rows of the sweep folder ``folder``; InputError naming ``option``
    when it is not one (no folder, no ``sweep.json`` of vsmpc, a corrupt ``results.jsonl``)."""
    from vsmpc.sweep.store import load_rows, read_settings

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(option, str(folder), "not a sweep folder (not a folder)")
    if not ((folder / "sweep.json").exists() or (folder / "sweep.json").is_symlink()):
        raise InputError(option, str(folder), "not a sweep folder (no sweep.json)")
    try:
        doc = read_settings(folder, option)
    except InputError as exc:
        problem = exc.problem.removeprefix("sweep.json: ")
        raise InputError(option, str(folder), f"not a sweep folder (sweep.json: {problem})") from None
    raw = doc["settings"].get("parameters")
    try:
        parameters = tuple((str(name), tuple(values)) for name, values in raw)
        if not parameters or any(not isinstance(name, str) or not values for name, values in raw):
            raise ValueError
    except (TypeError, ValueError):
        raise InputError(option, str(folder), "not a sweep folder (sweep.json: no parameters)") from None
    names = [name for name, _ in parameters]
    cells = tuple(dict(zip(names, combo, strict=True)) for combo in itertools.product(*(v for _, v in parameters)))
    rows = tuple(load_rows(folder, repair=False, option=option))
    settings = doc["settings"]
    return SweepCells(folder, parameters, cells, rows, settings.get("scenario"), settings.get("steps"))


def differences(sweep_a: SweepCells, sweep_b: SweepCells) -> list[str]:
    """Why runs of the same seed in two sweeps may not share their noise and setting: a different base
    scenario (its name, or a field) or a different number of steps; empty when they agree."""
    out = []
    sa, sb = sweep_a.scenario, sweep_b.scenario
    if sa != sb:
        name_a = sa.get("name") if isinstance(sa, dict) else None
        name_b = sb.get("name") if isinstance(sb, dict) else None
        what = f"{name_a!r} and {name_b!r}" if name_a != name_b else f"both {name_a!r}, with different fields"
        out.append(f"the two sweeps' base scenarios differ ({what})")
    if sweep_a.steps != sweep_b.steps:
        out.append(f"the two sweeps ran different steps ({sweep_a.steps} and {sweep_b.steps})")
    return out


def _short_names(names: Sequence[str]) -> dict[str, str]:
    """Each dotted field name's last part (``controller.selection`` → ``selection``) when no other
    field ends the same, else the whole name."""
    last = [n.rsplit(".", 1)[-1] for n in names]
    return {n: (s if last.count(s) == 1 else n) for n, s in zip(names, last, strict=True)}


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def cell_label(cell: Mapping[str, Any], parameters: Sequence[tuple[str, Sequence[Any]]] = ()) -> str:
    """A cell as a user types it: ``selection=lookahead,search=true``, the fields that vary in the
    sweep (all the cell's fields when none varies), each by its shortest unambiguous name."""
    varying = [name for name, values in parameters if len(values) > 1 and name in cell]
    shown = varying or list(cell)
    short = _short_names(list(cell))
    return ",".join(f"{short[n]}={_text(cell[n])}" for n in shown)


def _value_matches(value: Any, text: str) -> bool:
    if isinstance(value, bool):
        return text.lower() in (("true", "on", "yes", "1") if value else ("false", "off", "no", "0"))
    if isinstance(value, (int, float)):
        try:
            return float(text) == float(value)
        except ValueError:
            return False
    return str(value) == text


def select_cell(sweep: SweepCells, spec: str, option: str = "--pair") -> dict[str, Any]:
    """The one cell of ``sweep`` that ``spec`` names, else InputError (listing the cells).

    ``spec`` is comma-separated ``FIELD=VALUE`` items, all of which the cell must match; FIELD is a
    cell field, or else its last or first dotted parts (``selection`` for ``controller.selection``,
    ``estimator`` for ``estimator.kind``), which must then name one field; a bare
    ``VALUE`` matches a field with that value among those that vary in the sweep (any field when none
    varies). Booleans are ``true``/``false`` (or ``on``/``off``),
    numbers compare as numbers. An empty ``spec`` names the sweep's only cell."""
    names = [name for name, _ in sweep.parameters]
    items = [item.strip() for item in spec.split(",") if item.strip()]
    cells = list(sweep.cells)
    bare = [name for name, values in sweep.parameters if len(values) > 1] or names
    for item in items:
        if "=" in item:
            field, text = (s.strip() for s in item.split("=", 1))
            fields = [n for n in names if n == field] or [
                n for n in names if n.endswith("." + field) or n.startswith(field + ".")
            ]
            if len(fields) != 1:
                what = "no field" if not fields else "several fields: " + ", ".join(fields)
                raise InputError(option, spec, f"{field!r} names {what} of {sweep.folder} (fields: {', '.join(names)})")
            cells = [c for c in cells if _value_matches(c[fields[0]], text)]
        else:
            cells = [c for c in cells if any(_value_matches(c[n], item) for n in bare)]
    every = "; ".join(sweep.label(c) for c in sweep.cells)
    if not cells:
        raise InputError(option, spec, f"matches no cell of {sweep.folder} (cells: {every})")
    if len(cells) > 1:
        raise InputError(
            option, spec, f"matches {len(cells)} cells of {sweep.folder}: {'; '.join(sweep.label(c) for c in cells)}"
        )
    return cells[0]


def _cells_text(sweep: SweepCells) -> str:
    n = len(sweep.cells)
    return f"{sweep.folder} has {n} cell{'s' if n != 1 else ''} ({'; '.join(sweep.label(c) for c in sweep.cells)})"


def _qualified(sweep: SweepCells, cell: Mapping[str, Any], two: bool) -> str:
    label = sweep.label(cell)
    return f"{label} ({sweep.folder})" if two else label


def compare_sweeps(
    sweep_a: SweepCells, cell_a: str | None, sweep_b: SweepCells | None = None, cell_b: str | None = None
) -> PairedComparison:
    """Cell ``cell_a`` of ``sweep_a`` against ``cell_b`` of ``sweep_b`` (default: the same sweep), on
    the seeds both ran (:func:`select_cell`, :func:`compare`). Without cells (None), one sweep of
    exactly two cells pairs them, and two sweeps pair their only cells."""
    two = sweep_b is not None and sweep_b is not sweep_a
    other = sweep_b if sweep_b is not None else sweep_a
    if cell_a is None and cell_b is None:
        if two:
            for sweep in (sweep_a, other):
                if len(sweep.cells) != 1:
                    raise InputError("--pair", None, f"required: {_cells_text(sweep)}, not 1")
            a, b = sweep_a.cells[0], other.cells[0]
        elif len(sweep_a.cells) != 2:
            raise InputError("--pair", None, f"required: {_cells_text(sweep_a)}, not 2")
        else:
            a, b = sweep_a.cells
    else:
        if cell_a is None or cell_b is None:
            raise InputError("--pair", cell_a if cell_b is None else cell_b, "give both cells, CELL_A and CELL_B")
        a = select_cell(sweep_a, cell_a, "--pair CELL_A")
        b = select_cell(other, cell_b, "--pair CELL_B")
        if not two and a == b:
            raise InputError("--pair", f"{cell_a} {cell_b}", f"both name the cell {sweep_a.label(a)}")
    return compare(sweep_a.rows_of(a), other.rows_of(b), _qualified(sweep_a, a, two), _qualified(other, b, two))


def compare_cells(
    folder_a: Path, cell_a: str | None, folder_b: Path | None = None, cell_b: str | None = None
) -> PairedComparison:
    """:func:`compare_sweeps` on the sweep folders ``folder_a`` and ``folder_b`` (:func:`read_sweep`)."""
    sweep_a = read_sweep(folder_a, "SWEEP_DIR")
    sweep_b = None if folder_b is None else read_sweep(folder_b, "SWEEP_DIR2")
    return compare_sweeps(sweep_a, cell_a, sweep_b, cell_b)
