"""Pure-numba Dormand-Prince 5(4) integrator with dense output, exact landing on stop
times, event location and status codes.

Method: the embedded pair RK5(4)7M of Dormand & Prince (1980) with local extrapolation
(the 5th-order solution is propagated), FSAL, error control on the embedded 4th-order
solution, the 4th-order continuous extension of Shampine (1986) for dense output; the
step-size controller and the automatic initial step follow Hairer, Norsett & Wanner,
Solving ODEs I, 2nd ed., Sec. II.4 (also scipy.integrate RK45). Coefficients are data in
mc/core/tableau.py; the model is dispatched by integer id through mc/core/models.py.

Public functions (numba kernels, mc/core/jit.py, except ``controls`` and ``solve``):

controls(rtol, atol, *, h0, h_max, max_rhs, max_events, switch_dense, anticipate, micro, peaks)
    -> Controls                                    (what integrate is asked to do)
integrate(model, y0, modes, params, t0, t_end, t_stops, t_out, ctl, stats, y_out, trace=None)
    -> (status, t_reached, n_accepted, n_rejected, n_rhs, n_events)
integrate_fixed(model, y0, modes, params, t0, t_end, n_steps, y_end) -> (status, n_rhs)
solve(model, y0, t_end, ...) -> Solution          (plain-Python convenience wrapper)

Layout: the tableau's kernels (_dp_step, _error_norm, _dense, _dense_deriv, _micro_step), the step-size
controller (_initial_step, _attempt_step), event location (_locate, _earliest_crossing, _end_at_switch),
anticipation (_anticipate, _anticipate_recurrence, _anticipate_after_switch), peak location
(_locate_peak, _refine_peaks), then the driver's phases (_start, _propose_step, _find_switch,
_peaks_at_end, _output_and_advance, _handle_switches, _after_switch, _after_step) and integrate.  The
driver's arrays travel in three namedtuples grouped by role (Stages, EventScratch, PeakScratch).
"""

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import tableau as _tb
from . import tableau8 as _tb8
from .models import (
    rhs,
    n_events as _n_events,
    n_work as _n_work,
    events,
    event_one,
    on_event,
    on_stop,
    observe,
    post_step,
    n_peaks as _n_peaks,
    peak_rates,
    peak_threshold,
)
from .jit import ALLOC, KERNEL
from ..status import OK, STEP_UNDERFLOW, MAX_RHS_EVALS, NONFINITE_STATE, TOO_MANY_EVENTS, INVALID_INPUT, describe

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

# ---- step trace (integrate(..., trace=...)): one row per accepted step, these columns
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

# DOP853 (mc/core/tableau8.py) as read-only arrays, frozen into the kernels by numba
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

_JIT = KERNEL

# ---------------------------------------------------------------- the driver's arrays, grouped by role
# Allocated once per integrate call (_alloc_*), passed to the kernels as namedtuples: under the no-NRT
# kernels (mc/core/jit.py) a namedtuple of arrays costs what its arrays passed one by one cost.
Stages = namedtuple("Stages", ["K", "y", "y_new", "f", "ytmp", "yint", "work", "K8", "F", "dk"])
"""The step's arrays (n = state size): K (7, n) the stage rows k_1..k_7 (K[6] = f(t_new, y_new), FSAL);
y, f the state and its derivative at the step's start; y_new its end; ytmp the stage argument (also the
error norm's squares and the initial step's y1); yint a dense-output state (also the initial step's
f1); work the model's scratch (models.n_work); for a DOP853 step (Controls.high_order) K8 (16, n) its
stage rows (K8[12] = f(t_new, y_new), also copied to K[6]; K8[13..15] the dense output's extra stages)
and F (7, n) its dense output's rows; dk int64[2]: dk[0] which dense output the step has (DENSE_K: K,
DENSE_F: F, DENSE_F_PENDING: F not yet computed), dk[1] rhs evaluations of extra stages not yet
counted by the driver."""

DENSE_K = 0  # the step's dense output is DOPRI5's, on K (a DOPRI5 step or a micro-step)
DENSE_F = 1  # a DOP853 step whose 7th-order dense output F is computed
DENSE_F_PENDING = 2  # a DOP853 step whose F needs its three extra stages first (_ensure_dense)

EventScratch = namedtuple("EventScratch", ["n", "g_cur", "g_new", "g_tmp", "armed", "fire", "order", "x_lin", "t_fire"])
"""The event arrays (models.n_events = n, at least 1 entry each): g at the step's start (g_cur) and end
(g_new), a scratch g (g_tmp), the armed and handled flags, the root finder's order and linear estimates,
and t_fire (n, N_RECUR) the last firing times per event, newest first."""

PeakScratch = namedtuple("PeakScratch", ["n", "q_a", "dq_a", "q_b", "dq_b", "q_s", "dq_s", "f_d"])
"""The peak arrays (models.n_peaks = n, 0 when integrate's peaks is off; at least 1 entry each): the peak
quantities and rates at the step's start (q_a, dq_a) and end (q_b, dq_b), the locator's scratch (q_s,
dq_s) and a dense derivative f_d (state size)."""

Controls = namedtuple(
    "Controls",
    [
        "rtol",
        "atol",
        "h0",
        "h_max",
        "max_rhs",
        "max_events",
        "switch_dense",
        "anticipate",
        "micro",
        "peaks",
        "high_order",
    ],
)
"""What integrate is asked to do beyond the interval (build it with :func:`controls`)."""


def controls(
    rtol,
    atol,
    *,
    h0=-1.0,
    h_max=-1.0,
    max_rhs=0,
    max_events=-1,
    switch_dense=True,
    anticipate=True,
    micro=True,
    peaks=True,
    high_order=False,
):
    """The :class:`Controls` of an integrate call, with the canonical types (one numba specialisation).

    Parameters
    ----------
    rtol : float
        Relative tolerance (>= 0).
    atol : float64[n]
        Absolute tolerance per state component (> 0), in the component's unit.
    h0 : float
        Initial step, s (or the model's time unit); <= 0: automatic (HNW II.4).
    h_max : float
        Maximum step; <= 0: unlimited.
    max_rhs : int
        Budget of rhs evaluations (<= 0: unlimited); the integration stops with MAX_RHS_EVALS before an
        attempt that would exceed it.
    max_events : int
        Stop with TOO_MANY_EVENTS when event number max_events + 1 is located (its handler is not
        called); < 0: unlimited.
    switch_dense : bool
        State at a located switch from the dense output where the step's error estimate allows
        (default); False: always re-take the step (_end_at_switch).
    anticipate : bool
        End a step just past a crossing predicted from g's values (_anticipate, default); False: the
        step-size controller alone chooses every step.
    micro : bool
        An anticipated step <= MICRO_STEP_FRACTION of the controller's proposal is a micro-step
        (_micro_step) where its error estimate allows (default); False: every step is a DOPRI5 step.
    peaks : bool
        Locate the maxima of the model's peak quantities inside the steps on the dense output and
        observe them there (_refine_peaks, default); False: the statistics see the step ends only.
    high_order : bool
        Take the controller's steps with the DOP853 pair (8th order, 12 rhs per attempt, 7th-order
        dense output at 3 more where a step needs it) instead of DOPRI5; micro-steps and re-taken
        switch steps stay DOPRI5 steps.  Default False (docs/PERFORMANCE.md: where it pays).

    Returns
    -------
    Controls
    """
    return Controls(
        float(rtol),
        np.ascontiguousarray(atol, dtype=np.float64),
        float(h0),
        float(h_max),
        int(max_rhs),
        int(max_events),
        bool(switch_dense),
        bool(anticipate),
        bool(micro),
        bool(peaks),
        bool(high_order),
    )


@njit(**ALLOC)
def _alloc_stages(model, n):
    """Stages for a state of n components of model ``model`` (uninitialised)."""
    return Stages(
        np.empty((7, n)),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(max(_n_work(model), 1)),
        np.zeros((_N8_EXT, n)),
        np.zeros((_N8_F, n)),
        np.zeros(2, dtype=np.int64),
    )


@njit(**ALLOC)
def _alloc_events(model):
    """EventScratch of model ``model``: g = 1, nothing armed, no firing recorded."""
    ne = _n_events(model)
    ne1 = max(ne, 1)
    return EventScratch(
        ne,
        np.ones(ne1),
        np.ones(ne1),
        np.ones(ne1),
        np.zeros(ne1, dtype=np.bool_),
        np.zeros(ne1, dtype=np.bool_),
        np.zeros(ne1, dtype=np.int64),
        np.zeros(ne1),
        np.full((ne1, N_RECUR), np.nan),
    )


@njit(**ALLOC)
def _alloc_peaks(model, n, peaks):
    """PeakScratch of model ``model`` (n: state size); n_peaks = 0 when ``peaks`` is off."""
    n_pk = _n_peaks(model) if peaks else 0
    npk1 = max(n_pk, 1)
    return PeakScratch(
        n_pk,
        np.zeros(npk1),
        np.zeros(npk1),
        np.zeros(npk1),
        np.zeros(npk1),
        np.zeros(npk1),
        np.zeros(npk1),
        np.empty(n),
    )


# ---------------------------------------------------------------- building blocks
@njit(inline="always", **_JIT)
def _dp_step(model, t, h, t_new, y, f, modes, params, K, ytmp, y_new, work):
    """One DOPRI5 step from (t, y) with f = f(t, y): fills the stage rows K[0..6]
    (K[6] = f(t_new, y_new), the FSAL stage) and y_new (5th order). HNW Table 5.2."""
    n = y.size
    for i in range(n):
        K[0, i] = f[i]
        ytmp[i] = y[i] + h * (_A21 * f[i])
    rhs(model, t + _C2 * h, ytmp, modes, params, K[1], work)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A31 * K[0, i] + _A32 * K[1, i])
    rhs(model, t + _C3 * h, ytmp, modes, params, K[2], work)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A41 * K[0, i] + _A42 * K[1, i] + _A43 * K[2, i])
    rhs(model, t + _C4 * h, ytmp, modes, params, K[3], work)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A51 * K[0, i] + _A52 * K[1, i] + _A53 * K[2, i] + _A54 * K[3, i])
    rhs(model, t + _C5 * h, ytmp, modes, params, K[4], work)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A61 * K[0, i] + _A62 * K[1, i] + _A63 * K[2, i] + _A64 * K[3, i] + _A65 * K[4, i])
    rhs(model, t_new, ytmp, modes, params, K[5], work)
    for i in range(n):
        y_new[i] = y[i] + h * (_B1 * K[0, i] + _B3 * K[2, i] + _B4 * K[3, i] + _B5 * K[4, i] + _B6 * K[5, i])
    rhs(model, t_new, y_new, modes, params, K[6], work)


