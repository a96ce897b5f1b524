"""Estimator consistency: the normalised estimation error squared (NEES) against its chi-square band.

For target j at step k (after the step's correction) the estimation error is e = real − model
(the camera for j = 0, robot i for j = i) and its NEES ε = eᵀ P⁻¹ e, P the estimator's marginal
covariance (the log's ``covariance``). For a consistent estimator ε is χ²(2) distributed. Over M
runs (same cell, M seeds) the mean ε̄_k is χ²(2M)/M distributed, so its two-sided 95 % band is
[χ²_{2M}(0.025)/M, χ²_{2M}(0.975)/M] (Bar-Shalom, Li and Kirubarajan, *Estimation with
Applications to Tracking and Navigation*, §5.4; Stone Soup's NEES metric is the same quantity).

The report gives, per cell and target, the time average of ε̄_k, checked against that same M-run
band (a time average of correlated steps is never less spread than one step, so the M-run band is
the honest one, and wider than an M·K-sample band would be), the share of steps whose ε̄_k lies
in the band (about 95 % for a consistent estimator) and a verdict: *consistent*, *overconfident*
(above the band: the errors are larger than P says) or *conservative* (below).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

FloatArray = NDArray[np.float64]

DOF = 2
"""Degrees of freedom of one target's NEES: its two position coordinates."""
LEVEL = 0.95


def nees(arrays: dict[str, NDArray[Any]]) -> FloatArray:
    """ε_j(t_k) = eᵀ P⁻¹ e for every step and target, (K, N_r+1), from a run log's arrays."""
    err = np.concatenate(
        [(arrays["camera"] - arrays["camera_model"])[:, None], arrays["robots"] - arrays["robots_model"]], axis=1
    )
    p = arrays["covariance"]
    a, b, c, d = p[..., 0, 0], p[..., 0, 1], p[..., 1, 0], p[..., 1, 1]
    det = a * d - b * c
    ex, ey = err[..., 0], err[..., 1]
    return np.asarray((d * ex * ex - (b + c) * ex * ey + a * ey * ey) / det, dtype=np.float64)


def band(runs: int, dof: int = DOF, level: float = LEVEL) -> tuple[float, float]:
    """The two-sided ``level`` band of the mean of ``runs`` independent χ²(dof) values."""
    lo, hi = chi2.ppf([(1 - level) / 2, (1 + level) / 2], dof * runs) / runs
    return float(lo), float(hi)


@dataclass(frozen=True)
class Consistency:
    """The NEES of one cell: its series ε̄_k (K, N_r+1) over ``runs`` runs, and the band."""

    cell: dict[str, Any]
    runs: int
    series: FloatArray
    band: tuple[float, float]

    def rows(self, names: Sequence[str]) -> list[dict[str, Any]]:
        """One report row per target."""
        lo, hi = self.band
        out = []
        for j, name in enumerate(names):
            s = self.series[:, j]
            mean = float(s.mean())
            verdict = "consistent" if lo <= mean <= hi else "overconfident" if mean > hi else "conservative"
            out.append(
                {
                    **self.cell,
                    "target": name,
                    "runs": self.runs,
                    "mean_nees": mean,
                    "band_lo": lo,
                    "band_hi": hi,
                    "steps_in_band": float(np.mean((s >= lo) & (s <= hi))),
                    "verdict": verdict,
                }
            )
        return out


def of_runs(cell: dict[str, Any], per_run: Sequence[FloatArray]) -> Consistency:
    """Average the NEES series of the runs of one cell."""
    stack = np.stack(per_run)
    return Consistency(cell, stack.shape[0], stack.mean(axis=0), band(stack.shape[0]))


def plot_nees(result: Consistency, names: Sequence[str], tau: float, ax: Any) -> list[Any]:
    """ε̄_k of every target against time, and the 95 % band; returns the artists."""
    t = tau * np.arange(result.series.shape[0])
    artists: list[Any] = [ax.axhspan(*result.band, color="0.85", label=f"{LEVEL:.0%} band ({result.runs} runs)")]
    for j, name in enumerate(names):
        (line,) = ax.plot(t, result.series[:, j], lw=1.0, label=name)
        artists.append(line)
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("mean NEES (2 dof)")
    artists.append(ax.legend(loc="upper right", fontsize=7))
    return artists
