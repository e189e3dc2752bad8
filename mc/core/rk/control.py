"""The step-size controller: the automatic initial step (_initial_step) and the attempts until a step is
accepted (_attempt_step, HNW II.4 with the PI term)."""

import math

from numba import njit

from ..jit import KERNEL
from .bundles import _slim
from ..models import (
    rhs,
)
from ...status import OK, STEP_UNDERFLOW, MAX_RHS_EVALS, NONFINITE_STATE
from .constants import (
    BETA,
    DENSE_K,
    ERROR_EXPONENT,
    ERROR_EXPONENT8,
    ERR_OLD_MIN,
    MAX_FACTOR,
    MIN_FACTOR,
    SAFETY,
    STAGE_RHS,
    STAGE_RHS8,
    _H1_EXPONENT,
    _H1_EXPONENT8,
)
from .steps import _dp8_step, _dp_step, _error_norm, _error_norm8


@njit(**KERNEL)
def _rms_scaled(v, w, y, rtol, atol, h_inv):
    s = 0.0
    for i in range(v.size):
        r = (v[i] - w[i]) * h_inv / (atol[i] + rtol * abs(y[i]))
        s += r * r
    return math.sqrt(s / v.size)


@njit(**KERNEL)
def _initial_step(pb, t, interval, S):
    """Automatic initial step, HNW Sec. II.4 'Starting step size' (SciPy select_initial_step)
    with error-estimator order 4. Costs one rhs evaluation (into S.yint).

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    t : float
        Start time.
    interval : float
        Length of the integration interval (the step never exceeds it).
    S : Stages
        y, f at t (read); ytmp (y1), yint (f1) and work scratch.
    """
    model, modes, params = pb.model, pb.modes, pb.params
    ctl = pb.ctl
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


@njit(inline="always", **KERNEL)
def _attempt_step(pb, t, h_abs, target, min_step, err_old, n_rhs, high, S):
    """Step attempts from (t, y) until one is accepted (HNW II.4 controller with the PI term).

    Returns (status, t_new, h, h_next, err_old, n_rhs, n_rejected) with h the accepted step,
    h_next the proposal for the next one.

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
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
    S : Stages
        y, f at t (read); K, y_new filled; ytmp, work scratch.
    """
    ctl = pb.ctl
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
            _dp8_step(_slim(pb), t, h, t_new, S)
            err = _error_norm8(y, y_new, S.K8, h, rtol, atol, ytmp, S.yint)
        else:
            _dp_step(pb, t, h, t_new, y, f, K, ytmp, y_new, work)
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