@njit(inline="always", **_JIT)
def _error_weight(atol_i, rtol, y_i, y_new_i):
    """sc_i = atol_i + rtol max(|y_i|, |y_new_i|), the scale of an error estimate (HNW eq. (4.11); SciPy
    rk.py): of _error_norm's and _micro_step's."""
    a = abs(y_i)
    b = abs(y_new_i)
    return atol_i + rtol * (a if a > b else b)


@njit(inline="always", **_JIT)
def _micro_step(model, t, h, t_new, modes, params, S, rtol, atol):
    """A micro-step: the Heun-Euler pair (order 2, embedded order 1) from (t, y) with f = f(t, y), for a
    step that is tiny against the one the DOPRI5 controller proposes (an anticipated step to a switch
    that another switch's handler made imminent, e.g. a tether going slack, its reel stopping and the
    tether taut again ~1e-9 s later).  One rhs evaluation, k2 = f(t_new, y + h f);
    y_new = y + h (f + k2)/2 (2nd order, local extrapolation as in DOPRI5).

    The stage rows are filled as if f varied linearly over the step, K[s] = f + c_s (k2 - f) (c_s of
    the tableau), so that everything the driver does with a DOPRI5 step works on the micro-step
    unchanged: the 4th-order continuous extension integrates a linear f exactly, and so reproduces
    the quadratic Heun interpolant y + h (x f + x^2 (k2 - f)/2), y_new at x = 1 included.  K[6] is
    then k2, not f(t_new, y_new): the caller recomputes f (f_stale).

    Parameters
    ----------
    model : int
        Model id (mc.core.models).
    t, h, t_new : float
        Start, size and end of the step (t_new = t + h, or the stop it lands on).
    modes : int64[m]
        The modes held for the step.
    params : float64[p]
        Model parameters.
    S : Stages
        y, f at t (read); y_new, K filled; ytmp, work scratch.
    rtol : float
        Relative tolerance.
    atol : float64[n]
        Absolute tolerances.

    Returns
    -------
    float
        The RMS norm of the Euler error estimate h (k2 - f)/2, scaled as in _error_norm (inf if not
        finite).
    """
    y = S.y
    f = S.f
    K = S.K
    ytmp = S.ytmp
    y_new = S.y_new
    work = S.work
    S.dk[0] = DENSE_K
    n = y.size
    for i in range(n):
        ytmp[i] = y[i] + h * f[i]
    rhs(model, t_new, ytmp, modes, params, K[1], work)
    s = 0.0
    nan_probe = 0.0
    for i in range(n):
        fi = f[i]
        d = K[1, i] - fi
        yn = y[i] + h * (fi + 0.5 * d)
        y_new[i] = yn
        nan_probe += 0.0 * yn
        K[0, i] = fi
        K[1, i] = fi + _CS1 * d
        K[2, i] = fi + _CS2 * d
        K[3, i] = fi + _CS3 * d
        K[4, i] = fi + _CS4 * d
        K[5, i] = fi + _CS5 * d
        K[6, i] = fi + _CS6 * d
        r = 0.5 * h * d / _error_weight(atol[i], rtol, y[i], yn)
        s += r * r
    if not (nan_probe == 0.0):
        return np.inf
    return math.sqrt(s / n)


@njit(inline="always", **_JIT)
def _error_norm(y, y_new, K, h, rtol, atol, sq):
    """RMS norm of the embedded error estimate h*sum E_i k_i scaled by
    sc_i = atol_i + rtol*max(|y_i|, |y_new_i|)  (HNW eq. (4.11); SciPy rk.py).
    Two passes: the scaled squares into the scratch sq (n floats; a loop LLVM vectorises, divisions
    included, under error_model="numpy"), then their sum in four interleaved partial sums (component
    4 m + r into sum r, then (s0 + s1) + (s2 + s3)): a fixed order, independent of the machine's
    vector width, with four independent addition chains instead of one.  Returns inf if y_new is
    not finite (then the sum is not finite either: 0 * y_new_i is NaN exactly when y_new_i is not)."""
    n = y.size
    for i in range(n):
        yn = y_new[i]
        e = h * (_E1 * K[0, i] + _E3 * K[2, i] + _E4 * K[3, i] + _E5 * K[4, i] + _E6 * K[5, i] + _E7 * K[6, i])
        r = e / _error_weight(atol[i], rtol, y[i], yn)
        sq[i] = r * r + 0.0 * yn
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    n4 = n - n % 4
    for i in range(0, n4, 4):
        s0 += sq[i]
        s1 += sq[i + 1]
        s2 += sq[i + 2]
        s3 += sq[i + 3]
    for i in range(n4, n):
        s0 += sq[i]
    s = (s0 + s1) + (s2 + s3)
    if not math.isfinite(s):
        return np.inf
    return math.sqrt(s / n)


@njit(**_JIT)
def _dense(y, K, h, x, out):
    """Continuous extension y(t + x h) = y + h sum_i b_i(x) k_i, b_i(x) = sum_k P[i,k] x^(k+1)
    (Shampine 1986; SciPy RK45.P). 4th order; exact reproduction of y_new at x = 1."""
    w1 = x * (_P10 + x * (_P11 + x * (_P12 + x * _P13)))
    w3 = x * (_P30 + x * (_P31 + x * (_P32 + x * _P33)))
    w4 = x * (_P40 + x * (_P41 + x * (_P42 + x * _P43)))
    w5 = x * (_P50 + x * (_P51 + x * (_P52 + x * _P53)))
    w6 = x * (_P60 + x * (_P61 + x * (_P62 + x * _P63)))
    w7 = x * (_P70 + x * (_P71 + x * (_P72 + x * _P73)))
    for i in range(y.size):
        out[i] = y[i] + h * (w1 * K[0, i] + w3 * K[2, i] + w4 * K[3, i] + w5 * K[4, i] + w6 * K[5, i] + w7 * K[6, i])


@njit(**_JIT)
def _dense_deriv(K, x, out):
    """Time derivative of the continuous extension, y'(t + x h) = sum_i b_i'(x) k_i (the x-derivative of
    _dense over h): K[0] = f at x = 0 and K[6] at x = 1."""
    w1 = _P10 + x * (2.0 * _P11 + x * (3.0 * _P12 + x * 4.0 * _P13))
    w3 = _P30 + x * (2.0 * _P31 + x * (3.0 * _P32 + x * 4.0 * _P33))
    w4 = _P40 + x * (2.0 * _P41 + x * (3.0 * _P42 + x * 4.0 * _P43))
    w5 = _P50 + x * (2.0 * _P51 + x * (3.0 * _P52 + x * 4.0 * _P53))
    w6 = _P60 + x * (2.0 * _P61 + x * (3.0 * _P62 + x * 4.0 * _P63))
    w7 = _P70 + x * (2.0 * _P71 + x * (3.0 * _P72 + x * 4.0 * _P73))
    for i in range(out.size):
        out[i] = w1 * K[0, i] + w3 * K[2, i] + w4 * K[3, i] + w5 * K[4, i] + w6 * K[5, i] + w7 * K[6, i]


@njit(inline="always", **_JIT)
def _stage_arg8(y, K8, h, s, ytmp):
    """ytmp = y + h sum_{j < s} A8[s, j] k_j, the argument of DOP853 stage s (zero coefficients skipped)."""
    n = y.size
    for i in range(n):
        ytmp[i] = 0.0
    for j in range(s):
        a = _A8[s, j]
        if a != 0.0:
            for i in range(n):
                ytmp[i] += a * K8[j, i]
    for i in range(n):
        ytmp[i] = y[i] + h * ytmp[i]


@njit(**_JIT)
def _dp8_step(model, t, h, t_new, modes, params, S):
    """One DOP853 step from (t, y) with f = f(t, y) (HNW II.5; SciPy DOP853): the stage rows K8[0..11],
    y_new (8th order), K8[12] = f(t_new, y_new) (also into K[6], the FSAL slot the driver reads); the
    dense output is left pending (dk[0] = DENSE_F_PENDING: _ensure_dense computes it where needed).

    Parameters
    ----------
    model : int
        Model id.
    t, h, t_new : float
        Start, size and end of the step.
    modes, params : arrays
        The step's modes and the model parameters.
    S : Stages
        y, f read; K8, y_new, K[6], dk written; ytmp, work scratch.
    """
    y = S.y
    K8 = S.K8
    ytmp = S.ytmp
    work = S.work
    n = y.size
    for i in range(n):
        K8[0, i] = S.f[i]
    for st in range(1, _N8):
        _stage_arg8(y, K8, h, st, ytmp)
        rhs(model, t + _C8[st] * h, ytmp, modes, params, K8[st], work)
    for i in range(n):
        ytmp[i] = 0.0
    for j in range(_N8):
        b = _B8[j]
        if b != 0.0:
            for i in range(n):
                ytmp[i] += b * K8[j, i]
    y_new = S.y_new
    for i in range(n):
        y_new[i] = y[i] + h * ytmp[i]
    rhs(model, t_new, y_new, modes, params, K8[_N8], work)
    K = S.K
    for i in range(n):
        K[6, i] = K8[_N8, i]
    S.dk[0] = DENSE_F_PENDING


@njit(**_JIT)
def _error_norm8(y, y_new, K8, h, rtol, atol, e5, e3):
    """DOP853's error norm (SciPy DOP853._estimate_error_norm; HNW's DOP853): with the scaled 5th- and
    3rd-order estimates err5 = h sum E5_i k_i / sc, err3 = h sum E3_i k_i / sc (sc as in _error_norm),
    |h| |err5|^2 / sqrt((|err5|^2 + 0.01 |err3|^2) n) on the unscaled sums; inf if not finite.  e5, e3
    are scratch of n floats."""
    n = y.size
    for i in range(n):
        e5[i] = 0.0
        e3[i] = 0.0
    for j in range(_N8 + 1):
        a5 = _E8_5[j]
        a3 = _E8_3[j]
        if a5 != 0.0 or a3 != 0.0:
            for i in range(n):
                e5[i] += a5 * K8[j, i]
                e3[i] += a3 * K8[j, i]
    s5 = 0.0
    s3 = 0.0
    probe = 0.0
    for i in range(n):
        sc = _error_weight(atol[i], rtol, y[i], y_new[i])
        r5 = e5[i] / sc
        r3 = e3[i] / sc
        s5 += r5 * r5
        s3 += r3 * r3
        probe += 0.0 * y_new[i]
    if not (math.isfinite(s5) and math.isfinite(s3) and probe == 0.0):
        return np.inf
    if s5 == 0.0 and s3 == 0.0:
        return 0.0
    return abs(h) * s5 / math.sqrt((s5 + 0.01 * s3) * n)


