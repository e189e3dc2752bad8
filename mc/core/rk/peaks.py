"""Peaks located on the dense output: the maxima of the model's peak quantities inside an accepted step
(_refine_peaks, _locate_peak)."""

from numba import njit

from ..jit import KERNEL
from .bundles import _slim
from ..models import (
    observe,
    peak_rates,
    peak_threshold,
)
from ..reuse import REUSE_NONE
from .constants import PEAK_MAX_ITER, PEAK_TOL_X
from .dense import _dense_any, _dense_deriv_any, _ensure_dense


@njit(**KERNEL)
def _locate_peak(pb, i, t, h, xb, da, db, S, pk):
    """The maximum of peak quantity i inside the step [t, t + xb h] of the dense output (y, K, h): the root of
    its rate dq_i, dq_i(0) = da > 0, dq_i(xb) = db < 0, by regula falsi with the Illinois modification (a
    smooth, nearly linear rate near a maximum: few iterations), to PEAK_TOL_X of the step.  Returns x, the
    last iterate, whose dense state is left in S.yint (and its geometry in S.work).

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    i : int
        Peak quantity index (the model's PK_* layout).
    t, h : float
        Start and size of the step whose dense output (S.y, S.K) is searched.
    xb : float
        Right end of the bracket, as a fraction of h (the step may end at a switch, xb < 1).
    da, db : float
        dq_i at x = 0 (> 0) and at xb (< 0), in the quantity's unit per second.
    S : Stages
        The step's dense output (y, K); yint and work scratch.
    pk : PeakScratch
        q_s, dq_s, f_d scratch.
    """
    model, modes, params = pb.model, pb.modes, pb.params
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
        peak_rates(model, t + x * h, yint, fd, modes, params, work, qs, dqs, REUSE_NONE)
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


@njit(**KERNEL)
def _refine_peaks(pb, t, h, xe, S, pk):
    """Peaks inside the accepted step [t, t + xe h] (dense output y, K, h; xe < 1 where a switch ended it):
    for every peak quantity i whose rate goes from dqa_i > 0 at its start to dqb_i < 0 at its end (an
    interior maximum) and whose tangent lines at both ends, qa_i + H dqa_i s and qb_i + H dqb_i (s - 1)
    (H = xe h), meet above peak_threshold (a bound of a concave q_i over the step), the maximum is located
    (_locate_peak) and observe called on its dense state, so that the statistics hold the maximum
    itself, not the larger of the step's end values.  Returns the number located.

    Parameters
    ----------
    pb : Problem
        The model id, its modes, parameters, statistics and Controls (bundles.Problem).
    t, h : float
        Start and size of the accepted step (dense output S.y, S.K, h).
    xe : float
        Its end as a fraction of h (< 1 where a switch ended it).
    S : Stages
        The step's arrays.
    pk : PeakScratch
        q_a, dq_a at the step's start and q_b, dq_b at its end (read), scratch.
    """
    model, modes, params, stats = pb.model, pb.modes, pb.params, pb.stats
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
        _ensure_dense(_slim(pb), t, h, S)
        x = _locate_peak(pb, i, t, h, xe, d0, d1, S, pk)
        observe(model, t + x * h, S.yint, modes, params, stats, S.work, True)
        n_loc += 1
    return n_loc
