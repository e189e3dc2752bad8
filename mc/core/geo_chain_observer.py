"""Observers of MODEL_GEOCENTRIC_CHAIN (mc/core/geo_chain_model.py, docs/MODEL.md D20): its running statistics
(observer.geo_observe's, with the chain's tensions and angles) and its output-grid channels."""

from __future__ import annotations

import math

from numba import njit

from .geo_chain_model import GC_N_MODES_TAIL, chain_param_offset, chain_state, node_offset  # noqa: F401
from .geo_layout import (
    CW_ANG,
    CW_DIR_BACK,
    CW_DIR_FRONT,
    CW_RS_T,
    CW_TMAX,
    EXT_ALPHA,
    EXT_APREV,
    EXT_T,
    MODE_NODES,
    MODE_REEL_FREE,
    N_EXT_CH,
    OFF_REEL,
    OFF_W,
    P_TSETTLE,
    S_APREV_DEV_MAX_AFTER,
    S_APREV_DEV_MAX_ALL,
    S_ALPHA_MAX_AFTER,
    S_ALPHA_MAX_ALL,
    S_DMIN,
    S_EXT,
    S_HT_ALPHA_MAX_AFTER,
    S_HT_ALPHA_MAX_ALL,
    S_HT_APREV_MAX_AFTER,
    S_HT_APREV_MAX_ALL,
    S_HT_APREV_MIN_AFTER,
    S_HT_APREV_MIN_ALL,
    S_HT_WRAP_MAX_AFTER,
    S_LDOT_MAX_K,
    S_POWER_MAX_K,
    S_TMAX,
    S_TMAX_K,
    S_TMAX_T_K,
    S_TMIN_AFTER,
    S_TMIN_ALL,
    S_UBRAKE_MAX_K,
    S_UPUSH_MAX_K,
    S_WMAX,
    S_WRAP_MAX_AFTER,
    SAT_STRIDE,
    W_ALPHA,
    W_ALPHA_PREV,
    W_ANGLES,
    W_CHAIN,
    W_DR,
    W_LEN,
    W_WRAP,
)
from .half_angles import alpha_half_tans, angle_of_half_tan
from .jit import KERNEL
from .observer import _ext_put, _max_angle, _max_deviation, _out_interval_cursor, out_grid_offset
from .reels import control_force_at, program_segment
from .tether_nodes import NODE_STRIDE, TN_OK, TP_N_SLOTS


@njit(**KERNEL)
def chain_angles(y, params, work, out, wrap):
    """The nine half-angle tangents of half_angles.alpha_half_tans (4.10) with the chain: alpha_k along the
    reel segment at D (CW_DIR_FRONT), alpha^(k-1) and the wrap angle along the far segment at B
    (CW_DIR_BACK).  Overwrites work's W_DR and W_LEN (left holding the far segments).

    Parameters
    ----------
    y : float64[:]
        State.
    params : float64[:]
        Parameter vector.
    work : float64[GC_N_WORK]
        Holds chain_state(y).
    out : float64[9]
        Output, -.
    wrap : bool
        Also the wrap angles.
    """
    c0 = W_CHAIN
    for pass_ in range(2):
        src = CW_DIR_FRONT if pass_ == 0 else CW_DIR_BACK
        for k in range(3):
            s = 0.0
            for c in range(3):
                v = work[c0 + src + 3 * k + c]
                work[W_DR + 3 * k + c] = v
                s += v * v
            work[W_LEN + k] = math.sqrt(s)
        if pass_ == 0:
            alpha_half_tans(y, params, work, out, False)
        else:
            alpha_half_tans(y, params, work, work[c0 + CW_ANG : c0 + CW_ANG + 9], wrap)
    for i in range(3, 9):
        out[i] = work[c0 + CW_ANG + i]


@njit(**KERNEL)
def _observe_reel(k, t, y, modes, params, stats, seg):
    """The reel demand statistics of geo_observe while reel k pays out (seg: program_segment(t))."""
    U = control_force_at(k, seg[0], seg[1], seg[2], y, params)
    ld = y[OFF_REEL + 2 * k + 1]
    if -U > stats[S_UPUSH_MAX_K + k]:
        stats[S_UPUSH_MAX_K + k] = -U
    if U > stats[S_UBRAKE_MAX_K + k]:
        stats[S_UBRAKE_MAX_K + k] = U
    if ld > stats[S_LDOT_MAX_K + k]:
        stats[S_LDOT_MAX_K + k] = ld
    pw = abs(U * ld)
    if pw > stats[S_POWER_MAX_K + k]:
        stats[S_POWER_MAX_K + k] = pw


