"""Pure-numba Dormand-Prince 5(4) integrator with dense output, exact landing on stop
times, event location and status codes.

Method: the embedded pair RK5(4)7M of Dormand & Prince (1980) with local extrapolation
(the 5th-order solution is propagated), FSAL, error control on the embedded 4th-order
solution, the 4th-order continuous extension of Shampine (1986) for dense output; the
step-size controller and the automatic initial step follow Hairer, Norsett & Wanner,
Solving ODEs I, 2nd ed., Sec. II.4 (also scipy.integrate RK45). Coefficients are data in
mc/core/tableau.py; the model is dispatched by integer id through mc/core/models.py.

Public functions (all @njit(cache=True, nogil=True) except ``solve``):

integrate(model, y0, modes, params, t0, t_end, t_stops, t_out, rtol, atol, h0, h_max,
          max_rhs, max_events, stats, y_out)
    -> (status, t_reached, n_accepted, n_rejected, n_rhs, n_events)
integrate_fixed(model, y0, modes, params, t0, t_end, n_steps, y_end) -> (status, n_rhs)
solve(model, y0, t_end, ...) -> Solution          (plain-Python convenience wrapper)
"""
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import tableau as _tb
from .models import rhs, n_events as _n_events, n_work as _n_work, events, on_event, on_stop, observe, post_step
from ..status import (OK, STEP_UNDERFLOW, MAX_RHS_EVALS, NONFINITE_STATE, TOO_MANY_EVENTS,
                     INVALID_INPUT, describe)

# ---------------------------------------------------------------- named constants
SAFETY = float(_tb.SAFETY)
MIN_FACTOR = float(_tb.MIN_FACTOR)
MAX_FACTOR = float(_tb.MAX_FACTOR)
ERROR_EXPONENT = float(_tb.ERROR_EXPONENT + 0.75 * _tb.BETA)   # HNW DOPRI5 expo1
BETA = float(_tb.BETA)
ERR_OLD_MIN = float(_tb.ERR_OLD_MIN)
MIN_STEP_ULPS = 10.0       # STEP_UNDERFLOW when |h| < 10 ulp(t)  (SciPy: 10*|nextafter(t)-t|)
EVENT_TOL_ULPS = 4.0       # event bracket is shrunk to <= 4 ulp(t_new) in time
EVENT_MAX_ITER = 200       # iteration cap of the Illinois root finder (never reached in practice)
STAGE_RHS = 6              # rhs evaluations per step attempt (FSAL)
_H1_EXPONENT = 1.0 / (_tb.ERROR_ORDER + 1)   # initial-step formula, HNW II.4 (4.14)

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
assert _tb.B[1] == 0.0 and _tb.E[1] == 0.0 and not _tb.P[1].any()   # stage 2 unused in B, E, P

_JIT = dict(cache=True, nogil=True)


# ---------------------------------------------------------------- building blocks
@njit(**_JIT)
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
        ytmp[i] = y[i] + h * (_A51 * K[0, i] + _A52 * K[1, i] + _A53 * K[2, i]
                              + _A54 * K[3, i])
    rhs(model, t + _C5 * h, ytmp, modes, params, K[4], work)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A61 * K[0, i] + _A62 * K[1, i] + _A63 * K[2, i]
                              + _A64 * K[3, i] + _A65 * K[4, i])
    rhs(model, t_new, ytmp, modes, params, K[5], work)
    for i in range(n):
        y_new[i] = y[i] + h * (_B1 * K[0, i] + _B3 * K[2, i] + _B4 * K[3, i]
                               + _B5 * K[4, i] + _B6 * K[5, i])
    rhs(model, t_new, y_new, modes, params, K[6], work)


