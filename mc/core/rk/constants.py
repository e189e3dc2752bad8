"""Named constants of the Runge-Kutta core: the step-size controller's, the event and peak locators', the
micro-step's, the step trace's columns (TR_*, TRF_*), the dense-output kinds (DENSE_*), and the tableaux
of tableau_dopri5.py and tableau_dop853.py frozen as Python floats and read-only arrays (numba compiles
them in as constants)."""

import numpy as np

from . import tableau_dopri5 as _tb
from . import tableau_dop853 as _tb8


# ---------------------------------------------------------------- named constants
SAFETY = float(_tb.SAFETY)
MIN_FACTOR = float(_tb.MIN_FACTOR)
MAX_FACTOR = float(_tb.MAX_FACTOR)
ERROR_EXPONENT = float(_tb.ERROR_EXPONENT + 0.75 * _tb.BETA)  # HNW DOPRI5 expo1
BETA = float(_tb.BETA)
ERR_OLD_MIN = float(_tb.ERR_OLD_MIN)
MIN_STEP_ULPS = 10.0  # STEP_UNDERFLOW when |h| < 10 ulp(t)  (SciPy: 10*|nextafter(t)-t|)
EPS = float(np.finfo(np.float64).eps)  # unit roundoff u (2.2e-16)
EVENT_TOL_U = 100.0  # event time tolerance 100 u (|t| + |h|), SUNDIALS' (docs/MODEL.md)
EVENT_MAX_ITER = 200  # iteration cap of the root finder (never reached in practice)
DENSE_ERR_RATIO = 1.0  # bound of |dense output - re-taken step| / err at a switch (measured)
DENSE_SWITCH_ERR = 0.01  # dense state at a switch when its error bound is <= this (x tolerance)
RETAKE_MARGIN = 0.01  # otherwise re-take the step to (1 + this) (t* - t) and locate again
ANTICIPATE_MARGIN = 0.02  # a step towards a predicted crossing ends (1 + this) past it
ANTICIPATE_FD = 1e-3  # after a switch, g' by a forward difference over this fraction of the step
RECUR_TOL = 0.01  # a recurring event's interval is predicted when its last two agree to this
N_RECUR = 5  # firing times kept per event for the recurrence prediction
STAGE_RHS = 6  # rhs evaluations per step attempt (FSAL)
MICRO_STEP_FRACTION = 1e-3  # an anticipated step <= this x the controller's proposal is a micro-step
MICRO_ERR_MAX = 1e-3  # a micro-step is accepted when its Euler error estimate is <= this
MICRO_RHS = 1  # rhs evaluations of a micro-step (f at its start is the FSAL stage)
_H1_EXPONENT = 1.0 / (_tb.ERROR_ORDER + 1)  # initial-step formula, HNW II.4 (4.14)
PEAK_TOL_X = 1e-5  # a peak's q' = 0 located to this fraction of its step (value error ~1e-10 of its bulge)
PEAK_MAX_ITER = 30  # iteration cap of the peak locator (never reached in practice)

# ---- step trace (integrate(..., Record(..., trace=...))): one row per accepted step, these columns
TR_T = 0  # s, time at the end of the step (at a switch: the switch)
TR_H = 1  # s, the step taken (to its switch, where one ended it)
TR_H_CTRL = 2  # s, the step-size controller's proposal for it
TR_EVENT = 3  # the event located at its end, -1 if none
TR_FLAGS = 4  # sum of TRF_* below
TR_RHS = 5  # rhs evaluations so far (before the handlers at its end)
TR_ERR = 6  # its scaled error estimate (a micro-step's: the Euler estimate)
TR_REJECTED = 7  # attempts rejected before it was accepted
N_TRACE = 8
TRF_ANTICIPATED = 1.0  # shortened to a predicted crossing
TRF_MICRO = 2.0  # a micro-step
TRF_RETAKEN = 4.0  # re-taken to just past its switch
TRF_PEAK = 8.0  # a peak located inside it (_refine_peaks)

# Tableau entries as Python floats: numba freezes them as compile-time constants.
_C2, _C3, _C4, _C5 = (float(_tb.C[i]) for i in (1, 2, 3, 4))
_A21 = float(_tb.A[1, 0])
_A31, _A32 = float(_tb.A[2, 0]), float(_tb.A[2, 1])
_A41, _A42, _A43 = (float(_tb.A[3, j]) for j in range(3))
_A51, _A52, _A53, _A54 = (float(_tb.A[4, j]) for j in range(4))
_A61, _A62, _A63, _A64, _A65 = (float(_tb.A[5, j]) for j in range(5))
_B1, _B3, _B4, _B5, _B6 = (float(_tb.B[j]) for j in (0, 2, 3, 4, 5))
_E1, _E3, _E4, _E5, _E6, _E7 = (float(_tb.E[j]) for j in (0, 2, 3, 4, 5, 6))
(_P10, _P11, _P12, _P13) = (float(v) for v in _tb.P[0])
(_P30, _P31, _P32, _P33) = (float(v) for v in _tb.P[2])
(_P40, _P41, _P42, _P43) = (float(v) for v in _tb.P[3])
(_P50, _P51, _P52, _P53) = (float(v) for v in _tb.P[4])
(_P60, _P61, _P62, _P63) = (float(v) for v in _tb.P[5])
(_P70, _P71, _P72, _P73) = (float(v) for v in _tb.P[6])
(_CS1, _CS2, _CS3, _CS4, _CS5, _CS6) = (float(_tb.C[i]) for i in range(1, 7))
assert _tb.B[1] == 0.0 and _tb.E[1] == 0.0 and not _tb.P[1].any()  # stage 2 unused in B, E, P

# DOP853 (tableau_dop853.py) as read-only arrays, frozen into the kernels by numba
_N8 = _tb8.N_STAGES  # 12 stages; K8[12] = f(t_new, y_new)
_N8_EXT = _tb8.N_STAGES_EXTENDED  # 16: with the dense output's three extra stages
_N8_F = _tb8.INTERPOLATOR_POWER  # 7 rows of the dense output F
_A8 = np.ascontiguousarray(_tb8.A)
_B8 = np.ascontiguousarray(_tb8.B)
_C8 = np.ascontiguousarray(_tb8.C)
_E8_3 = np.ascontiguousarray(_tb8.E3)  # (not _E3/_E5: those are DOPRI5's error weights above)
_E8_5 = np.ascontiguousarray(_tb8.E5)
_D8 = np.ascontiguousarray(_tb8.D)
STAGE_RHS8 = _N8  # rhs evaluations per DOP853 attempt (FSAL: k_0 is the last f)
ERROR_EXPONENT8 = -1.0 / (_tb8.ERROR_ORDER + 1)  # -1/8 (SciPy DOP853)
_H1_EXPONENT8 = 1.0 / (_tb8.ERROR_ORDER + 1)
DENSE8_RHS = _N8_EXT - _N8 - 1  # 3 extra stages for the 7th-order dense output
DENSE_K = 0  # the step's dense output is DOPRI5's, on K (a DOPRI5 step or a micro-step)
DENSE_F = 1  # a DOP853 step whose 7th-order dense output F is computed
DENSE_F_PENDING = 2  # a DOP853 step whose F needs its three extra stages first (_ensure_dense)
