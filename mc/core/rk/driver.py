"""The drivers: integrate (allocates its arrays once, then the no-NRT step loop _drive) and the fixed-step
integrate_fixed (convergence tests)."""

import math

import numpy as np
from numba import njit

from ..jit import ALLOC, KERNEL
from ..models import (
    rhs,
    n_work as _n_work,
    observe,
    post_step,
)
from ...status import OK, NONFINITE_STATE, INVALID_INPUT
from .constants import ERR_OLD_MIN, STAGE_RHS
from .bundles import Grid, Problem, Scratch, _alloc_events, _alloc_peaks, _alloc_stages
from .steps import _dp_step
from .control import _initial_step
from .phases import (
    _after_step,
    _after_switch,
    _find_switch,
    _handle_switches,
    _inputs_valid,
    _output_and_advance,
    _peaks_at_end,
    _peaks_carry,
    _propose_step,
    _trace_flags,
    _start,
    _trace_row,
)


@njit(**ALLOC)
def integrate(model, y0, modes, params, t0, t_end, ctl, rec):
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
    ctl : Controls
        Tolerances, step limits, budgets and switches (:func:`controls`).
    rec : Record
        The stops and what the run records (bundles.Record): ``rec.t_stops`` sorted times in (t0, t_end]
        on which a step lands exactly (then on_stop(model, i, ...) is called and f recomputed);
        ``rec.t_out`` the sorted output grid and ``rec.y_out`` float64[q, n] its states, y_out[k] =
        y(t_out[k]) from the 4th-order dense output (filled with NaN first; exact step-end values where
        t_out[k] is t0, a stop, an event time or t_end; at stops/events the value before the handler,
        i.e. the left limit; points < t0 or beyond t_reached stay NaN); ``rec.stats`` the running
        statistics, updated by observe(model, ...) and on_event(model, ...) only; ``rec.trace`` None
        (nothing recorded) or float64[m, N_TRACE], row k describing accepted step k (columns TR_*) for
        the first m steps.

    Returns
    -------
    (status, t_reached, n_accepted, n_rejected, n_rhs, n_events) -- status codes in mc.status; n_events
    counts located events (including one that caused TOO_MANY_EVENTS).  The arrays (Stages,
    EventScratch, PeakScratch) are allocated once per call; the step loop allocates nothing.
    """
    y_out = rec.y_out
    y_out[:] = np.nan
    if not _inputs_valid(y0, t0, t_end, rec.t_out, y_out, ctl):
        return INVALID_INPUT, t0, 0, 0, 0, 0
    S = _alloc_stages(model, y0.size)
    for i in range(y0.size):
        S.y[i] = y0[i]
    pb = Problem(model, modes, params, rec.stats, ctl)
    sc = Scratch(S, _alloc_events(model), _alloc_peaks(model, y0.size, ctl.peaks))
    # the step loop gets the same bundles as before Record (Grid, trace apart): its code is unchanged
    return _drive(pb, t0, t_end, Grid(rec.t_stops, rec.t_out, y_out), rec.trace, sc)


@njit(**KERNEL)
def _drive(pb, t0, t_end, grid, trace, sc):
    """integrate's step loop from S.y = y0 at t0 on the bundles it built (pb: Problem, grid: Grid, sc:
    Scratch of the arrays it allocated): compiled without reference counting (mc/core/jit.py), as every
    kernel it calls, so that taking an array out of a bundle costs nothing (an NRT loop measured +27 %).
    Result as integrate's."""
    model, modes, params = pb.model, pb.modes, pb.params
    stats, ctl = pb.stats, pb.ctl
    t_stops = grid.t_stops
    S, pk = sc.S, sc.pk
    n_stops = t_stops.size
    n_acc, n_rej, n_ev = 0, 0, 0
    t = t0
    status, n_rhs, i_out, i_stop = _start(pb, t0, grid, sc)
    if status != OK:
        return status, t, n_acc, n_rej, n_rhs, n_ev
    if t_end == t0:
        return OK, t, n_acc, n_rej, n_rhs, n_ev
    h_abs = ctl.h0
    if not (h_abs > 0.0):
        h_abs = _initial_step(pb, t, t_end - t0, S)
        n_rhs += 1
    err_old = ERR_OLD_MIN
    h_pred = -1.0  # anticipated step to just past a predicted crossing

    while t < t_end:
        if i_stop < n_stops and t_stops[i_stop] < t_end:
            target = t_stops[i_stop]
        else:
            target = t_end
        status, t_new, h, h_abs, h_ctrl, err_step, err_old, n_rhs, rej, cut, is_micro = _propose_step(
            pb, t, target, h_abs, h_pred, err_old, n_rhs, S
        )
        n_rej += rej
        if status != OK:
            break
        h_taken = h
        t_begin = t
        status, j_fire, t_new, h, f_stale, fresh, n_rhs = _find_switch(pb, t, h, t_new, err_step, is_micro, n_rhs, sc)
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
            located = _peaks_at_end(pb, t, h, t_new, j_fire < 0 and not f_stale, fresh, sc)
        i_out = _output_and_advance(pb, t, h, t_new, grid, i_out, S)
        n_rhs += S.dk[1]  # a DOP853 step's dense-output stages
        S.dk[1] = 0
        t = t_new
        if trace is not None and n_acc < trace.shape[0]:
            _trace_row(
                trace[n_acc],
                t_begin,
                t,
                h_ctrl,
                j_fire,
                _trace_flags(cut, is_micro, h != h_taken, located > 0),
                n_rhs,
                err_step,
                rej,
            )
        n_acc += 1

        status, n_ev, i_stop, handled = _handle_switches(pb, t, j_fire, t_stops, i_stop, n_ev, sc)
        if status != OK:
            break
        h_pred = -1.0
        pk_next = False
        if handled:
            if pk_end:
                _peaks_carry(pk)
            status, n_rhs, h_pred = _after_switch(pb, t, j_fire, h_abs, n_rhs, sc)
            if status != OK:
                break
            pk_next = pk.n > 0
        else:
            n_rhs, h_pred, pk_next = _after_step(pb, t, h, is_micro, f_stale, n_rhs, sc)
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
    pb = Problem(model, modes, params, np.zeros(1), None)  # no statistics, no Controls
    for i in range(n):
        y[i] = y0[i]
    rhs(model, t0, y, modes, params, f, work)
    n_rhs = 1
    h = (t_end - t0) / n_steps
    status = OK
    for k in range(n_steps):
        t = t0 + k * h
        t_new = t_end if k == n_steps - 1 else t0 + (k + 1) * h
        _dp_step(pb, t, t_new - t, t_new, y, f, K, ytmp, y_new, work)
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
