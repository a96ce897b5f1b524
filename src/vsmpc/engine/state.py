"""The compiled loop's codes and the layout of its integer state (shared by its kernels and :mod:`vsmpc.engine`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

# estimators, selections, controllers (codes shared with vsmpc.engine)
PAPER, KALMAN = 0, 1
RULE_20, ROUND_ROBIN, GREEDY, LOOKAHEAD = 0, 1, 2, 3
MPC_DP, FULL_SPEED = 0, 1
VIOLATION_FLAG = 1
VIOLATION_TOL = 1e-9

# entries of the integer state
I_K, I_RR, I_LA, I_S_TARGET, I_S_WAITING, I_S_NCELLS, I_S_INDEX, I_S_PHASES, I_S_FOUND, I_S_PLACE, I_FAIL = range(11)
N_ISTATE = 11
