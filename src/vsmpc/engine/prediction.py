"""The robots' prediction over the horizon in compiled code (:class:`vsmpc.models.robot.point.PointPredictor`'s
arithmetic): the closed-form operator of each gain group, split into the part the desired positions alone set
(:func:`forced_prediction`, the same BLAS product as the Python predictor: a loop may keep it once a step k for
every run, as the compiled fleet loop does) and the robots' models' part (:func:`start_prediction`), or the
step-by-step recursion above the operator's size. Used by the compiled loop (:mod:`vsmpc.engine.kernels`) and
the compiled fleet loop (:mod:`vsmpc.fleet.kernels`)."""

from __future__ import annotations

import numpy as np

from vsmpc.compiled import bare_jit, jit, point_prediction
from vsmpc.engine.state import FloatArray, IntArray


@jit
def predict_point_robots(
    rm: FloatArray,
    window: FloatArray,
    gains: FloatArray,
    tau: float,
    operator: bool,
    ops: FloatArray,
    powers: FloatArray,
    groups: IntArray,
    out: FloatArray,
) -> None:
    """:class:`vsmpc.models.robot.point.PointPredictor`: the closed-form operator of each gain group (a BLAS
    product, the same shapes as the Python predictor: :func:`forced_prediction`, then
    :func:`start_prediction`), or the compiled recursion."""
    if not operator:
        point_prediction(rm, window, gains, tau, out)
        return
    forced_prediction(window, ops, groups, out)
    start_prediction(rm, out, powers, groups, out)


@jit
def forced_prediction(window: FloatArray, ops: FloatArray, groups: IntArray, out: FloatArray) -> None:
    """The part of the operator's prediction that the desired positions ``window`` (N, N_r, 2) alone set (each
    gain group's BLAS product of its operator with its robots' window) into ``out`` (N, N_r, 2): the same for
    every run of a scenario, so a loop may compute it once a step k (:func:`start_prediction` adds the rest)."""
    n, nr = window.shape[0], window.shape[1]
    n_groups = ops.shape[0]
    if n_groups == 1:
        forced = np.dot(ops[0], window.reshape(n, nr * 2))
        for t in range(n):
            for i in range(nr):
                for ax in range(2):
                    out[t, i, ax] = forced[t, i * 2 + ax]
        return
    for g in range(n_groups):
        members = np.nonzero(groups == g)[0]
        size = members.size
        w = np.empty((n, size, 2))
        for t in range(n):
            for q in range(size):
                for ax in range(2):
                    w[t, q, ax] = window[t, members[q], ax]
        forced = np.dot(ops[g], w.reshape(n, size * 2))
        for t in range(n):
            for q in range(size):
                for ax in range(2):
                    out[t, members[q], ax] = forced[t, q * 2 + ax]


@bare_jit
def start_prediction(rm: FloatArray, forced: FloatArray, powers: FloatArray, groups: IntArray, out: FloatArray) -> None:
    """The operator's prediction from its forced part (:func:`forced_prediction`, (N, N_r, 2)) and the robots'
    models r_im(t_k) ``rm``: forced + A_g^t r_im, per gain group g (``out`` may be ``forced`` itself)."""
    for t in range(forced.shape[0]):
        for i in range(forced.shape[1]):
            for ax in range(2):
                out[t, i, ax] = forced[t, i, ax] + powers[groups[i], t] * rm[i, ax]
