"""The driver's phases, inline kernels of the step loop (mc/core/rk/driver.py): _start, _propose_step,
_find_switch, _peaks_at_end, _output_and_advance, _trace_row, _handle_switches, _after_switch,
_after_step, _peaks_carry, and integrate's input checks (_inputs_valid)."""

import math

import numpy as np
from numba import njit

from ..jit import KERNEL
from .bundles import _slim
from ..models import (
    rhs,
    events,
    on_stop,
    observe,
    post_step,
    peak_rates,
)
from ..reuse import REUSE_NONE, REUSE_PEAKS, REUSE_WORK
from ...status import OK, NONFINITE_STATE
from .constants import (
    ANTICIPATE_FD,
    MICRO_ERR_MAX,
    MICRO_RHS,
    MICRO_STEP_FRACTION,
    MIN_STEP_ULPS,
    STAGE_RHS,
    TRF_ANTICIPATED,
    TRF_MICRO,
    TRF_PEAK,
    TRF_RETAKEN,
    TR_ERR,
    TR_EVENT,
    TR_FLAGS,
    TR_H,
    TR_H_CTRL,
    TR_REJECTED,
    TR_RHS,
    TR_T,
)
from .steps import _micro_step
from .dense import _dense_any, _dense_deriv_any, _ensure_dense
from .peaks import _refine_peaks
from .control import _attempt_step
from .switching import (
    _anticipate,
    _anticipate_after_switch,
    _anticipate_recurrence,
    _end_at_switch,
    _handle_events,
    _record_firings,
)


@njit(inline="always", **KERNEL)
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


@njit(inline="always", **KERNEL)
def _start(pb, t0, grid, sc):
    """The state at t0 (S.y = y0): f = f(t0, y0), the grid points at t0, the events armed where g > 0,
    observe and the peak quantities at t0, the stops passed.  Returns (status, n_rhs, i_out, i_stop)."""
    model, modes, params = pb.model, pb.modes, pb.params
    stats = pb.stats
    t_stops, t_out, y_out = grid.t_stops, grid.t_out, grid.y_out
    S, ev, pk = sc.S, sc.ev, sc.pk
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
        peak_rates(model, t0, y, f, modes, params, work, pk.q_a, pk.dq_a, REUSE_WORK if ev.n > 0 else REUSE_NONE)
    i_stop = 0
    while i_stop < t_stops.size and t_stops[i_stop] <= t0:
        i_stop += 1
    return OK, 1, i_out, i_stop