@njit(**_JIT)
def _ensure_dense(model, t, h, modes, params, S):
    """The 7th-order dense output of a DOP853 step from t of size h (SciPy DOP853._dense_output_impl):
    its three extra stages K8[13..15] (DENSE8_RHS rhs evaluations, counted in dk[1]) and the rows F;
    nothing where the step's dense output is already there (dk[0] != DENSE_F_PENDING)."""
    if S.dk[0] != DENSE_F_PENDING:
        return
    y = S.y
    K8 = S.K8
    F = S.F
    ytmp = S.ytmp
    y_new = S.y_new
    n = y.size
    for st in range(_N8 + 1, _N8_EXT):
        _stage_arg8(y, K8, h, st, ytmp)
        rhs(model, t + _C8[st] * h, ytmp, modes, params, K8[st], S.work)
    for i in range(n):
        dy = y_new[i] - y[i]
        F[0, i] = dy
        F[1, i] = h * K8[0, i] - dy
        F[2, i] = 2.0 * dy - h * (K8[_N8, i] + K8[0, i])
    for r in range(_N8_F - 3):
        for i in range(n):
            F[3 + r, i] = 0.0
        for j in range(_N8_EXT):
            d = _D8[r, j]
            if d != 0.0:
                for i in range(n):
                    F[3 + r, i] += d * K8[j, i]
        for i in range(n):
            F[3 + r, i] *= h
    S.dk[0] = DENSE_F
    S.dk[1] += DENSE8_RHS


@njit(**_JIT)
def _dense8(y, F, x, out):
    """DOP853's continuous extension y(t + x h) = y + x (F0 + (1-x) (F1 + x (F2 + ...))) (7th order;
    exactly y at x = 0 and y_new at x = 1)."""
    u = 1.0 - x
    for i in range(y.size):
        p = F[6, i] * x
        p = (F[5, i] + p) * u
        p = (F[4, i] + p) * x
        p = (F[3, i] + p) * u
        p = (F[2, i] + p) * x
        p = (F[1, i] + p) * u
        p = (F[0, i] + p) * x
        out[i] = y[i] + p


@njit(**_JIT)
def _dense8_deriv(F, h, x, out):
    """Time derivative of _dense8 (its x-derivative over h), by differentiating the nested product."""
    u = 1.0 - x
    for i in range(out.size):
        p = F[6, i] * x
        dp = F[6, i]
        q = F[5, i] + p
        dq = dp * u - q
        q = q * u
        r = F[4, i] + q
        dr = dq * x + r
        r = r * x
        v = F[3, i] + r
        dv = dr * u - v
        v = v * u
        w = F[2, i] + v
        dw = dv * x + w
        w = w * x
        z = F[1, i] + w
        dz = dw * u - z
        z = z * u
        e = F[0, i] + z
        de = dz * x + e
        out[i] = de / h


@njit(inline="always", **_JIT)
def _dense_any(S, h, x, out):
    """The step's dense output at x (a fraction of h): DOPRI5's on K, or DOP853's on F (computed)."""
    if S.dk[0] == DENSE_K:
        _dense(S.y, S.K, h, x, out)
    else:
        _dense8(S.y, S.F, x, out)


@njit(inline="always", **_JIT)
def _dense_deriv_any(S, h, x, out):
    """The time derivative of the step's dense output at x, as _dense_any."""
    if S.dk[0] == DENSE_K:
        _dense_deriv(S.K, x, out)
    else:
        _dense8_deriv(S.F, h, x, out)


@njit(**_JIT)
def _locate_peak(model, i, t, h, xb, da, db, modes, params, S, pk):
    """The maximum of peak quantity i inside the step [t, t + xb h] of the dense output (y, K, h): the root of
    its rate dq_i, dq_i(0) = da > 0, dq_i(xb) = db < 0, by regula falsi with the Illinois modification (a
    smooth, nearly linear rate near a maximum: few iterations), to PEAK_TOL_X of the step.  Returns x, the
    last iterate, whose dense state is left in S.yint (and its geometry in S.work).

    Parameters
    ----------
    model, i : int
        Model id and peak quantity index (the model's PK_* layout).
    t, h : float
        Start and size of the step whose dense output (S.y, S.K) is searched.
    xb : float
        Right end of the bracket, as a fraction of h (the step may end at a switch, xb < 1).
    da, db : float
        dq_i at x = 0 (> 0) and at xb (< 0), in the quantity's unit per second.
    modes, params : arrays
        The step's modes and the model parameters.
    S : Stages
        The step's dense output (y, K); yint and work scratch.
    pk : PeakScratch
        q_s, dq_s, f_d scratch.
    """
    work = S.work
    yint = S.yint
    fd = pk.f_d
    qs = pk.q_s
    dqs = pk.dq_s
    a = 0.0
    fa = da
    b = xb
    fb = db
    side = 0
    x = b
    x_prev = -1.0
    tol = PEAK_TOL_X * xb
    for _ in range(PEAK_MAX_ITER):
        x = (a * fb - b * fa) / (fb - fa)
        if not (x > a and x < b):
            x = 0.5 * (a + b)
        _dense_any(S, h, x, yint)
        _dense_deriv_any(S, h, x, fd)
        peak_rates(model, t + x * h, yint, fd, modes, params, work, qs, dqs, False, False)
        fx = dqs[i]
        if fx > 0.0:
            a = x
            fa = fx
            if side == -1:
                fb *= 0.5
            side = -1
        elif fx < 0.0:
            b = x
            fb = fx
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            break
        if b - a <= tol or abs(x - x_prev) <= tol:
            break
        x_prev = x
    return x


@njit(**_JIT)
def _refine_peaks(model, t, h, xe, modes, params, stats, S, pk):
    """Peaks inside the accepted step [t, t + xe h] (dense output y, K, h; xe < 1 where a switch ended it):
    for every peak quantity i whose rate goes from dqa_i > 0 at its start to dqb_i < 0 at its end (an
    interior maximum) and whose tangent lines at both ends, qa_i + H dqa_i s and qb_i + H dqb_i (s - 1)
    (H = xe h), meet above peak_threshold (a bound of a concave q_i over the step), the maximum is located
    (_locate_peak) and observe called on its dense state, so that the statistics hold the maximum
    itself, not the larger of the step's end values.  Returns the number located.

    Parameters
    ----------
    model : int
        Model id.
    t, h : float
        Start and size of the accepted step (dense output S.y, S.K, h).
    xe : float
        Its end as a fraction of h (< 1 where a switch ended it).
    modes, params : arrays
        The step's modes and the model parameters.
    stats : float64[r]
        Running statistics (observe updates them at each located peak).
    S : Stages
        The step's arrays.
    pk : PeakScratch
        q_a, dq_a at the step's start and q_b, dq_b at its end (read), scratch.
    """
    n_pk = pk.n
    qa = pk.q_a
    dqa = pk.dq_a
    qb = pk.q_b
    dqb = pk.dq_b
    H = xe * h
    t_end = t + H
    n_loc = 0
    for i in range(n_pk):
        d0 = dqa[i]
        d1 = dqb[i]
        if not (d0 > 0.0 and d1 < 0.0):
            continue
        m0 = H * d0
        m1 = -H * d1
        s = (qb[i] - qa[i] + m1) / (m0 + m1)
        s = min(max(s, 0.0), 1.0)
        if not (qa[i] + m0 * s > peak_threshold(model, i, t_end, params, stats)):
            continue
        _ensure_dense(model, t, h, modes, params, S)
        x = _locate_peak(model, i, t, h, xe, d0, d1, modes, params, S, pk)
        observe(model, t + x * h, S.yint, modes, params, stats, S.work, True)
        n_loc += 1
    return n_loc


@njit(**_JIT)
def _rms_scaled(v, w, y, rtol, atol, h_inv):
    s = 0.0
    for i in range(v.size):
        r = (v[i] - w[i]) * h_inv / (atol[i] + rtol * abs(y[i]))
        s += r * r
    return math.sqrt(s / v.size)


@njit(**_JIT)
def _initial_step(model, t, interval, modes, params, ctl, S):
    """Automatic initial step, HNW Sec. II.4 'Starting step size' (SciPy select_initial_step)
    with error-estimator order 4. Costs one rhs evaluation (into S.yint).

    Parameters
    ----------
    model : int
        Model id.
    t : float
        Start time.
    interval : float
        Length of the integration interval (the step never exceeds it).
    modes, params : arrays
        Modes and model parameters.
    ctl : Controls
        rtol, atol, h_max.
    S : Stages
        y, f at t (read); ytmp (y1), yint (f1) and work scratch.
    """
    y = S.y
    f = S.f
    y1 = S.ytmp
    f1 = S.yint
    work = S.work
    rtol = ctl.rtol
    atol = ctl.atol
    h_max = ctl.h_max
    n = y.size
    for i in range(n):
        y1[i] = 0.0
    d0 = _rms_scaled(y, y1, y, rtol, atol, 1.0)
    d1 = _rms_scaled(f, y1, y, rtol, atol, 1.0)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(n):
        y1[i] = y[i] + h0 * f[i]
    rhs(model, t + h0, y1, modes, params, f1, work)
    d2 = _rms_scaled(f1, f, y, rtol, atol, 1.0 / h0)
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (_H1_EXPONENT8 if ctl.high_order else _H1_EXPONENT)
    if not math.isfinite(h1):
        h1 = h0
    h = min(100.0 * h0, h1, interval)
    if h_max > 0.0:
        h = min(h, h_max)
    return h