@njit(**KERNEL)
def chain_geo_observe(t, y, modes, params, stats, work):
    """observer.geo_observe for MODEL_GEOCENTRIC_CHAIN: the same statistics, the maxima of the tension from the
    largest segment tension, its minima (S_TMIN_*, the interval minima of EXT_T) from the reel segment's, the
    angles from chain_angles.

    Parameters
    ----------
    t : float
        Time, s.
    y : float64[:]
        State.
    modes : int64[:]
        Modes held for the step.
    params : float64[:]
        Parameter vector.
    stats : float64[:]
        Running statistics, updated in place.
    work : float64[GC_N_WORK]
        Scratch.
    """
    if chain_state(t, y, modes, params, work) != TN_OK:
        return
    after = t >= params[P_TSETTLE]
    chain_angles(y, params, work, work[W_ANGLES : W_ANGLES + 9], after)
    ext = -1
    og = out_grid_offset(params)
    n_grid = int(params[og])
    if n_grid > 0 and stats.size >= S_EXT + 2 * N_EXT_CH * n_grid:
        ext = S_EXT + 2 * N_EXT_CH * _out_interval_cursor(t, params, og, n_grid, work)
    c0 = W_CHAIN
    for k in range(3):
        a = work[W_ALPHA + k]
        ap = work[W_ALPHA_PREV + k]
        _max_angle(stats, a, S_HT_ALPHA_MAX_ALL, S_ALPHA_MAX_ALL)
        _max_deviation(stats, ap, S_HT_APREV_MIN_ALL, S_HT_APREV_MAX_ALL, S_APREV_DEV_MAX_ALL, math.pi / 3)
        T = work[c0 + CW_TMAX + k]
        Tr = max(work[c0 + CW_RS_T + k], 0.0)
        if T > stats[S_TMAX]:
            stats[S_TMAX] = T
        if t > 0.0 and Tr < stats[S_TMIN_ALL]:
            stats[S_TMIN_ALL] = Tr
        if T > stats[S_TMAX_K + k]:
            stats[S_TMAX_K + k] = T
            stats[S_TMAX_T_K + k] = t
        if ext >= 0:
            i = ext + 2 * (EXT_T + k)
            if Tr < stats[i]:
                stats[i] = Tr
            if T > stats[i + 1]:
                stats[i + 1] = T
            _ext_put(stats, ext, EXT_ALPHA + k, a)
            _ext_put(stats, ext, EXT_APREV + k, ap)
        if modes[MODE_REEL_FREE + k] == 1:
            _observe_reel(k, t, y, modes, params, stats, program_segment(t, params))
        if after:
            _max_angle(stats, a, S_HT_ALPHA_MAX_AFTER, S_ALPHA_MAX_AFTER)
            _max_deviation(stats, ap, S_HT_APREV_MIN_AFTER, S_HT_APREV_MAX_AFTER, S_APREV_DEV_MAX_AFTER, math.pi / 3)
            _max_angle(stats, max(a, work[W_WRAP + k]), S_HT_WRAP_MAX_AFTER, S_WRAP_MAX_AFTER)
            if Tr < stats[S_TMIN_AFTER]:
                stats[S_TMIN_AFTER] = Tr
        j = (k + 1) % 3
        d = 0.0
        for c in range(3):
            dd = y[SAT_STRIDE * j + c] - y[SAT_STRIDE * k + c]
            d += dd * dd
        d = math.sqrt(d)
        if d < stats[S_DMIN]:
            stats[S_DMIN] = d
        wo = SAT_STRIDE * k + OFF_W
        wm = math.sqrt(y[wo] ** 2 + y[wo + 1] ** 2 + y[wo + 2] ** 2)
        if wm > stats[S_WMAX]:
            stats[S_WMAX] = wm


@njit(**KERNEL)
def chain_grid_channels(y_out, t_out, params, modes, work, ang, tension):
    """The chain's tensions (the largest segment tension) and angles (chain_angles, rad) on the output grid,
    for the rows of y_out whose entries are all finite; the active counts of a row are its leading slots
    whose position is not exactly 0 (an inactive slot's state stays 0: its derivative is 0).

    Parameters
    ----------
    y_out : float64[n, :]
        States on the output grid (geocentric rows, then the node slots).
    t_out : float64[n]
        The grid, s.
    params : float64[:]
        Parameter vector.
    modes : int64[:]
        Scratch of MODE_NODES + GC_N_MODES_TAIL entries (the active counts are written there).
    work : float64[GC_N_WORK]
        Scratch.
    ang : float64[n, 9]
        Output: the angles of alpha_angles, rad.
    tension : float64[n, 3]
        Output: the largest segment tension of each tether, N.
    """
    op = chain_param_offset(params)
    n = int(params[op + TP_N_SLOTS])
    for i in range(y_out.shape[0]):
        y = y_out[i]
        finite = True
        for j in range(y.size):
            if not math.isfinite(y[j]):
                finite = False
                break
        if not finite:
            continue
        for k in range(3):
            o = node_offset(k, n)
            a = 0
            while a < n and (y[o + NODE_STRIDE * a] != 0.0 or y[o + NODE_STRIDE * a + 1] != 0.0):
                a += 1
            modes[MODE_NODES + k] = a
        if chain_state(t_out[i], y, modes, params, work) != TN_OK:
            continue
        chain_angles(y, params, work, ang[i], True)
        for c in range(9):
            ang[i, c] = angle_of_half_tan(ang[i, c])
        for k in range(3):
            tension[i, k] = work[W_CHAIN + CW_TMAX + k]
