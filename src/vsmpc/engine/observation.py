"""The compiled loop's observation: the world's measurement (:mod:`vsmpc.world`, the paper's square
sensor), the paper's estimator and the per-axis Kalman filter (:mod:`vsmpc.estimators`), written again as
loops expression for expression (see :mod:`vsmpc.engine.kernels`); :func:`observe` is
:meth:`vsmpc.closed_loop.ClosedLoop._observe`."""

from __future__ import annotations

import numba
import numpy as np

from vsmpc.compiled import jit
from vsmpc.engine.state import I_K, PAPER, BoolArray, FloatArray, IntArray
from vsmpc.estimators.kalman import fuse


# ----------------------------------------------------------------------------------------------- world
@jit
def measure(
    k: int,
    camera: FloatArray,
    robots: FloatArray,
    z: FloatArray,
    sigma_s: float,
    landmark: FloatArray,
    fov_min: FloatArray,
    fov_max: FloatArray,
    values: FloatArray,
    seen: BoolArray,
) -> None:
    """(9)–(12) as the square sensor does: values = relative position + σ_s z, in view on both axes."""
    nt = values.shape[0]
    for j in range(nt):
        for ax in range(2):
            noise = sigma_s * z[k, j, ax]
            if j == 0:
                values[0, ax] = camera[ax] - landmark[ax] + noise
            else:
                values[j, ax] = robots[j - 1, ax] - camera[ax] + noise
        inside = True
        for ax in range(2):
            if not (values[j, ax] >= fov_min[ax]) or not (values[j, ax] <= fov_max[ax]):
                inside = False
        seen[j] = inside


# ----------------------------------------------------------------------------------------------- estimators
@jit
def paper_correct(
    values: FloatArray,
    seen: BoolArray,
    landmark: FloatArray,
    sigma_s2: float,
    cm: FloatArray,
    rm: FloatArray,
    p: FloatArray,
) -> None:
    """(12), (17), landmark first: c_m ← s̄_c + m, r_im ← s̄_i + c_m (the corrected c_m), p_j ← σ_s²."""
    if seen[0]:
        for ax in range(2):
            cm[ax] = values[0, ax] + landmark[ax]
    for i in range(rm.shape[0]):
        if seen[i + 1]:
            for ax in range(2):
                rm[i, ax] = values[i + 1, ax] + cm[ax]
    for j in range(p.size):
        if seen[j]:
            p[j] = sigma_s2


@jit
def kalman_correct(
    values: FloatArray,
    seen: BoolArray,
    landmark: FloatArray,
    r: float,
    mean: FloatArray,
    P: FloatArray,
    eye: FloatArray,
) -> FloatArray:
    """:meth:`vsmpc.estimators.kalman.KalmanEstimator.correct`: the estimator's own
    :func:`~vsmpc.estimators.kalman.fuse`, called in object mode (numpy's BLAS and LAPACK, bit for bit, a
    few µs a sighting). Updates ``mean`` in place and returns the new P."""
    if not seen.any():
        return P
    with numba.objmode(new_mean="float64[:, :]", new_p="float64[:, :]"):
        new_mean, new_p = fuse(mean, P, values, seen, landmark, r, eye)
    mean[:, :] = new_mean
    return new_p


@jit
def kalman_publish(
    P: FloatArray, cm: FloatArray, rm: FloatArray, mean: FloatArray, p: FloatArray, covariance: FloatArray
) -> None:
    """The views of the filter: models, visibility variances (P_00; P_ii + P_00 − 2 P_0i), marginal covariances."""
    n = P.shape[0]
    d = np.empty(n)
    for j in range(n):
        d[j] = P[j, j]
    for j in range(n):
        p[j] = d[j] + d[0] - 2.0 * P[0, j]
    p[0] = d[0]
    for ax in range(2):
        cm[ax] = mean[0, ax]
    for i in range(rm.shape[0]):
        for ax in range(2):
            rm[i, ax] = mean[i + 1, ax]
    for j in range(n):
        covariance[j, 0, 0] = d[j] * 1.0
        covariance[j, 0, 1] = d[j] * 0.0
        covariance[j, 1, 0] = d[j] * 0.0
        covariance[j, 1, 1] = d[j] * 1.0


@jit
def paper_covariance(p: FloatArray, covariance: FloatArray) -> None:
    """p_j · I (the paper's estimator's covariance)."""
    for j in range(p.size):
        covariance[j, 0, 0] = p[j] * 1.0
        covariance[j, 0, 1] = p[j] * 0.0
        covariance[j, 1, 0] = p[j] * 0.0
        covariance[j, 1, 1] = p[j] * 1.0


@jit
def observe(k: int, s_int: IntArray, world: tuple, est: tuple, const: tuple, log: tuple) -> None:
    """Measure and correct at t_k, predict (19), record the state: :meth:`vsmpc.closed_loop.ClosedLoop._observe`."""
    camera, robots = world
    kind, cm, rm, p, seen, mean, P, covariance, predicted, values = est
    (z, sigma_s, sigma_s2, landmark, fov_min, fov_max, eye, add_n, _thresholds) = const
    (l_camera, l_cm, l_robots, l_rm, l_p, l_seen, l_cov, l_meas, l_sigma) = log
    measure(k, camera, robots, z, sigma_s, landmark, fov_min, fov_max, values, seen)
    if kind == PAPER:
        paper_correct(values, seen, landmark, sigma_s2, cm, rm, p)
        paper_covariance(p, covariance)
        for j in range(p.size):
            predicted[j] = sigma_s2 if seen[j] else p[j] + add_n[j]
    else:
        P[:, :] = kalman_correct(values, seen, landmark, sigma_s2, mean, P, eye)
        kalman_publish(P, cm, rm, mean, p, covariance)
        for j in range(p.size):
            predicted[j] = p[j] + add_n[j]
    l_camera[k], l_cm[k], l_robots[k], l_rm[k] = camera, cm, robots, rm
    l_p[k], l_seen[k], l_cov[k], l_meas[k] = p, seen, covariance, values
    l_sigma[k] = sigma_s
    s_int[I_K] = k