@njit(**_JIT)
def _locate(model, k, t, h, lo, hi, tol_x, modes, params, S, gtmp):
    """A crossing of event k on the dense output of the step [t, t+h]: Brent's method (zeroin: inverse
    quadratic interpolation and secant steps, safeguarded by bisection; Brent 1973, ch. 4; as
    scipy.optimize.brentq) on the bracket [xa, xb] of x in [0, 1], g_k(xa) = ga > 0, g_k(xb) = gb <= 0.
    Every iterate moves at least tol_x/2, so that once the interpolated point has converged the bracket
    closes on the next evaluation (as SUNDIALS' rootfinder does).  The bisection safeguard bounds the
    iterations where g is far from linear on the bracket, e.g. a tether that was just re-armed with
    g ~ +1e-9 at x = 0, goes taut and slack again within the step (Illinois crawled away from x = 0 in
    ~10 iterations there), and where g has reached its round-off floor.  Only g_k is evaluated
    (event_one).
    Returns (x, n_iter): x the end of the final bracket with g_k <= 0 (its right end) once the bracket
    is narrower than tol_x.

    Parameters
    ----------
    model, k : int
        Model id and event index.
    t, h : float
        Start and size of the step whose dense output (S.y, S.K) is searched.
    lo, hi : (float, float)
        The bracket's ends (x, g_k(x)): x in [0, 1], g_k > 0 at lo, <= 0 at hi.
    tol_x : float
        Width of the final bracket, as a fraction of h.
    modes, params : arrays
        The step's modes and the model parameters.
    S : Stages
        The dense output; yint and work scratch.
    gtmp : float64[n_events]
        Scratch of event_one.
    """
    yint = S.yint
    work = S.work
    xa, ga = lo
    xb, gb = hi
    # b: the latest iterate, c: the opposite end of the bracket (sign change between b and c),
    # a: the previous iterate (the third point of the inverse quadratic interpolation)
    a = xa
    fa = ga
    b = xb
    fb = gb
    c = a
    fc = fa
    d = b - a
    e = d
    half_tol = 0.5 * tol_x
    it = 0
    while it < EVENT_MAX_ITER:
        if abs(fc) < abs(fb):  # b the end with the smaller |g|
            a = b
            b = c
            c = a
            fa = fb
            fb = fc
            fc = fa
        m = 0.5 * (c - b)
        if abs(m) <= half_tol or fb == 0.0:
            break
        if abs(e) >= half_tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:  # secant
                p = 2.0 * m * s
                q = 1.0 - s
            else:  # inverse quadratic interpolation
                q = fa / fc
                r = fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(half_tol * q), abs(e * q)):
                e = d
                d = p / q
            else:  # interpolation too slow or outside: bisect
                d = m
                e = m
        else:
            d = m
            e = m
        a = b
        fa = fb
        if abs(d) > half_tol:
            b = b + d
        else:
            b = b + (half_tol if m > 0.0 else -half_tol)
        _dense_any(S, h, b, yint)
        fb = event_one(model, k, t + b * h, yint, modes, params, gtmp, work)
        it += 1
        if (fb > 0.0) == (fc > 0.0):  # the sign change is now between a and b
            c = a
            fc = fa
            d = b - a
            e = d
    # the bracket is [min(b, c), max(b, c)], positive g on its left end, g <= 0 on its right end
    if fb <= 0.0:
        return b, it
    return c, it


@njit(inline="always", **_JIT)
def _attempt_step(model, t, h_abs, target, min_step, err_old, n_rhs, high, modes, params, ctl, S):
    """Step attempts from (t, y) until one is accepted (HNW II.4 controller with the PI term).

    Returns (status, t_new, h, h_next, err_old, n_rhs, n_rejected) with h the accepted step,
    h_next the proposal for the next one.

    Parameters
    ----------
    model : int
        Model id.
    t, h_abs : float
        Start of the step and the size to try first.
    target : float
        The next stop or t_end: the step lands on it exactly.
    min_step : float
        Below this step size the integration fails (STEP_UNDERFLOW).
    err_old : float
        The previous accepted step's error norm (the PI term).
    n_rhs : int
        rhs evaluations so far (the budget ctl.max_rhs is checked before each attempt).
    high : bool
        Attempt DOP853 steps (_dp8_step, _error_norm8) instead of DOPRI5 steps.
    modes, params : arrays
        The step's modes and the model parameters.
    ctl : Controls
        rtol, atol, max_rhs.
    S : Stages
        y, f at t (read); K, y_new filled; ytmp, work scratch.
    """
    y = S.y
    f = S.f
    K = S.K
    ytmp = S.ytmp
    y_new = S.y_new
    work = S.work
    rtol = ctl.rtol
    atol = ctl.atol
    max_rhs = ctl.max_rhs
    stage_rhs = STAGE_RHS8 if high else STAGE_RHS
    expo = ERROR_EXPONENT8 if high else ERROR_EXPONENT
    rejected = False
    nonfinite = False
    n_rej = 0
    while True:
        if max_rhs > 0 and n_rhs + stage_rhs > max_rhs:
            return MAX_RHS_EVALS, t, 0.0, h_abs, err_old, n_rhs, n_rej
        if h_abs < min_step:
            st = NONFINITE_STATE if nonfinite else STEP_UNDERFLOW
            return st, t, 0.0, h_abs, err_old, n_rhs, n_rej
        t_new = t + h_abs
        if t_new >= target:
            t_new = target
        h = t_new - t
        if high:
            _dp8_step(model, t, h, t_new, modes, params, S)
            err = _error_norm8(y, y_new, S.K8, h, rtol, atol, ytmp, S.yint)
        else:
            _dp_step(model, t, h, t_new, y, f, modes, params, K, ytmp, y_new, work)
            S.dk[0] = DENSE_K
            err = _error_norm(y, y_new, K, h, rtol, atol, ytmp)
        n_rhs += stage_rhs
        if not math.isfinite(err):
            # NaN/inf somewhere in the stages: strong reduction, fail only on underflow
            n_rej += 1
            rejected = True
            nonfinite = True
            h_abs = MIN_FACTOR * h
            continue
        if err < 1.0:
            if err == 0.0:
                factor = MAX_FACTOR
            else:
                factor = SAFETY * err**expo
                if BETA != 0.0:
                    factor *= err_old**BETA
                factor = min(MAX_FACTOR, factor)
            if rejected:
                factor = min(1.0, factor)
            return OK, t_new, h, h * factor, max(err, ERR_OLD_MIN), n_rhs, n_rej
        n_rej += 1
        rejected = True
        nonfinite = False
        h_abs = h * max(MIN_FACTOR, SAFETY * err**expo)


@njit(**_JIT)
def _earliest_crossing(model, t, h, x_guess, tol_x, modes, params, S, ev):
    """Earliest crossing among the armed events that crossed in the step (g_k > 0 at t,
    g_k <= 0 at t + h): returns (j, x, n_iter), x in (0, 1]; j = -1 if none crossed (ties ->
    lowest index).  The crossed events are taken in the order of their linear estimate of the crossing,
    x_lin = g(0) / (g(0) - g(1)) (free: both ends are known), so that where several cross in one step
    (three reels stopping within a step in a symmetric formation) the earliest is usually located first:
    it is located on [0, 1] (first split at x_guess when 0 < x_guess < 1, a predicted crossing), and
    each further one is first evaluated at the current earliest x and located on [0, x] only if it has
    crossed there.

    Parameters
    ----------
    model : int
        Model id.
    t, h : float
        Start and size of the step (dense output S.y, S.K).
    x_guess : float
        A predicted crossing as a fraction of h (used when in (0, 1)).
    tol_x : float
        The root finder's tolerance, as a fraction of h.
    modes, params : arrays
        The step's modes and the model parameters.
    S : Stages
        The dense output; yint and work scratch.
    ev : EventScratch
        armed, g_cur (g at t), g_new (g at t + h) read; g_tmp, order, x_lin scratch.
    """
    yint = S.yint
    work = S.work
    armed = ev.armed
    g_cur = ev.g_cur
    g_new = ev.g_new
    gtmp = ev.g_tmp
    order = ev.order
    x_lin = ev.x_lin
    n_c = 0
    for k in range(g_new.size):
        if armed[k] and g_new[k] <= 0.0:
            xl = g_cur[k] / (g_cur[k] - g_new[k])
            i = n_c  # insertion sort (at most n_events entries)
            while i > 0 and x_lin[i - 1] > xl:
                x_lin[i] = x_lin[i - 1]
                order[i] = order[i - 1]
                i -= 1
            x_lin[i] = xl
            order[i] = k
            n_c += 1
    j_first = -1
    x_first = 1.0
    n_it = 0
    for q in range(n_c):
        k = order[q]
        if j_first < 0:
            xa = 0.0
            ga = g_cur[k]
            xb = 1.0
            gb = g_new[k]
            if x_guess > 0.0 and x_guess < 1.0:
                _dense_any(S, h, x_guess, yint)
                gg = event_one(model, k, t + x_guess * h, yint, modes, params, gtmp, work)
                n_it += 1
                if gg > 0.0:
                    xa = x_guess
                    ga = gg
                else:
                    xb = x_guess
                    gb = gg
            xk, it = _locate(model, k, t, h, (xa, ga), (xb, gb), tol_x, modes, params, S, gtmp)
            n_it += it
            j_first = k
            x_first = xk
            continue
        _dense_any(S, h, x_first, yint)
        gk = event_one(model, k, t + x_first * h, yint, modes, params, gtmp, work)
        n_it += 1
        if gk > 0.0:
            continue  # crosses after the earliest one found so far
        xk, it = _locate(model, k, t, h, (0.0, g_cur[k]), (x_first, gk), tol_x, modes, params, S, gtmp)
        n_it += it
        if xk < x_first or (xk == x_first and k < j_first):
            x_first = xk
            j_first = k
    return j_first, x_first, n_it


@njit(**_JIT)
def _dense_switch_weight(x):
    """16 x^2 (1 - x)^2: the dense output reproduces y, f at x = 0 and the 5th-order y_new, f_new
    at x = 1 (tableau.P; tests/test_tableau.py), so its deviation from the step's 5th-order
    solution vanishes quadratically at both ends; 1 at x = 1/2."""
    u = x * (1.0 - x)
    return 16.0 * u * u


@njit(inline="always", **_JIT)
def _retake(model, t, h, t_new, high, modes, params, ctl, S):
    """_end_at_switch's re-take of the step from t to t_new = t + h with the method of the step it
    replaces (high: DOP853, with its dense output; else DOPRI5).  Returns (finite, err): whether y_new
    is finite, and (if it is) the step's error norm."""
    y = S.y
    y_new = S.y_new
    ytmp = S.ytmp
    if high:
        _dp8_step(model, t, h, t_new, modes, params, S)
    else:
        _dp_step(model, t, h, t_new, y, S.f, modes, params, S.K, ytmp, y_new, S.work)
        S.dk[0] = DENSE_K
    for i in range(y.size):
        if not math.isfinite(y_new[i]):
            return False, np.inf
    if high:
        err = _error_norm8(y, y_new, S.K8, h, ctl.rtol, ctl.atol, ytmp, S.yint)
        _ensure_dense(model, t, h, modes, params, S)
        return True, err
    return True, _error_norm(y, y_new, S.K, h, ctl.rtol, ctl.atol, ytmp)


