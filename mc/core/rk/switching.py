"""Switches: event location on the dense output (_locate, _earliest_crossing), the step's end moved back
to the earliest crossing (_end_at_switch, _retake), the anticipated steps (_anticipate,
_anticipate_recurrence, _anticipate_after_switch, _record_firings) and the handlers (_handle_events)."""

import math

import numpy as np
from numba import njit

from ..jit import KERNEL
from .bundles import _slim
from ..models import (
    events,
    event_one,
    on_event,
    post_step,
)
from ...status import OK, NONFINITE_STATE, TOO_MANY_EVENTS
from .constants import (
    ANTICIPATE_MARGIN,
    DENSE_ERR_RATIO,
    DENSE_K,
    DENSE_SWITCH_ERR,
    EPS,
    EVENT_MAX_ITER,
    EVENT_TOL_U,
    RECUR_TOL,
    RETAKE_MARGIN,
    STAGE_RHS,
    STAGE_RHS8,
)
from .steps import _dp8_step, _dp_step, _error_norm, _error_norm8
from .dense import _dense_any, _ensure_dense


@njit(**KERNEL)
def _locate(pb, k, t, h, lo, hi, tol_x, S, gtmp):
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
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    k : int
        Event index.
    t, h : float
        Start and size of the step whose dense output (S.y, S.K) is searched.
    lo, hi : (float, float)
        The bracket's ends (x, g_k(x)): x in [0, 1], g_k > 0 at lo, <= 0 at hi.
    tol_x : float
        Width of the final bracket, as a fraction of h.
    S : Stages
        The dense output; yint and work scratch.
    gtmp : float64[n_events]
        Scratch of event_one.
    """
    model, modes, params = pb.model, pb.modes, pb.params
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


@njit(**KERNEL)
def _earliest_crossing(pb, t, h, x_guess, tol_x, S, ev):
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
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    t, h : float
        Start and size of the step (dense output S.y, S.K).
    x_guess : float
        A predicted crossing as a fraction of h (used when in (0, 1)).
    tol_x : float
        The root finder's tolerance, as a fraction of h.
    S : Stages
        The dense output; yint and work scratch.
    ev : EventScratch
        armed, g_cur (g at t), g_new (g at t + h) read; g_tmp, order, x_lin scratch.
    """
    model, modes, params = pb.model, pb.modes, pb.params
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
            xk, it = _locate(pb, k, t, h, (xa, ga), (xb, gb), tol_x, S, gtmp)
            n_it += it
            j_first = k
            x_first = xk
            continue
        _dense_any(S, h, x_first, yint)
        gk = event_one(model, k, t + x_first * h, yint, modes, params, gtmp, work)
        n_it += 1
        if gk > 0.0:
            continue  # crosses after the earliest one found so far
        xk, it = _locate(pb, k, t, h, (0.0, g_cur[k]), (x_first, gk), tol_x, S, gtmp)
        n_it += it
        if xk < x_first or (xk == x_first and k < j_first):
            x_first = xk
            j_first = k
    return j_first, x_first, n_it


@njit(**KERNEL)
def _dense_switch_weight(x):
    """16 x^2 (1 - x)^2: the dense output reproduces y, f at x = 0 and the 5th-order y_new, f_new
    at x = 1 (tableau_dopri5.P; tests/core/test_tableau.py), so its deviation from the step's 5th-order
    solution vanishes quadratically at both ends; 1 at x = 1/2."""
    u = x * (1.0 - x)
    return 16.0 * u * u


@njit(inline="always", **KERNEL)
def _retake(pb, t, h, t_new, high, S):
    """_end_at_switch's re-take of the step from t to t_new = t + h with the method of the step it
    replaces (high: DOP853, with its dense output; else DOPRI5).  Returns (finite, err): whether y_new
    is finite, and (if it is) the step's error norm."""
    ctl = pb.ctl
    y = S.y
    y_new = S.y_new
    ytmp = S.ytmp
    if high:
        _dp8_step(_slim(pb), t, h, t_new, S)
    else:
        _dp_step(pb, t, h, t_new, y, S.f, S.K, ytmp, y_new, S.work)
        S.dk[0] = DENSE_K
    for i in range(y.size):
        if not math.isfinite(y_new[i]):
            return False, np.inf
    if high:
        err = _error_norm8(y, y_new, S.K8, h, ctl.rtol, ctl.atol, ytmp, S.yint)
        _ensure_dense(_slim(pb), t, h, S)
        return True, err
    return True, _error_norm(y, y_new, S.K, h, ctl.rtol, ctl.atol, ytmp)


@njit(**KERNEL)
def _end_at_switch(pb, t, h, t_new, err, f_stale, n_rhs, S, ev):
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
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    t, h, t_new : float
        Start, size and end of the accepted step.
    err : float
        Its scaled error norm (<= 1).
    f_stale : bool
        K[6] is not f(t_new, y_new) (a micro-step).
    n_rhs : int
        rhs evaluations so far.
    S : Stages
        The step (y, f, K, y_new; ytmp, yint, work scratch); y_new, K replaced where it is re-taken.
    ev : EventScratch
        armed, g_cur read; g_new updated; g_tmp, order, x_lin scratch.
    """
    model, modes, params = pb.model, pb.modes, pb.params
    ctl = pb.ctl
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
    _ensure_dense(_slim(pb), t, h, S)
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
        j_fire, x, _ = _earliest_crossing(_slim(pb), t, h, x_guess, tol_x, S, ev)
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
        finite, err = _retake(pb, t, h, t_new, high, S)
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


@njit(**KERNEL)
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


@njit(**KERNEL)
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


@njit(**KERNEL)
def _record_firings(fire, t, t_fire):
    """Shift in t as the newest firing time of every event handled at t (fire[k])."""
    for k in range(fire.size):
        if fire[k]:
            for m in range(t_fire.shape[1] - 1, 0, -1):
                t_fire[k, m] = t_fire[k, m - 1]
            t_fire[k, 0] = t


@njit(**KERNEL)
def _anticipate_after_switch(pb, t, dt, S, ev):
    """_anticipate right after a switch, where g has no history in the new modes: g at t + dt on the
    Euler step y + dt f (dt a small fraction of the next step, ANTICIPATE_FD) stands for g(t + dt)
    (a forward difference for g').  Leaves the geometry of that state in work.

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    t, dt : float
        The switch's time and the forward difference's interval.
    S : Stages
        y, f at t (read); ytmp, work scratch.
    ev : EventScratch
        armed, g_cur (g at t) read; g_tmp scratch.
    """
    model, modes, params = pb.model, pb.modes, pb.params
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


@njit(**KERNEL)
def _handle_events(pb, j_fire, t, n_ev, S, ev):
    """Call on_event for j_fire, then for every other event armed in the step whose g is still
    <= 0 at t (re-evaluated after each handler), in index order.  fire[k] marks the handled
    ones.  Returns (status, n_ev).

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    j_fire : int
        The located event.
    t : float
        The switch's time.
    n_ev : int
        Events handled so far (pb.ctl.max_events bounds them, < 0: unlimited); the handlers change
        pb.modes and count the switches in pb.stats.
    S : Stages
        y at t (changed by the handlers), work scratch.
    ev : EventScratch
        armed and g_new (g at t before the handlers) read; fire set; g_tmp scratch.
    """
    model, modes, params = pb.model, pb.modes, pb.params
    stats = pb.stats
    max_events = pb.ctl.max_events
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
