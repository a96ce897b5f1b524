"""An oracle for upper-bound studies: the paper's estimator whose models are the real positions.

At every step the camera model and the robot models *are* the real positions, c_m = c and
r_im = r_i: no drift, no error. Everything else is the paper's estimator (:mod:`vsmpc.estimators.paper`):
a target seen (its noisy measurement in view, (12)) resets p_j to σ_s² (17), an unseen one grows by
τ²σ_j² (18), the prediction is (19) and the thresholds (23)–(26). So the selection rule and the
strict criterion keep their meaning, and a run measures what the scheduling achieves when the
estimation is perfect: the gap to a real estimator's run on the same seed is what estimation costs
(docs/interpretation.md §14).

It needs the truth, which only a simulated world gives (:attr:`vsmpc.messages.Measurement.truth`;
a replayed log gives it back from its ``camera`` and ``robots`` arrays): a measurement without it is
refused. Its covariance is the paper's p_j·I, which the zero errors make meaningless for a NEES.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.estimators.paper import PaperEstimator
from vsmpc.messages import Measurement

BoolArray = NDArray[np.bool_]


class OracleEstimator(PaperEstimator):
    """The paper's uncertainties (17)–(19) with the real positions as models (module docstring)."""

    name = "oracle"

    def correct(self, measurement: Measurement) -> BoolArray:
        seen = super().correct(measurement)
        truth = measurement.truth
        if truth is None:
            raise InputError(
                "estimator.kind",
                "oracle",
                "needs the real positions, which only a simulated world "
                "(or a replayed log) gives: use paper or kalman with a measurement source without them",
            )
        self.camera_model = np.array(truth["camera"], dtype=float)
        self.robots_model = np.array(truth["robots"], dtype=float)
        return seen