@njit(**_JIT)
def _end_at_switch(model, t, h, t_new, err, f_stale, n_rhs, modes, params, ctl, S, ev):
    """An armed event crossed in the accepted step [t, t_new = t + h] (y_new, K its end and
    stages, g_new = g(t_new, y_new)): move the step's end back to the earliest crossing t*.

    The state at t* is the step's dense output when its deviation from the 5th-order solution,
    bounded by err * DENSE_ERR_RATIO * _dense_switch_weight(x) (err: the step's scaled error
    norm, <= 1), is <= DENSE_SWITCH_ERR (no rhs evaluation: f is recomputed after the handler).
    Otherwise the step is re-taken from t to just past the switch, t + (1 + RETAKE_MARGIN)(t* - t),
    and the crossing located again on that shorter, more accurate step, where it lies at
    x ~ 1/(1 + RETAKE_MARGIN), so that its dense state is taken (one re-take, no extra step).  If
    the re-taken step has not crossed (its 5th-order state differs from the first interpolant),
    it is accepted as it is and a later step finds the crossing.  A DOP853 step is re-taken as a
    DOP853 step (with its dense output): the re-take is shorter than the accepted step, so within
    its method's tolerance, which a DOPRI5 step of a DOP853-sized step is not (measured: x'' = -x,
    rtol 1e-6, 20x the global error).

    Returns (status, j_fire, t_new, h, f_stale, n_rhs, geo): j_fire the event to handle at t_new
    (-1: none), h the step whose K serves the grid output up to t_new, f_stale when K[6] is not
    f(t_new, y_new), geo when the last events call, at (t_new, y_new), left work as it was (the root
    finder's evaluations did not come after it).  f_stale on entry: K[6] of the step is not f(t_new, y_new) (a micro-step); a re-take
    replaces it by a DOPRI5 step.  On return g_new holds g(t_new, y_new) and work what events left there.

    Parameters
    ----------
    model : int
        Model id.
    t, h, t_new : float
        Start, size and end of the accepted step.
    err : float
        Its scaled error norm (<= 1).
    f_stale : bool
        K[6] is not f(t_new, y_new) (a micro-step).
    n_rhs : int
        rhs evaluations so far.
    modes, params : arrays
        The step's modes and the model parameters.
    ctl : Controls
        switch_dense, rtol, atol, max_rhs.
    S : Stages
        The step (y, f, K, y_new; ytmp, yint, work scratch); y_new, K replaced where it is re-taken.
    ev : EventScratch
        armed, g_cur read; g_new updated; g_tmp, order, x_lin scratch.
    """
    y_new = S.y_new
    work = S.work
    armed = ev.armed
    g_new = ev.g_new
    switch_dense = ctl.switch_dense
    max_rhs = ctl.max_rhs
    ne = g_new.size
    fresh = False
    high = S.dk[0] != DENSE_K  # a DOP853 step: its re-take is one too
    retake_rhs = STAGE_RHS8 if high else STAGE_RHS
    _ensure_dense(model, t, h, modes, params, S)
    for sweep in range(2):
        if sweep == 1:
            events(model, t_new, y_new, modes, params, g_new, work, fresh)
            crossed = False
            for k in range(ne):
                if armed[k] and g_new[k] <= 0.0:
                    crossed = True
            if not crossed:
                return OK, -1, t_new, h, f_stale, n_rhs, True
        tol_x = EVENT_TOL_U * EPS * (abs(t_new) + h) / h
        # on the re-taken step the crossing is expected at x = 1/(1 + RETAKE_MARGIN)
        x_guess = -1.0 if sweep == 0 else 1.0 / (1.0 + RETAKE_MARGIN)
        j_fire, x, _ = _earliest_crossing(model, t, h, x_guess, tol_x, modes, params, S, ev)
        if x >= 1.0:
            return OK, j_fire, t_new, h, f_stale, n_rhs, False
        t_star = t + x * h
        if t_star <= t:
            t_star = np.nextafter(t, np.inf)
            x = (t_star - t) / h
        x_past = x * (1.0 + RETAKE_MARGIN)
        dense_ok = (
            err * DENSE_ERR_RATIO * _dense_switch_weight(x) <= DENSE_SWITCH_ERR
            or sweep == 1
            or x_past >= 1.0
            or (max_rhs > 0 and n_rhs + retake_rhs > max_rhs)
        )
        if switch_dense and dense_ok:
            _dense_any(S, h, x, y_new)
            events(model, t_star, y_new, modes, params, g_new, work, False)
            # A handler must see its state on the far side of its switching surface (the same
            # arithmetic as in _locate, so the located event has crossed there).
            for k in range(ne):
                if armed[k] and g_new[k] <= 0.0:
                    return OK, k, t_star, h, True, n_rhs, True
            return OK, -1, t_star, h, True, n_rhs, True
        # re-take the step to just past the switch (5th order), then locate again on it
        if not switch_dense:
            x_past = x  # the plain re-take to t* (reference path)
        t_new = t + x_past * h
        h = t_new - t
        n_rhs += retake_rhs
        f_stale = False
        finite, err = _retake(model, t, h, t_new, high, modes, params, ctl, S)
        if not finite:
            return NONFINITE_STATE, -1, t_new, h, False, n_rhs, False
        fresh = not post_step(model, y_new, params)
        if not switch_dense:
            events(model, t_new, y_new, modes, params, g_new, work, fresh)
            for k in range(ne):
                if armed[k] and g_new[k] <= 0.0:
                    return OK, k, t_new, h, False, n_rhs, True
            return OK, -1, t_new, h, False, n_rhs, True
    return OK, -1, t_new, h, f_stale, n_rhs, False


@njit(**_JIT)
def _anticipate(armed, g0, g1, dt, ahead):
    """Anticipated step from the events armed at both ends of an interval dt, g0 at its start and g1
    at its end: where the line through them crosses zero, dt_c after the interval's end, the next step,
    which starts ``ahead`` before that end (0: at it), is ended just past the crossing,
    (1 + ANTICIPATE_MARGIN) (ahead + dt_c), so that the crossing falls at x ~ 1 / (1 + ANTICIPATE_MARGIN)
    of that step, where the dense state is taken without a re-take (_end_at_switch).  Returns the
    smallest such step, or -1.0 when no crossing is predicted.  A wrong prediction costs no accuracy:
    the crossing is then located as any other."""
    h_pred = -1.0
    for k in range(g1.size):
        if armed[k] and g0[k] > 0.0 and g1[k] < g0[k]:
            hp = (ahead + dt * g1[k] / (g0[k] - g1[k])) * (1.0 + ANTICIPATE_MARGIN)
            if hp > 0.0 and (h_pred < 0.0 or hp < h_pred):
                h_pred = hp
    return h_pred


@njit(**_JIT)
def _anticipate_recurrence(armed, t_fire, t, h_pred):
    """Anticipated step from the recurrence of an event's firings: t_fire[k, 0..4] are the last five
    firing times of event k, newest first.  An event that alternates between two kinds of interval
    (a tether's slack switch, then its taut switch ~1e-9 s later when the slack stopped its reel, then
    the next slack switch a few ms later: the reel stick-slip) is predicted to fire again at
    t_fire[k, 0] + (t_fire[k, 1] - t_fire[k, 2]), the interval of the same kind before, where that
    interval and the one of the same kind before it agree to RECUR_TOL (in the stick-slip they agree
    to 0.2 % in nine cycles of ten, docs/MODEL.md).  A strictly periodic event is the case of two equal
    kinds: since docs/MODEL.md D18 a stick-slip cycle fires the slack event once per cycle, and it is
    predicted one period after its last firing.  Returns min(h_pred, the step from t to just past
    the earliest such prediction, (1 + ANTICIPATE_MARGIN) (t_pred - t)), h_pred < 0 meaning none yet.
    Like _anticipate it only shortens steps and costs no accuracy when wrong."""
    for k in range(armed.size):
        if not armed[k]:
            continue
        i_same = t_fire[k, 1] - t_fire[k, 2]
        i_before = t_fire[k, 3] - t_fire[k, 4]
        if not (i_same > 0.0 and i_before > 0.0) or abs(i_same - i_before) > RECUR_TOL * i_same:
            continue  # fewer than five firings (NaN) or not recurring
        dt = t_fire[k, 0] + i_same - t
        if dt > 0.0:
            hp = dt * (1.0 + ANTICIPATE_MARGIN)
            if h_pred < 0.0 or hp < h_pred:
                h_pred = hp
    return h_pred


@njit(**_JIT)
def _record_firings(fire, t, t_fire):
    """Shift in t as the newest firing time of every event handled at t (fire[k])."""
    for k in range(fire.size):
        if fire[k]:
            for m in range(t_fire.shape[1] - 1, 0, -1):
                t_fire[k, m] = t_fire[k, m - 1]
            t_fire[k, 0] = t


@njit(**_JIT)
def _anticipate_after_switch(model, t, dt, modes, params, S, ev):
    """_anticipate right after a switch, where g has no history in the new modes: g at t + dt on the
    Euler step y + dt f (dt a small fraction of the next step, ANTICIPATE_FD) stands for g(t + dt)
    (a forward difference for g').  Leaves the geometry of that state in work.

    Parameters
    ----------
    model : int
        Model id.
    t, dt : float
        The switch's time and the forward difference's interval.
    modes, params : arrays
        The modes after the switch and the model parameters.
    S : Stages
        y, f at t (read); ytmp, work scratch.
    ev : EventScratch
        armed, g_cur (g at t) read; g_tmp scratch.
    """
    y = S.y
    f = S.f
    ytmp = S.ytmp
    work = S.work
    armed = ev.armed
    g_cur = ev.g_cur
    g_tmp = ev.g_tmp
    for i in range(y.size):
        ytmp[i] = y[i] + dt * f[i]
    events(model, t + dt, ytmp, modes, params, g_tmp, work, False)
    return _anticipate(armed, g_cur, g_tmp, dt, dt)