@njit(inline="always", **KERNEL)
def _propose_step(pb, t, target, h_abs, h_pred, err_old, n_rhs, S):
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
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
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
    S : Stages
        The step's arrays (y, f read; K, y_new filled).

    Returns
    -------
    (status, t_new, h, h_abs, h_ctrl, err_step, err_old, n_rhs, rej, cut, is_micro):
    the accepted step's end and size, the next proposal, this step's proposal before the anticipation,
    the step's error norm, the controller's error memory, rhs count, rejected attempts, whether the
    anticipation shortened it and whether it is a micro-step.
    """
    ctl = pb.ctl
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
        err_step = _micro_step(pb, t, h, t_new, S)
        n_rhs += MICRO_RHS
        is_micro = err_step <= MICRO_ERR_MAX  # else (or not finite): a DOPRI5 step instead
    status = OK
    if is_micro:
        h_abs = h_ctrl  # the controller's state is left as it was
    else:
        # DOP853 for the steps the controller sizes; a step cut to an anticipated crossing is a DOPRI5 step
        # (its size is the crossing's, not the error's, and its dense output costs no extra stages)
        status, t_new, h, h_abs, err_step, n_rhs, rej = _attempt_step(
            pb, t, h_abs, target, min_step, err_old, n_rhs, ctl.high_order and not cut, S
        )
        err_old = err_step
        if status == OK and cut and rej == 0 and h_abs < h_ctrl:
            h_abs = h_ctrl  # a step cut short by the anticipation: the proposal before it
    return status, t_new, h, h_abs, h_ctrl, err_step, err_old, n_rhs, rej, cut, is_micro


@njit(inline="always", **KERNEL)
def _find_switch(pb, t, h, t_new, err_step, is_micro, n_rhs, sc):
    """The projection (post_step), then the events on the accepted step with its modes held: g at its
    end, and where an armed event crossed, the step's end moved back to the earliest crossing
    (_end_at_switch).

    Events: event j fires if it is armed (g_j > 0 at the step start) and g_j <= 0 at its end.  The
    crossings are located on the dense output (only the crossed g_k are evaluated, models.event_one)
    to a time tolerance of EVENT_TOL_U unit roundoffs of |t| + |h| (SUNDIALS' choice, docs/MODEL.md
    "Numerical soundness"); the earliest t* (ties -> lowest index) ends the step.

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    t, h, t_new : float
        Start, size and end of the accepted step.
    err_step : float
        Its error norm.
    is_micro : bool
        It is a micro-step (K[6] is not f(t_new, y_new)).
    n_rhs : int
        rhs evaluations so far.
    sc.S : Stages
        The step's arrays.
    sc.ev : EventScratch
        g_new filled with g at the (new) end.

    Returns
    -------
    (status, j_fire, t_new, h, f_stale, fresh, n_rhs): the event to handle at t_new (-1: none), the
    step's end and the step whose K serves the output up to it, whether K[6] is not f(t_new, y_new),
    whether work holds what the last model call computed at (t_new, y_new).
    """
    model, modes, params = pb.model, pb.modes, pb.params
    S, ev = sc.S, sc.ev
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
                pb, t, h, t_new, err_step, f_stale, n_rhs, S, ev
            )
        fresh = geo_ok  # events(t_new, y_new) was the last call, after the root finder
    return status, j_fire, t_new, h, f_stale, fresh, n_rhs


@njit(inline="always", **KERNEL)
def _peaks_at_end(pb, t, h, t_new, at_fsal, fresh, sc):
    """The peak quantities at the accepted step's end (q_b, dq_b: its FSAL f, else the dense
    derivative where a switch or a micro-step ended it), then the peaks inside it (_refine_peaks).
    Returns the number located.

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    t, h, t_new : float
        Start and size of the step whose K serves the dense output, and its end.
    at_fsal : bool
        K[6] is f(t_new, y_new), the step's FSAL derivative at its end (no switch ended the step and it is
        not a micro-step); else the dense output's derivative stands for it.
    fresh : bool
        work holds the geometry of (t_new, y_new).
    sc.S : Stages
        The step's arrays.
    sc.pk : PeakScratch
        q_b, dq_b filled; q_a, dq_a read.
    """
    model, modes, params = pb.model, pb.modes, pb.params
    S, pk = sc.S, sc.pk
    x_end = (t_new - t) / h
    reuse = REUSE_WORK if fresh else REUSE_NONE
    if at_fsal:
        peak_rates(model, t_new, S.y_new, S.K[6], modes, params, S.work, pk.q_b, pk.dq_b, reuse)
    else:
        _ensure_dense(_slim(pb), t, h, S)
        _dense_deriv_any(S, h, x_end, pk.f_d)
        peak_rates(model, t_new, S.y_new, pk.f_d, modes, params, S.work, pk.q_b, pk.dq_b, reuse)
    return _refine_peaks(_slim(pb), t, h, x_end, S, pk)


@njit(inline="always", **KERNEL)
def _output_and_advance(pb, t, h, t_new, grid, i_out, S):
    """The grid points in (t, t_new] (y_new where a point is t_new itself, else the dense output of the
    step from t with size h), then the state advanced: y = y_new, f = K[6] (FSAL).  Returns i_out."""
    t_out, y_out = grid.t_out, grid.y_out
    y = S.y
    K = S.K
    y_new = S.y_new
    n = y.size
    while i_out < t_out.size and t_out[i_out] <= t_new:
        if t_out[i_out] == t_new:
            for i in range(n):
                y_out[i_out, i] = y_new[i]
        else:
            _ensure_dense(_slim(pb), t, h, S)
            _dense_any(S, h, (t_out[i_out] - t) / h, y_out[i_out])
        i_out += 1
    f = S.f
    for i in range(n):  # copies, not a swap of y and y_new: no refcounting per step
        y[i] = y_new[i]
        f[i] = K[6, i]
    return i_out


@njit(inline="always", **KERNEL)
def _trace_flags(cut, is_micro, retaken, peak):
    """The TRF_* flags of a step trace row: anticipated, micro-step, re-taken, a peak located inside it."""
    return (
        (TRF_ANTICIPATED if cut else 0.0)
        + (TRF_MICRO if is_micro else 0.0)
        + (TRF_RETAKEN if retaken else 0.0)
        + (TRF_PEAK if peak else 0.0)
    )


@njit(inline="always", **KERNEL)
def _trace_row(row, t_begin, t, h_ctrl, j_fire, flags, n_rhs, err_step, rej):
    """One row of integrate's step trace (the TR_* columns): the step [t_begin, t], the controller's
    proposal, the event at its end, its TRF_* flags (_trace_flags), the rhs count, its error norm and
    rejections."""
    row[TR_T] = t
    row[TR_H] = t - t_begin
    row[TR_H_CTRL] = h_ctrl
    row[TR_EVENT] = j_fire
    row[TR_FLAGS] = flags
    row[TR_RHS] = n_rhs
    row[TR_ERR] = err_step
    row[TR_REJECTED] = rej


@njit(inline="always", **KERNEL)
def _handle_switches(pb, t, j_fire, t_stops, i_stop, n_ev, sc):
    """The handlers at t: the located event's and those of the other events still crossed
    (_handle_events; their firing times recorded for the recurrence prediction), then the stops that
    t reached (on_stop).  Returns (status, n_ev, i_stop, handled).

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    j_fire : int
        The event located at t (-1: none).
    t : float
        The step's end.
    t_stops : float64[s]
        The stop times; i_stop the first not yet handled.
    n_ev : int
        Events handled so far (ctl.max_events bounds them).
    sc.S : Stages
        y at t (changed by the handlers).
    sc.ev : EventScratch
        fire set, t_fire updated.
    """
    model, modes, params = pb.model, pb.modes, pb.params
    ctl = pb.ctl
    S, ev = sc.S, sc.ev
    handled = False
    if j_fire >= 0:
        status, n_ev = _handle_events(pb, j_fire, t, n_ev, S, ev)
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


@njit(inline="always", **KERNEL)
def _after_switch(pb, t, j_fire, h_abs, n_rhs, sc):
    """After the handlers at t: f and g recomputed in the new modes, the events re-armed, observe and the
    peak quantities the handlers changed (q_a holds the others'), and the step after it anticipated.

    An event whose g is <= 0 after the handlers is not armed (no chatter), nor is a handled event whose
    handler left its g unchanged, until g > 0 at the end of a later step.  The next step starts from the
    proposal of the step that crossed, shortened where a crossing is predicted (_anticipate_after_switch,
    _anticipate_recurrence).

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    j_fire : int
        The event handled at t (-1: only stops).
    t, h_abs : float
        The switch's time and the controller's next proposal.
    n_rhs : int
        rhs evaluations so far.
    sc.S : Stages
        y at t (read); f recomputed; work, ytmp scratch.
    sc.ev : EventScratch
        g_cur recomputed, armed set; g_new (g before the handlers) and fire read.
    sc.pk : PeakScratch
        q_a, dq_a updated.

    Returns
    -------
    (status, n_rhs, h_pred): NONFINITE_STATE where f is not finite, and the anticipated next step
    (< 0: none).
    """
    model, modes, params = pb.model, pb.modes, pb.params
    stats, ctl = pb.stats, pb.ctl
    S, ev, pk = sc.S, sc.ev, sc.pk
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
        peak_rates(
            model, t, y, f, modes, params, work, pk.q_a, pk.dq_a, REUSE_PEAKS | (REUSE_WORK if ne > 0 else REUSE_NONE)
        )
    h_pred = -1.0
    if ctl.anticipate and ne > 0:
        h_pred = _anticipate_after_switch(_slim(pb), t, ANTICIPATE_FD * h_abs, S, ev)
        h_pred = _anticipate_recurrence(ev.armed, ev.t_fire, t, h_pred)
    return OK, n_rhs, h_pred


@njit(inline="always", **KERNEL)
def _after_step(pb, t, h, is_micro, f_stale, n_rhs, sc):
    """After a step that no handler ended: f recomputed where K[6] is not f(t, y) (a switch state that
    has not crossed, or a micro-step), the events armed where g > 0, the next step anticipated from g
    at both ends of this one, and g_cur = g_new.  Returns (n_rhs, h_pred, pk_next): pk_next when the
    peak quantities at t were recomputed into q_a.

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    t, h : float
        The step's end (now the state's time) and its size.
    is_micro, f_stale : bool
        It was a micro-step; K[6] is not f(t, y).
    n_rhs : int
        rhs evaluations so far.
    sc.S : Stages
        y at t (read), f recomputed where stale.
    sc.ev : EventScratch
        g_new read; armed, g_cur set.
    sc.pk : PeakScratch
        q_a, dq_a recomputed where f was.
    """
    model, modes, params = pb.model, pb.modes, pb.params
    ctl = pb.ctl
    S, ev, pk = sc.S, sc.ev, sc.pk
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
                peak_rates(
                    model,
                    t,
                    S.y,
                    S.f,
                    modes,
                    params,
                    S.work,
                    pk.q_a,
                    pk.dq_a,
                    REUSE_WORK | (REUSE_PEAKS if is_micro else REUSE_NONE),
                )
                pk_next = True
        for k in range(ne):
            ev.armed[k] = ev.g_new[k] > 0.0
        if ctl.anticipate:
            h_pred = _anticipate(ev.armed, ev.g_cur, ev.g_new, h, 0.0)
            h_pred = _anticipate_recurrence(ev.armed, ev.t_fire, t, h_pred)
        for k in range(ne):
            ev.g_cur[k] = ev.g_new[k]
    return n_rhs, h_pred, pk_next


@njit(inline="always", **KERNEL)
def _peaks_carry(pk):
    """The peak quantities at a step's end become those at the next step's start: q_a, dq_a = q_b, dq_b."""
    for i in range(pk.q_b.size):
        pk.q_a[i] = pk.q_b[i]
        pk.dq_a[i] = pk.dq_b[i]