@njit(**_JIT)
def _error_norm(y, y_new, K, h, rtol, atol):
    """RMS norm of the embedded error estimate h*sum E_i k_i scaled by
    sc_i = atol_i + rtol*max(|y_i|, |y_new_i|)  (HNW eq. (4.11); SciPy rk.py).
    Returns inf if y_new is not finite."""
    n = y.size
    s = 0.0
    for i in range(n):
        yn = y_new[i]
        if not math.isfinite(yn):
            return np.inf
        e = h * (_E1 * K[0, i] + _E3 * K[2, i] + _E4 * K[3, i] + _E5 * K[4, i]
                 + _E6 * K[5, i] + _E7 * K[6, i])
        sc = atol[i] + rtol * max(abs(y[i]), abs(yn))
        r = e / sc
        s += r * r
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
        out[i] = y[i] + h * (w1 * K[0, i] + w3 * K[2, i] + w4 * K[3, i] + w5 * K[4, i]
                             + w6 * K[5, i] + w7 * K[6, i])


@njit(**_JIT)
def _rms_scaled(v, w, y, rtol, atol, h_inv):
    s = 0.0
    for i in range(v.size):
        r = (v[i] - w[i]) * h_inv / (atol[i] + rtol * abs(y[i]))
        s += r * r
    return math.sqrt(s / v.size)


@njit(**_JIT)
def _initial_step(model, t, y, f, modes, params, interval, h_max, rtol, atol, y1, f1, work):
    """Automatic initial step, HNW Sec. II.4 'Starting step size' (SciPy select_initial_step)
    with error-estimator order 4. Costs one rhs evaluation (into f1)."""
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
        h1 = (0.01 / max(d1, d2)) ** _H1_EXPONENT
    if not math.isfinite(h1):
        h1 = h0
    h = min(100.0 * h0, h1, interval)
    if h_max > 0.0:
        h = min(h, h_max)
    return h


@njit(**_JIT)
def _locate(model, k, t, h, y, K, modes, params, ga, gb, yint, gtmp, tol, work):
    """Earliest crossing of event k on the dense output of the step [t, t+h]:
    Illinois (modified regula falsi) on x in [0, 1] with g_k(x=0) = ga > 0 and
    g_k(x=1) = gb <= 0 (Dowell & Jarratt 1971). Returns the right end x of the final
    bracket (the side with g_k <= 0) once the bracket is narrower than tol (time units)."""
    a = 0.0
    fa = ga
    b = 1.0
    fb = gb
    side = 0
    ah = abs(h)
    for _ in range(EVENT_MAX_ITER):
        if (b - a) * ah <= tol:
            break
        x = b - fb * (b - a) / (fb - fa)
        if not (x > a and x < b):
            x = 0.5 * (a + b)
            if not (x > a and x < b):
                break
        _dense(y, K, h, x, yint)
        events(model, t + x * h, yint, modes, params, gtmp, work)
        fx = gtmp[k]
        if fx <= 0.0:
            b = x
            fb = fx
            if fx == 0.0:
                break
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a = x
            fa = fx
            if side == 1:
                fb *= 0.5
            side = 1
    return b