@njit(**_JIT)
def _handle_events(model, j_fire, t, n_ev, max_events, modes, params, stats, S, ev):
    """Call on_event for j_fire, then for every other event armed in the step whose g is still
    <= 0 at t (re-evaluated after each handler), in index order.  fire[k] marks the handled
    ones.  Returns (status, n_ev).

    Parameters
    ----------
    model, j_fire : int
        Model id and the located event.
    t : float
        The switch's time.
    n_ev, max_events : int
        Events handled so far and the budget (< 0: unlimited).
    modes : int64[m]
        Modes, changed by the handlers.
    params, stats : float64 arrays
        Model parameters; running statistics (the handlers count the switches).
    S : Stages
        y at t (changed by the handlers), work scratch.
    ev : EventScratch
        armed and g_new (g at t before the handlers) read; fire set; g_tmp scratch.
    """
    y = S.y
    work = S.work
    armed = ev.armed
    g_at = ev.g_new
    fire = ev.fire
    gtmp = ev.g_tmp
    ne = g_at.size
    for k in range(ne):
        fire[k] = (k == j_fire) or (armed[k] and g_at[k] <= 0.0)
    n_ev += 1
    if max_events >= 0 and n_ev > max_events:
        return TOO_MANY_EVENTS, n_ev
    on_event(model, j_fire, t, y, modes, params, stats, work)
    for k in range(ne):
        if k != j_fire and fire[k]:
            events(model, t, y, modes, params, gtmp, work, False)
            if gtmp[k] <= 0.0:
                n_ev += 1
                if max_events >= 0 and n_ev > max_events:
                    return TOO_MANY_EVENTS, n_ev
                on_event(model, k, t, y, modes, params, stats, work)
            else:
                fire[k] = False
    return OK, n_ev


# ---------------------------------------------------------------- the driver's phases
@njit(inline="always", **_JIT)
def _inputs_valid(y0, t0, t_end, t_out, y_out, ctl):
    """integrate's input checks (the core raises nothing: INVALID_INPUT where this is False)."""
    n = y0.size
    n_out = t_out.size
    atol = ctl.atol
    if n == 0 or atol.size != n or y_out.shape[0] != n_out or (n_out > 0 and y_out.shape[1] != n):
        return False
    if not (ctl.rtol >= 0.0) or not math.isfinite(t0) or not math.isfinite(t_end) or t_end < t0:
        return False
    for i in range(n):
        if not (atol[i] > 0.0):
            return False
    return True


@njit(inline="always", **_JIT)
def _start(model, t0, modes, params, t_stops, t_out, stats, y_out, S, ev, pk):
    """The state at t0 (S.y = y0): f = f(t0, y0), the grid points at t0, the events armed where g > 0,
    observe and the peak quantities at t0, the stops passed.  Returns (status, n_rhs, i_out, i_stop)."""
    y = S.y
    f = S.f
    work = S.work
    n = y.size
    rhs(model, t0, y, modes, params, f, work)
    for i in range(n):
        if not (math.isfinite(y[i]) and math.isfinite(f[i])):
            return NONFINITE_STATE, 1, 0, 0
    i_out = 0
    while i_out < t_out.size and t_out[i_out] <= t0:
        if t_out[i_out] == t0:
            for i in range(n):
                y_out[i_out, i] = y[i]
        i_out += 1
    # "fresh": work holds what the last rhs/events/observe call computed for the state now
    # passed (the model may then skip recomputing it, e.g. the tether geometry)
    if ev.n > 0:
        events(model, t0, y, modes, params, ev.g_cur, work, True)
        for k in range(ev.n):
            ev.armed[k] = ev.g_cur[k] > 0.0
    observe(model, t0, y, modes, params, stats, work, True)
    if pk.n > 0:
        peak_rates(model, t0, y, f, modes, params, work, pk.q_a, pk.dq_a, ev.n > 0, False)
    i_stop = 0
    while i_stop < t_stops.size and t_stops[i_stop] <= t0:
        i_stop += 1
    return OK, 1, i_out, i_stop


@njit(inline="always", **_JIT)
def _propose_step(model, t, target, h_abs, h_pred, err_old, n_rhs, modes, params, ctl, S):
    """Take the next step from (t, y): the controller's proposal h_abs (limited to h_max, at least
    min_step), cut to an anticipated crossing h_pred where that is shorter (_anticipate), tried as a
    micro-step where it is tiny against the proposal, else DOPRI5 attempts until one is accepted.

    Micro-steps: an anticipated step of at most MICRO_STEP_FRACTION of the controller's proposal (a
    switch made imminent by another switch's handler) is first tried as a Heun-Euler step (_micro_step:
    one rhs evaluation instead of six); it is taken when its Euler error estimate is <= MICRO_ERR_MAX,
    i.e. 1000 times inside the tolerance that a DOPRI5 step must meet, and is otherwise replaced by a
    DOPRI5 step of the same size.  It leaves the step-size controller's state (proposal, previous error)
    as it was.

    Parameters
    ----------
    model : int
        Model id.
    t, target : float
        Start of the step and the stop or t_end it must not pass.
    h_abs : float
        The controller's proposal.
    h_pred : float
        An anticipated step to just past a predicted crossing (< 0: none).
    err_old : float
        The previous accepted step's error norm.
    n_rhs : int
        rhs evaluations so far.
    modes, params : arrays
        The step's modes and the model parameters.
    ctl : Controls
        h_max, micro, max_rhs, tolerances.
    S : Stages
        The step's arrays (y, f read; K, y_new filled).

    Returns
    -------
    (status, t_new, h, h_abs, h_ctrl, err_step, err_old, n_rhs, rej, cut, is_micro):
    the accepted step's end and size, the next proposal, this step's proposal before the anticipation,
    the step's error norm, the controller's error memory, rhs count, rejected attempts, whether the
    anticipation shortened it and whether it is a micro-step.
    """
    min_step = MIN_STEP_ULPS * (np.nextafter(t, np.inf) - t)
    if ctl.h_max > 0.0 and h_abs > ctl.h_max:
        h_abs = ctl.h_max
    if h_abs < min_step:
        h_abs = min_step
    h_ctrl = h_abs  # the controller's proposal, before the anticipation
    cut = h_pred > 0.0 and h_pred < h_abs
    if cut:
        h_abs = max(h_pred, min_step)
    is_micro = False
    rej = 0
    t_new = t
    h = 0.0
    err_step = 0.0
    max_rhs = ctl.max_rhs
    if (
        ctl.micro
        and cut
        and h_abs <= MICRO_STEP_FRACTION * h_ctrl
        and not (max_rhs > 0 and n_rhs + STAGE_RHS > max_rhs)
    ):
        t_new = t + h_abs
        if t_new >= target:
            t_new = target
        h = t_new - t
        err_step = _micro_step(model, t, h, t_new, modes, params, S, ctl.rtol, ctl.atol)
        n_rhs += MICRO_RHS
        is_micro = err_step <= MICRO_ERR_MAX  # else (or not finite): a DOPRI5 step instead
    status = OK
    if is_micro:
        h_abs = h_ctrl  # the controller's state is left as it was
    else:
        # DOP853 for the steps the controller sizes; a step cut to an anticipated crossing is a DOPRI5 step
        # (its size is the crossing's, not the error's, and its dense output costs no extra stages)
        status, t_new, h, h_abs, err_step, n_rhs, rej = _attempt_step(
            model, t, h_abs, target, min_step, err_old, n_rhs, ctl.high_order and not cut, modes, params, ctl, S
        )
        err_old = err_step
        if status == OK and cut and rej == 0 and h_abs < h_ctrl:
            h_abs = h_ctrl  # a step cut short by the anticipation: the proposal before it
    return status, t_new, h, h_abs, h_ctrl, err_step, err_old, n_rhs, rej, cut, is_micro


@njit(inline="always", **_JIT)
def _find_switch(model, t, h, t_new, err_step, is_micro, n_rhs, modes, params, ctl, S, ev):
    """The projection (post_step), then the events on the accepted step with its modes held: g at its
    end, and where an armed event crossed, the step's end moved back to the earliest crossing
    (_end_at_switch).

    Events: event j fires if it is armed (g_j > 0 at the step start) and g_j <= 0 at its end.  The
    crossings are located on the dense output (only the crossed g_k are evaluated, models.event_one)
    to a time tolerance of EVENT_TOL_U unit roundoffs of |t| + |h| (SUNDIALS' choice, docs/MODEL.md
    "Numerical soundness"); the earliest t* (ties -> lowest index) ends the step.

    Parameters
    ----------
    model : int
        Model id.
    t, h, t_new : float
        Start, size and end of the accepted step.
    err_step : float
        Its error norm.
    is_micro : bool
        It is a micro-step (K[6] is not f(t_new, y_new)).
    n_rhs : int
        rhs evaluations so far.
    modes, params : arrays
        The step's modes and the model parameters.
    ctl : Controls
        switch_dense, tolerances, max_rhs.
    S : Stages
        The step's arrays.
    ev : EventScratch
        g_new filled with g at the (new) end.

    Returns
    -------
    (status, j_fire, t_new, h, f_stale, fresh, n_rhs): the event to handle at t_new (-1: none), the
    step's end and the step whose K serves the output up to it, whether K[6] is not f(t_new, y_new),
    whether work holds what the last model call computed at (t_new, y_new).
    """
    # fresh: K[6] = f(t_new, y_new) was the last rhs (a DOPRI5 step)
    fresh = not post_step(model, S.y_new, params) and not is_micro
    j_fire = -1
    f_stale = is_micro  # K[6] is not f(t_new, y_new)
    status = OK
    if ev.n > 0:
        events(model, t_new, S.y_new, modes, params, ev.g_new, S.work, fresh)
        crossed = False
        for k in range(ev.n):
            if ev.armed[k] and ev.g_new[k] <= 0.0:
                crossed = True
        geo_ok = True
        if crossed:
            status, j_fire, t_new, h, f_stale, n_rhs, geo_ok = _end_at_switch(
                model, t, h, t_new, err_step, f_stale, n_rhs, modes, params, ctl, S, ev
            )
        fresh = geo_ok  # events(t_new, y_new) was the last call, after the root finder
    return status, j_fire, t_new, h, f_stale, fresh, n_rhs


