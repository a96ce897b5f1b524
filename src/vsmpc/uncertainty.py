"""Position uncertainties p_j, their thresholds and the target selection, eqs (17)–(26).

Index j = 0 is the camera (corrected by the landmark), j = i the robot i. σ_0 = σ_c. The tolerances
(22) that the selection sets are in :mod:`vsmpc.problem`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vsmpc.models import CAMERA_MODELS, ROBOT_MODELS
from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def sigmas(s: Scenario) -> FloatArray:
    """σ_j for j = 0 … N_r: (σ_c, σ_1, …, σ_Nr) [m/s], each its model's noise bound
    (:meth:`~vsmpc.models.spec.ModelSpec.noise_bound`).

    For the paper's models it is the scenario's σ; for a unicycle robot the isotropic bound
    max(σ_v, ℓ σ_ω) of its reference point's linearised noise (docs/interpretation.md §13)."""
    camera = CAMERA_MODELS.get(s.camera.model).noise_bound(s.camera)
    return np.array([camera, *(ROBOT_MODELS.get(r.model).noise_bound(r) for r in s.robots)])


@dataclass(frozen=True)
class Thresholds:
    """Nmin_j, eqs (25)–(26), kept real-valued, and p_max_j, eq. (23)."""

    n_min: FloatArray
    p_max: FloatArray


def thresholds(s: Scenario) -> Thresholds:
    """Nmin_i = ``|δ⁻|``² / (9 τ² (σ_c² + σ_i²)) (25), Nmin_0 = min_i Nmin_i (26),
    p_max_j = σ_s² + Nmin_j τ² σ_j² (23)."""
    sig = sigmas(s)
    d2 = s.tolerance.delta_minus**2
    n_robot = d2 / (9 * s.tau**2 * (sig[0] ** 2 + sig[1:] ** 2))
    n_min = np.concatenate([[n_robot.min()], n_robot])
    p_max = s.sensor.sigma**2 + n_min * s.tau**2 * sig**2
    return Thresholds(n_min=n_min, p_max=p_max)


def predict(p: FloatArray, seen: BoolArray, horizon: int, tau: float, sig: FloatArray, sigma_s: float) -> FloatArray:
    """Eq. (19) literally: p_j(t_{k+N}) = σ_s² if j was seen at t_k, else p_j(t_k) + N τ² σ_j²."""
    return np.where(seen, sigma_s**2, p + horizon * tau**2 * sig**2)


def propagate(p: FloatArray, tau: float, sig: FloatArray) -> FloatArray:
    """Eq. (18): p_j(t_{k+1}) = p_j(t_k) + τ² σ_j²."""
    return p + tau**2 * sig**2


def select(p_pred: FloatArray, p_max: FloatArray) -> int:
    """Eq. (20) read as its prose (docs/interpretation.md §4): the target to correct next.

    If any p_j(t_{k+N}) ≥ p_max_j, the j with the largest excess p_j(t_{k+N}) − p_max_j;
    otherwise the j with the smallest p_j(t_{k+N}). Ties go to the lowest index.
    """
    excess = p_pred - p_max
    j = int(excess.argmax())  # argmax returns the first maximum: lowest index
    if excess[j] >= 0:  # some excess is ≥ 0 exactly when the largest is
        return j
    return int(p_pred.argmin())