# ---------------------------------------------------------------- driver
@njit(**_JIT)
def integrate(model, y0, modes, params, t0, t_end, t_stops, t_out, rtol, atol, h0, h_max,
              max_rhs, max_events, stats, y_out):
    """Adaptive DOPRI5 integration of model ``model`` from (t0, y0) to t_end.

    Parameters
    ----------
    model : int          model id (mc.core.models), dispatched by if/elif.
    y0 : float64[n]      initial state (copied, not modified).
    modes : int64[m]     discrete modes, held constant within each step; modified in place
                         by on_event / on_stop (the final modes are returned this way).
    params : float64[p]  model parameters (read only by convention).
    t0, t_end : float    interval, t_end >= t0 (forward integration only).
    t_stops : float64[s] sorted times in (t0, t_end] on which a step lands exactly; then
                         on_stop(model, i, ...) is called and f recomputed.
    t_out : float64[q]   sorted output grid; y_out[k] = y(t_out[k]) from the 4th-order
                         dense output (exact step-end values where t_out[k] is t0, a stop,
                         an event time or t_end; at stops/events the value before the
                         handler, i.e. the left limit). Points < t0 or beyond t_reached stay NaN.
    rtol : float         relative tolerance (>= 0).
    atol : float64[n]    absolute tolerances per component (> 0).
    h0 : float           initial step; <= 0: automatic (HNW II.4).
    h_max : float        maximum step; <= 0: unlimited.
    max_rhs : int        budget of rhs evaluations (<= 0: unlimited); the integration stops
                         with MAX_RHS_EVALS before an attempt that would exceed it.
    max_events : int     stop with TOO_MANY_EVENTS when event number max_events+1 is
                         located (its handler is not called); < 0: unlimited.
    stats : float64[r]   running statistics, updated by observe(model, ...) and
                         on_event(model, ...) only.
    y_out : float64[q, n] output (filled with NaN first).

    Returns
    -------
    (status, t_reached, n_accepted, n_rejected, n_rhs, n_events) -- status codes in
    mc.status; n_events counts located events (including one that caused
    TOO_MANY_EVENTS).

    Work arrays (stages, scratch of models.n_work(model) floats) are allocated once per
    call; the step loop allocates nothing.

    Events: with modes fixed, g = events(model, t, y, ...) is evaluated after each accepted
    step; event j fires if g_j > 0 at the step start and g_j <= 0 at its end. The earliest
    crossing t* (smallest over the fired events, ties -> lowest index) is located on the
    dense output to EVENT_TOL_ULPS ulps, the step is re-taken from its start with
    h = t* - t so that y(t*) is 5th-order accurate, grid points up to t* are emitted,
    post_step and observe are called, then on_event(model, j, ...). Other events that were
    armed in that step and still have g <= 0 at t* (re-evaluated after each handler) are
    handled at the same time in index order. Then observe is called again and f and g are
    recomputed (an event whose g stays <= 0 is not armed for the next step: no chatter).
    """
    n = y0.size
    n_out = t_out.size
    n_stops = t_stops.size
    for k in range(y_out.shape[0]):
        for i in range(y_out.shape[1]):
            y_out[k, i] = np.nan
    n_acc = 0
    n_rej = 0
    n_rhs = 0
    n_ev = 0
    t = t0

    # ---- input checks (no exceptions in the core)
    if n == 0 or atol.size != n or y_out.shape[0] != n_out or (n_out > 0 and y_out.shape[1] != n):
        return INVALID_INPUT, t, n_acc, n_rej, n_rhs, n_ev
    if not (rtol >= 0.0) or not math.isfinite(t0) or not math.isfinite(t_end) or t_end < t0:
        return INVALID_INPUT, t, n_acc, n_rej, n_rhs, n_ev
    for i in range(n):
        if not (atol[i] > 0.0):
            return INVALID_INPUT, t, n_acc, n_rej, n_rhs, n_ev

    # ---- work arrays (allocated once per call)
    ne = _n_events(model)
    ne1 = max(ne, 1)
    K = np.empty((7, n))
    y = np.empty(n)
    y_new = np.empty(n)
    f = np.empty(n)
    ytmp = np.empty(n)
    yint = np.empty(n)
    g_cur = np.ones(ne1)
    g_new = np.ones(ne1)
    g_tmp = np.ones(ne1)
    fire = np.zeros(ne1, dtype=np.bool_)
    work = np.empty(max(_n_work(model), 1))

    for i in range(n):
        y[i] = y0[i]
    rhs(model, t, y, modes, params, f, work)
    n_rhs += 1
    for i in range(n):
        if not (math.isfinite(y[i]) and math.isfinite(f[i])):
            return NONFINITE_STATE, t, n_acc, n_rej, n_rhs, n_ev

    i_out = 0
    while i_out < n_out and t_out[i_out] <= t0:
        if t_out[i_out] == t0:
            for i in range(n):
                y_out[i_out, i] = y[i]
        i_out += 1
    observe(model, t, y, modes, params, stats, work)
    if ne > 0:
        events(model, t, y, modes, params, g_cur, work)
    i_stop = 0
    while i_stop < n_stops and t_stops[i_stop] <= t0:
        i_stop += 1

    if t_end == t0:
        return OK, t, n_acc, n_rej, n_rhs, n_ev
    if h0 > 0.0:
        h_abs = h0
    else:
        h_abs = _initial_step(model, t, y, f, modes, params, t_end - t0, h_max, rtol, atol,
                              ytmp, yint, work)
        n_rhs += 1
    err_old = ERR_OLD_MIN
    status = OK

    while t < t_end:
        if i_stop < n_stops and t_stops[i_stop] < t_end:
            target = t_stops[i_stop]
        else:
            target = t_end
        min_step = MIN_STEP_ULPS * (np.nextafter(t, np.inf) - t)
        if h_max > 0.0 and h_abs > h_max:
            h_abs = h_max
        if h_abs < min_step:
            h_abs = min_step
        rejected = False
        nonfinite = False
        # ---- step attempts
        while True:
            if max_rhs > 0 and n_rhs + STAGE_RHS > max_rhs:
                status = MAX_RHS_EVALS
                break
            if h_abs < min_step:
                status = NONFINITE_STATE if nonfinite else STEP_UNDERFLOW
                break
            t_new = t + h_abs
            if t_new >= target:
                t_new = target
            h = t_new - t
            _dp_step(model, t, h, t_new, y, f, modes, params, K, ytmp, y_new, work)
            n_rhs += STAGE_RHS
            err = _error_norm(y, y_new, K, h, rtol, atol)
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
                    factor = SAFETY * err ** ERROR_EXPONENT
                    if BETA != 0.0:
                        factor *= err_old ** BETA
                    factor = min(MAX_FACTOR, factor)
                if rejected:
                    factor = min(1.0, factor)
                h_abs = h * factor
                err_old = max(err, ERR_OLD_MIN)
                break
            n_rej += 1
            rejected = True
            nonfinite = False
            h_abs = h * max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
        if status != OK:
            break

        # ---- projection, then events on the accepted step (modes held fixed)
        post_step(model, y_new, params)
        j_fire = -1
        if ne > 0:
            events(model, t_new, y_new, modes, params, g_new, work)
            x_best = 2.0
            tscale = max(abs(t_new), h)
            tol = EVENT_TOL_ULPS * (np.nextafter(tscale, np.inf) - tscale)
            for k in range(ne):
                if g_cur[k] > 0.0 and g_new[k] <= 0.0:
                    xk = _locate(model, k, t, h, y, K, modes, params, g_cur[k], g_new[k],
                                 yint, g_tmp, tol, work)
                    if xk < x_best:
                        x_best = xk
                        j_fire = k
            if j_fire >= 0 and x_best < 1.0:
                t_star = t + x_best * h
                if t_star < t_new:
                    if t_star <= t:
                        t_star = np.nextafter(t, np.inf)
                    # re-take the step to t* for a 5th-order state at the event
                    h = t_star - t
                    t_new = t_star
                    _dp_step(model, t, h, t_new, y, f, modes, params, K, ytmp, y_new, work)
                    n_rhs += STAGE_RHS
                    for i in range(n):
                        if not math.isfinite(y_new[i]):
                            status = NONFINITE_STATE
                    if status != OK:
                        break
                    post_step(model, y_new, params)
                    events(model, t_new, y_new, modes, params, g_new, work)
                    # The located t* comes from the 4th-order interpolant; the re-taken
                    # 5th-order state may not have crossed yet.  Fire only events that
                    # have crossed at the accurate state (a handler must see its state on
                    # the far side of its switching surface); otherwise accept the step
                    # to t* and let the next, very short, bracket catch the crossing.
                    j_fire = -1
                    for k in range(ne):
                        if g_cur[k] > 0.0 and g_new[k] <= 0.0:
                            j_fire = k
                            break

        # ---- accept: grid output, advance (FSAL)
        while i_out < n_out and t_out[i_out] <= t_new:
            if t_out[i_out] == t_new:
                for i in range(n):
                    y_out[i_out, i] = y_new[i]
            else:
                _dense(y, K, h, (t_out[i_out] - t) / h, y_out[i_out])
            i_out += 1
        t = t_new
        y, y_new = y_new, y
        for i in range(n):
            f[i] = K[6, i]
        n_acc += 1
        observe(model, t, y, modes, params, stats, work)

        # ---- event handlers at t (g_new holds the pre-handler event values at t)
        handled = False
        if j_fire >= 0:
            for k in range(ne):
                fire[k] = (k == j_fire) or (g_cur[k] > 0.0 and g_new[k] <= 0.0)
            n_ev += 1
            if max_events >= 0 and n_ev > max_events:
                status = TOO_MANY_EVENTS
                break
            on_event(model, j_fire, t, y, modes, params, stats, work)
            for k in range(ne):
                if k != j_fire and fire[k]:
                    events(model, t, y, modes, params, g_tmp, work)
                    if g_tmp[k] <= 0.0:
                        n_ev += 1
                        if max_events >= 0 and n_ev > max_events:
                            status = TOO_MANY_EVENTS
                            break
                        on_event(model, k, t, y, modes, params, stats, work)
                    else:
                        fire[k] = False
            if status != OK:
                break
            handled = True
        # ---- stop handlers
        while i_stop < n_stops and t_stops[i_stop] <= t:
            on_stop(model, i_stop, t, y, modes, params)
            i_stop += 1
            handled = True
        if handled:
            observe(model, t, y, modes, params, stats, work)
            rhs(model, t, y, modes, params, f, work)
            n_rhs += 1
            for i in range(n):
                if not (math.isfinite(y[i]) and math.isfinite(f[i])):
                    status = NONFINITE_STATE
            if status != OK:
                break
            if ne > 0:
                events(model, t, y, modes, params, g_cur, work)
                if j_fire >= 0:
                    # A handled event whose handler left its g unchanged (e.g. an apex
                    # counter, or a bounce that only reverses the velocity) stays disarmed
                    # until g > 0 at the end of a later step: the located t* may lie a few
                    # ulps before the crossing, and re-arming on g = +tiny would fire the
                    # same event again immediately.
                    for k in range(ne):
                        if fire[k] and g_cur[k] == g_new[k]:
                            g_cur[k] = 0.0
        elif ne > 0:
            g_cur, g_new = g_new, g_cur

    return status, t, n_acc, n_rej, n_rhs, n_ev