@njit(inline="always", **_JIT)
def _peaks_at_end(model, t, h, t_new, j_fire, f_stale, fresh, modes, params, stats, S, pk):
    """The peak quantities at the accepted step's end (q_b, dq_b: its FSAL f, else the dense
    derivative where a switch or a micro-step ended it), then the peaks inside it (_refine_peaks).
    Returns the number located.

    Parameters
    ----------
    model : int
        Model id.
    t, h, t_new : float
        Start and size of the step whose K serves the dense output, and its end.
    j_fire : int
        The event located at t_new (-1: none).
    f_stale, fresh : bool
        K[6] is not f(t_new, y_new); work holds the geometry of (t_new, y_new).
    modes, params, stats : arrays
        The step's modes, the model parameters, the running statistics.
    S : Stages
        The step's arrays.
    pk : PeakScratch
        q_b, dq_b filled; q_a, dq_a read.
    """
    x_end = (t_new - t) / h
    if j_fire < 0 and not f_stale:
        peak_rates(model, t_new, S.y_new, S.K[6], modes, params, S.work, pk.q_b, pk.dq_b, fresh, False)
    else:
        _ensure_dense(model, t, h, modes, params, S)
        _dense_deriv_any(S, h, x_end, pk.f_d)
        peak_rates(model, t_new, S.y_new, pk.f_d, modes, params, S.work, pk.q_b, pk.dq_b, fresh, False)
    return _refine_peaks(model, t, h, x_end, modes, params, stats, S, pk)


@njit(inline="always", **_JIT)
def _output_and_advance(model, t, h, t_new, t_out, y_out, i_out, modes, params, S):
    """The grid points in (t, t_new] (y_new where a point is t_new itself, else the dense output of the
    step from t with size h), then the state advanced: y = y_new, f = K[6] (FSAL).  Returns i_out."""
    y = S.y
    K = S.K
    y_new = S.y_new
    n = y.size
    while i_out < t_out.size and t_out[i_out] <= t_new:
        if t_out[i_out] == t_new:
            for i in range(n):
                y_out[i_out, i] = y_new[i]
        else:
            _ensure_dense(model, t, h, modes, params, S)
            _dense_any(S, h, (t_out[i_out] - t) / h, y_out[i_out])
        i_out += 1
    f = S.f
    for i in range(n):  # copies, not a swap of y and y_new: no refcounting per step
        y[i] = y_new[i]
        f[i] = K[6, i]
    return i_out


@njit(inline="always", **_JIT)
def _trace_row(row, t_begin, t, h_ctrl, j_fire, cut, is_micro, retaken, peak, n_rhs, err_step, rej):
    """One row of integrate's step trace (the TR_* columns): the step [t_begin, t], the controller's
    proposal, the event at its end, its TRF_* flags, the rhs count, its error norm and rejections."""
    flags = (
        (TRF_ANTICIPATED if cut else 0.0)
        + (TRF_MICRO if is_micro else 0.0)
        + (TRF_RETAKEN if retaken else 0.0)
        + (TRF_PEAK if peak else 0.0)
    )
    row[TR_T] = t
    row[TR_H] = t - t_begin
    row[TR_H_CTRL] = h_ctrl
    row[TR_EVENT] = j_fire
    row[TR_FLAGS] = flags
    row[TR_RHS] = n_rhs
    row[TR_ERR] = err_step
    row[TR_REJECTED] = rej


@njit(inline="always", **_JIT)
def _handle_switches(model, t, j_fire, t_stops, i_stop, n_ev, modes, params, stats, ctl, S, ev):
    """The handlers at t: the located event's and those of the other events still crossed
    (_handle_events; their firing times recorded for the recurrence prediction), then the stops that
    t reached (on_stop).  Returns (status, n_ev, i_stop, handled).

    Parameters
    ----------
    model, j_fire : int
        Model id and the event located at t (-1: none).
    t : float
        The step's end.
    t_stops : float64[s]
        The stop times; i_stop the first not yet handled.
    n_ev : int
        Events handled so far (ctl.max_events bounds them).
    modes, params, stats : arrays
        Modes (changed by the handlers), parameters, statistics.
    ctl : Controls
        max_events, anticipate.
    S : Stages
        y at t (changed by the handlers).
    ev : EventScratch
        fire set, t_fire updated.
    """
    handled = False
    if j_fire >= 0:
        status, n_ev = _handle_events(model, j_fire, t, n_ev, ctl.max_events, modes, params, stats, S, ev)
        if status != OK:
            return status, n_ev, i_stop, handled
        handled = True
        if ctl.anticipate:
            _record_firings(ev.fire, t, ev.t_fire)
    while i_stop < t_stops.size and t_stops[i_stop] <= t:
        on_stop(model, i_stop, t, S.y, modes, params)
        i_stop += 1
        handled = True
    return OK, n_ev, i_stop, handled


@njit(inline="always", **_JIT)
def _after_switch(model, t, j_fire, h_abs, n_rhs, modes, params, stats, ctl, S, ev, pk):
    """After the handlers at t: f and g recomputed in the new modes, the events re-armed, observe and the
    peak quantities the handlers changed (q_a holds the others'), and the step after it anticipated.

    An event whose g is <= 0 after the handlers is not armed (no chatter), nor is a handled event whose
    handler left its g unchanged, until g > 0 at the end of a later step.  The next step starts from the
    proposal of the step that crossed, shortened where a crossing is predicted (_anticipate_after_switch,
    _anticipate_recurrence).

    Parameters
    ----------
    model, j_fire : int
        Model id and the event handled at t (-1: only stops).
    t, h_abs : float
        The switch's time and the controller's next proposal.
    n_rhs : int
        rhs evaluations so far.
    modes, params, stats : arrays
        Modes after the handlers, parameters, statistics.
    ctl : Controls
        anticipate.
    S : Stages
        y at t (read); f recomputed; work, ytmp scratch.
    ev : EventScratch
        g_cur recomputed, armed set; g_new (g before the handlers) and fire read.
    pk : PeakScratch
        q_a, dq_a updated.

    Returns
    -------
    (status, n_rhs, h_pred): NONFINITE_STATE where f is not finite, and the anticipated next step
    (< 0: none).
    """
    y = S.y
    f = S.f
    work = S.work
    ne = ev.n
    rhs(model, t, y, modes, params, f, work)
    n_rhs += 1
    for i in range(y.size):
        if not (math.isfinite(y[i]) and math.isfinite(f[i])):
            return NONFINITE_STATE, n_rhs, -1.0
    if ne > 0:
        events(model, t, y, modes, params, ev.g_cur, work, True)
        for k in range(ne):
            # A handled event whose handler left its g unchanged (e.g. an apex counter, or a bounce
            # that only reverses the velocity) stays disarmed until g > 0 at the end of a later step:
            # the located t* may lie a few ulps before the crossing, and re-arming on g = +tiny would
            # fire the same event again immediately.
            ev.armed[k] = ev.g_cur[k] > 0.0 and not (j_fire >= 0 and ev.fire[k] and ev.g_cur[k] == ev.g_new[k])
    observe(model, t, y, modes, params, stats, work, True)
    if pk.n > 0:
        # the handlers changed only some of them (the model knows which)
        peak_rates(model, t, y, f, modes, params, work, pk.q_a, pk.dq_a, ne > 0, True)
    h_pred = -1.0
    if ctl.anticipate and ne > 0:
        h_pred = _anticipate_after_switch(model, t, ANTICIPATE_FD * h_abs, modes, params, S, ev)
        h_pred = _anticipate_recurrence(ev.armed, ev.t_fire, t, h_pred)
    return OK, n_rhs, h_pred


@njit(inline="always", **_JIT)
def _after_step(model, t, h, is_micro, f_stale, n_rhs, modes, params, ctl, S, ev, pk):
    """After a step that no handler ended: f recomputed where K[6] is not f(t, y) (a switch state that
    has not crossed, or a micro-step), the events armed where g > 0, the next step anticipated from g
    at both ends of this one, and g_cur = g_new.  Returns (n_rhs, h_pred, pk_next): pk_next when the
    peak quantities at t were recomputed into q_a.

    Parameters
    ----------
    model : int
        Model id.
    t, h : float
        The step's end (now the state's time) and its size.
    is_micro, f_stale : bool
        It was a micro-step; K[6] is not f(t, y).
    n_rhs : int
        rhs evaluations so far.
    modes, params : arrays
        Modes and parameters.
    ctl : Controls
        anticipate.
    S : Stages
        y at t (read), f recomputed where stale.
    ev : EventScratch
        g_new read; armed, g_cur set.
    pk : PeakScratch
        q_a, dq_a recomputed where f was.
    """
    ne = ev.n
    h_pred = -1.0
    pk_next = False
    if ne > 0:
        if f_stale:
            # moved back to a switch that the state taken there has not crossed: derivative
            rhs(model, t, S.y, modes, params, S.f, S.work)
            n_rhs += 1
            if pk.n > 0:
                # after a micro-step (~1e-9 s) q_a still holds the values at its start, which stand for
                # its end: only the part a handler could change is recomputed
                peak_rates(model, t, S.y, S.f, modes, params, S.work, pk.q_a, pk.dq_a, True, is_micro)
                pk_next = True
        for k in range(ne):
            ev.armed[k] = ev.g_new[k] > 0.0
        if ctl.anticipate:
            h_pred = _anticipate(ev.armed, ev.g_cur, ev.g_new, h, 0.0)
            h_pred = _anticipate_recurrence(ev.armed, ev.t_fire, t, h_pred)
        for k in range(ne):
            ev.g_cur[k] = ev.g_new[k]
    return n_rhs, h_pred, pk_next


@njit(inline="always", **_JIT)
def _peaks_carry(pk):
    """The peak quantities at a step's end become those at the next step's start: q_a, dq_a = q_b, dq_b."""
    for i in range(pk.q_b.size):
        pk.q_a[i] = pk.q_b[i]
        pk.dq_a[i] = pk.dq_b[i]


