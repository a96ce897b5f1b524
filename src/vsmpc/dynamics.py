"""Kinematics of camera and robots, eqs (1)–(8), shared by the simulation and the prediction.

The real state moves as x ← x + τ (u + n) (eq. (1) discretised, n ~ N(0, σ²) per axis), the
models as x_m ← x_m + τ u (eq. (3)); both are :func:`step`. The robots' law is (8),
u_i = k (r_i* − r_im), with no feed-forward (docs/interpretation.md §9). Over a horizon the MPC predicts the robot
models with the same law along the desired trajectory, in closed form:
r_m(t_{k+n}) = a^n r_m(t_k) + Σ_{l<n} a^{n−1−l} b r*(t_{k+l}), a = 1 − τk, b = τk, which is what
:func:`step` iterated N times gives (a test checks it).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.trajectories import Trajectory

FloatArray = NDArray[np.float64]


def step(x: FloatArray, u: FloatArray, tau: float, noise: FloatArray | None = None) -> FloatArray:
    """One step of (1)/(3): x + τ (u + n); ``noise`` is n already scaled by σ (None for a model)."""
    if noise is None:
        return x + tau * u
    return x + tau * (u + noise)


def robot_control(gain: FloatArray, desired: FloatArray, model: FloatArray) -> FloatArray:
    """Eq. (8): u_i = k_i (r_i* − r_im); ``gain`` (N_r,), positions (N_r, 2)."""
    return gain[:, None] * (desired - model)


def prediction_matrices(n: int, tau: float) -> tuple[FloatArray, FloatArray]:
    """The matrices A (2N×2) and B (2N×2N) of eq. (7), coordinates interleaved (x, y)."""
    a = np.tile(np.eye(2), (n, 1))
    b = np.asarray(tau * np.kron(np.tril(np.ones((n, n))), np.eye(2)), dtype=np.float64)
    return a, b


def robot_prediction_operator(n: int, tau: float, gain: float) -> tuple[FloatArray, FloatArray]:
    """Closed-form prediction of a robot model under (8) over N steps.

    Returns ``(powers, G)`` with ``powers[n-1] = a^n`` (N,) and ``G`` (N×N) lower triangular,
    ``G[n-1, l] = b a^{n-1-l}``, so that the predicted models r_m(t_{k+1..k+N}) are
    ``powers[:, None] * r_m(t_k) + G @ r*(t_{k..k+N-1})``.
    """
    a, b = 1.0 - tau * gain, tau * gain
    idx = np.arange(n)
    expo = idx[:, None] - idx[None, :]
    g = np.where(expo >= 0, b * a ** np.maximum(expo, 0), 0.0).astype(np.float64)
    return np.asarray(a ** (idx + 1.0), dtype=np.float64), g


def desired_table(trajectories: tuple[Trajectory, ...], tau: float, n_samples: int) -> FloatArray:
    """r_i*(t_k) for k = 0 … n_samples−1, shape (n_samples, N_r, 2): sampled once per run."""
    t = tau * np.arange(n_samples, dtype=np.float64)
    return np.stack([traj.position(t) for traj in trajectories], axis=1)


def nominal_loop(start: FloatArray, gain: FloatArray, desired: FloatArray, tau: float) -> FloatArray:
    """The nominal closed loop (docs/interpretation.md §9): law (8) with a perfect model and no noise.

    ``start`` (N_r, 2), ``desired`` (K, N_r, 2); returns the positions at t_0 … t_{K−1}, (K, N_r, 2).
    """
    out = np.empty_like(desired)
    r = np.array(start, dtype=float)
    for k in range(desired.shape[0]):
        out[k] = r
        r = step(r, robot_control(gain, desired[k], r), tau)
    return out