@njit(**_JIT)
def integrate_fixed(model, y0, modes, params, t0, t_end, n_steps, y_end):
    """Fixed-step DOPRI5 (5th-order solution, no error control, no events/stops/observe;
    post_step is applied): n_steps steps of h = (t_end - t0)/n_steps, t_k = t0 + k h,
    landing exactly on t_end. Fills y_end; returns (status, n_rhs). For convergence tests."""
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


def solve(model, y0, t_end, *, t0=0.0, modes=None, params=(), t_stops=(), t_out=None,
          rtol=1e-6, atol=1e-9, h0=0.0, h_max=0.0, max_rhs=0, max_events=-1, stats=None):
    """Convenience wrapper around :func:`integrate` (not jitted). Converts arguments to
    the canonical dtypes (one numba specialisation), broadcasts a scalar atol, defaults
    t_out to [t0, t_end], modes to int64 zeros(1) and stats to zeros(4); copies modes."""
    y0 = np.ascontiguousarray(y0, dtype=np.float64).ravel()
    n = y0.size
    modes = (np.zeros(1, np.int64) if modes is None
             else np.array(modes, dtype=np.int64).ravel())
    params = np.ascontiguousarray(params, dtype=np.float64).ravel()
    t_stops = np.ascontiguousarray(t_stops, dtype=np.float64).ravel()
    t_out = (np.array([t0, t_end], dtype=np.float64) if t_out is None
             else np.ascontiguousarray(t_out, dtype=np.float64).ravel())
    atol = np.ascontiguousarray(np.broadcast_to(np.asarray(atol, dtype=np.float64), (n,)))
    stats = (np.zeros(4) if stats is None
             else np.array(stats, dtype=np.float64).ravel())
    y_out = np.empty((t_out.size, n))
    st, tr, na, nr, nf, nev = integrate(int(model), y0, modes, params, float(t0),
                                        float(t_end), t_stops, t_out, float(rtol), atol,
                                        float(h0), float(h_max), int(max_rhs),
                                        int(max_events), stats, y_out)
    return Solution(int(st), float(tr), int(na), int(nr), int(nf), int(nev), t_out, y_out,
                    modes, stats)