# ---------------------------------------------------------------- driver
@njit(**ALLOC)
def integrate(model, y0, modes, params, t0, t_end, t_stops, t_out, ctl, stats, y_out, trace=None):
    """Adaptive DOPRI5 integration of model ``model`` from (t0, y0) to t_end, with events, stops,
    output on a grid and running statistics.

    Each step: _propose_step (anticipation, micro-step, DOPRI5 attempts), _find_switch (projection,
    events located on the dense output), observe and _peaks_at_end, _output_and_advance (grid output,
    FSAL), then at a switch _handle_switches and _after_switch, else _after_step.

    Parameters
    ----------
    model : int
        Model id (mc.core.models), dispatched by if/elif.
    y0 : float64[n]
        Initial state (copied, not modified).
    modes : int64[m]
        Discrete modes, held within each step; changed in place by on_event / on_stop (the final modes).
    params : float64[p]
        Model parameters (read only by convention).
    t0, t_end : float
        The interval, t_end >= t0 (forward integration only), in the model's time unit (s).
    t_stops : float64[s]
        Sorted times in (t0, t_end] on which a step lands exactly; then on_stop(model, i, ...) is called
        and f recomputed.
    t_out : float64[q]
        Sorted output grid; y_out[k] = y(t_out[k]) from the 4th-order dense output (exact step-end
        values where t_out[k] is t0, a stop, an event time or t_end; at stops/events the value before
        the handler, i.e. the left limit).  Points < t0 or beyond t_reached stay NaN.
    ctl : Controls
        Tolerances, step limits, budgets and switches (:func:`controls`).
    stats : float64[r]
        Running statistics, updated by observe(model, ...) and on_event(model, ...) only.
    y_out : float64[q, n]
        Output (filled with NaN first).
    trace : None or float64[m, N_TRACE]
        Diagnostics: row k describes accepted step k (columns TR_*) for the first m steps; None
        (default): nothing recorded.

    Returns
    -------
    (status, t_reached, n_accepted, n_rejected, n_rhs, n_events) -- status codes in mc.status; n_events
    counts located events (including one that caused TOO_MANY_EVENTS).  The arrays (Stages,
    EventScratch, PeakScratch) are allocated once per call; the step loop allocates nothing.
    """
    y_out[:] = np.nan
    if not _inputs_valid(y0, t0, t_end, t_out, y_out, ctl):
        return INVALID_INPUT, t0, 0, 0, 0, 0
    S = _alloc_stages(model, y0.size)
    for i in range(y0.size):
        S.y[i] = y0[i]
    scratch = (S, _alloc_events(model), _alloc_peaks(model, y0.size, ctl.peaks))
    return _drive(model, modes, params, t0, t_end, t_stops, t_out, ctl, stats, y_out, trace, scratch)


@njit(**_JIT)
def _drive(model, modes, params, t0, t_end, t_stops, t_out, ctl, stats, y_out, trace, scratch):
    """integrate's step loop from S.y = y0 at t0, on the arrays it allocated, scratch = (Stages,
    EventScratch, PeakScratch): compiled without reference counting (mc/core/jit.py), as every kernel it
    calls, so that taking an array out of a bundle costs nothing.  Arguments and result as integrate's."""
    S, ev, pk = scratch
    n_stops = t_stops.size
    n_acc, n_rej, n_ev = 0, 0, 0
    t = t0
    status, n_rhs, i_out, i_stop = _start(model, t0, modes, params, t_stops, t_out, stats, y_out, S, ev, pk)
    if status != OK:
        return status, t, n_acc, n_rej, n_rhs, n_ev
    if t_end == t0:
        return OK, t, n_acc, n_rej, n_rhs, n_ev
    h_abs = ctl.h0
    if not (h_abs > 0.0):
        h_abs = _initial_step(model, t, t_end - t0, modes, params, ctl, S)
        n_rhs += 1
    err_old = ERR_OLD_MIN
    h_pred = -1.0  # anticipated step to just past a predicted crossing

    while t < t_end:
        if i_stop < n_stops and t_stops[i_stop] < t_end:
            target = t_stops[i_stop]
        else:
            target = t_end
        status, t_new, h, h_abs, h_ctrl, err_step, err_old, n_rhs, rej, cut, is_micro = _propose_step(
            model, t, target, h_abs, h_pred, err_old, n_rhs, modes, params, ctl, S
        )
        n_rej += rej
        if status != OK:
            break
        h_taken = h
        t_begin = t
        status, j_fire, t_new, h, f_stale, fresh, n_rhs = _find_switch(
            model, t, h, t_new, err_step, is_micro, n_rhs, modes, params, ctl, S, ev
        )
        if status != OK:
            break
        if j_fire < 0:
            # at a switch observe sees the state once, after the handlers (below): the left
            # limit differs from it only in what the handlers change
            observe(model, t_new, S.y_new, modes, params, stats, S.work, fresh)
        # peaks inside the step (the step's modes; not in a micro-step, ~1e-9 s)
        located = 0
        pk_end = pk.n > 0 and not is_micro  # q_b: the peak quantities at the step's end
        if pk_end:
            located = _peaks_at_end(model, t, h, t_new, j_fire, f_stale, fresh, modes, params, stats, S, pk)
        i_out = _output_and_advance(model, t, h, t_new, t_out, y_out, i_out, modes, params, S)
        n_rhs += S.dk[1]  # a DOP853 step's dense-output stages
        S.dk[1] = 0
        t = t_new
        if trace is not None and n_acc < trace.shape[0]:
            _trace_row(
                trace[n_acc], t_begin, t, h_ctrl, j_fire, cut, is_micro, h != h_taken, located > 0, n_rhs, err_step, rej
            )
        n_acc += 1

        status, n_ev, i_stop, handled = _handle_switches(
            model, t, j_fire, t_stops, i_stop, n_ev, modes, params, stats, ctl, S, ev
        )
        if status != OK:
            break
        h_pred = -1.0
        pk_next = False
        if handled:
            if pk_end:
                _peaks_carry(pk)
            status, n_rhs, h_pred = _after_switch(model, t, j_fire, h_abs, n_rhs, modes, params, stats, ctl, S, ev, pk)
            if status != OK:
                break
            pk_next = pk.n > 0
        else:
            n_rhs, h_pred, pk_next = _after_step(model, t, h, is_micro, f_stale, n_rhs, modes, params, ctl, S, ev, pk)
        if pk.n > 0 and not pk_next:
            _peaks_carry(pk)

    return status, t, n_acc, n_rej, n_rhs, n_ev


@njit(**ALLOC)
def integrate_fixed(model, y0, modes, params, t0, t_end, n_steps, y_end):
    """Fixed-step DOPRI5 (5th-order solution, no error control, no events/stops/observe;
    post_step is applied): n_steps steps of h = (t_end - t0)/n_steps, t_k = t0 + k h,
    landing exactly on t_end. Fills y_end; returns (status, n_rhs). For convergence tests.

    Parameters
    ----------
    model : int
        Model id (mc.core.models).
    y0 : float64[n]
        Initial state.
    modes : int64[m]
        Modes, held for the whole interval.
    params : float64[p]
        Model parameters.
    t0, t_end : float
        The interval (the model's time unit, s).
    n_steps : int
        Number of equal steps (>= 1).
    y_end : float64[n]
        Filled with the state at t_end.
    """
    n = y0.size
    if n == 0 or y_end.size != n or n_steps < 1:
        return INVALID_INPUT, 0
    K = np.empty((7, n))
    y = np.empty(n)
    y_new = np.empty(n)
    f = np.empty(n)
    ytmp = np.empty(n)
    work = np.empty(max(_n_work(model), 1))
    for i in range(n):
        y[i] = y0[i]
    rhs(model, t0, y, modes, params, f, work)
    n_rhs = 1
    h = (t_end - t0) / n_steps
    status = OK
    for k in range(n_steps):
        t = t0 + k * h
        t_new = t_end if k == n_steps - 1 else t0 + (k + 1) * h
        _dp_step(model, t, t_new - t, t_new, y, f, modes, params, K, ytmp, y_new, work)
        n_rhs += STAGE_RHS
        post_step(model, y_new, params)
        y, y_new = y_new, y
        for i in range(n):
            f[i] = K[6, i]
            if not math.isfinite(y[i]):
                status = NONFINITE_STATE
        if status != OK:
            break
    for i in range(n):
        y_end[i] = y[i]
    return status, n_rhs


# ---------------------------------------------------------------- Python convenience
@dataclass(frozen=True)
class Solution:
    """Result of :func:`solve` (plain Python)."""

    status: int
    t_reached: float
    n_accepted: int
    n_rejected: int
    n_rhs: int
    n_events: int
    t_out: np.ndarray
    y_out: np.ndarray
    modes: np.ndarray
    stats: np.ndarray

    @property
    def success(self) -> bool:
        return self.status == OK

    @property
    def message(self) -> str:
        return describe(self.status)


def solve(
    model, y0, t_end, *, t0=0.0, modes=None, params=(), t_stops=(), t_out=None, stats=None, trace=None, **options
):
    """Convenience wrapper around :func:`integrate` (not jitted).

    Converts arguments to the canonical dtypes (one numba specialisation), broadcasts a scalar atol,
    defaults t_out to [t0, t_end], modes to int64 zeros(1) and stats to zeros(4); copies modes.

    Parameters
    ----------
    model : int
        Model id (mc.core.models).
    y0 : array_like, shape (n,)
        Initial state.
    t_end : float
        End of the interval.
    t0 : float
        Its start (default 0).
    modes : array_like of int, optional
        Initial modes.
    params : array_like of float
        Model parameters.
    t_stops : array_like of float
        Sorted stop times in (t0, t_end].
    t_out : array_like of float, optional
        Output grid (default [t0, t_end]).
    stats : array_like of float, optional
        Initial running statistics.
    trace : float64[m, N_TRACE], optional
        Step trace to fill.
    **options
        rtol (default 1e-6), atol (scalar or per component, default 1e-9) and the other keywords of
        :func:`controls` (h0, h_max, max_rhs, max_events, switch_dense, anticipate, micro, peaks).

    Returns
    -------
    Solution
    """
    y0 = np.ascontiguousarray(y0, dtype=np.float64).ravel()
    n = y0.size
    modes = np.zeros(1, np.int64) if modes is None else np.array(modes, dtype=np.int64).ravel()
    params = np.ascontiguousarray(params, dtype=np.float64).ravel()
    t_stops = np.ascontiguousarray(t_stops, dtype=np.float64).ravel()
    t_out = (
        np.array([t0, t_end], dtype=np.float64)
        if t_out is None
        else np.ascontiguousarray(t_out, dtype=np.float64).ravel()
    )
    rtol = options.pop("rtol", 1e-6)
    atol = np.broadcast_to(np.asarray(options.pop("atol", 1e-9), dtype=np.float64), (n,))
    ctl = controls(rtol, atol, **{"h0": 0.0, "h_max": 0.0, **options})
    stats = np.zeros(4) if stats is None else np.array(stats, dtype=np.float64).ravel()
    y_out = np.empty((t_out.size, n))
    st, tr, na, nr, nf, nev = integrate(
        int(model), y0, modes, params, float(t0), float(t_end), t_stops, t_out, ctl, stats, y_out, trace
    )
    return Solution(int(st), float(tr), int(na), int(nr), int(nf), int(nev), t_out, y_out, modes, stats)
