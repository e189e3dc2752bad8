"""Peak quantities of the geocentric model and their rates, for locating interior maxima on the dense
output (rk/peaks.py: _refine_peaks): tensions (4.2), the angles of (4.10) as cosines, the body rates."""

from __future__ import annotations

import numpy as np
from numba import njit

from .geo_layout import (
    MODE_TAUT,
    OFF_E,
    OFF_REEL,
    OFF_V,
    OFF_W,
    PK_ALPHA,
    PK_APREV_MAX,
    PK_APREV_MIN,
    PK_T,
    PK_W,
    PK_WRAP,
    P_ABACK,
    P_AFRONT,
    P_CD,
    P_CS,
    P_TSETTLE,
    SAT_STRIDE,
    S_HT_ALPHA_MAX_AFTER,
    S_HT_ALPHA_MAX_ALL,
    S_HT_APREV_MAX_AFTER,
    S_HT_APREV_MAX_ALL,
    S_HT_APREV_MIN_AFTER,
    S_HT_APREV_MIN_ALL,
    S_HT_WRAP_MAX_AFTER,
    S_TMAX_K,
    S_WMAX,
    W_DDR,
    W_DR,
    W_ILEN,
    W_LEN,
)
from .half_angles import _mcos_of_half_tan
from .jit import KERNEL
from .reuse import REUSE_NONE, REUSE_PEAKS, REUSE_WORK
from .tethers import tether_geometry


@njit(inline="always", **KERNEL)
def _cos_rate(a, inv_a, a_da, da, b, db):
    """(cos theta, d cos theta / dt) of the angle theta between a vector a and a unit vector b.

    Parameters
    ----------
    a : (float, float, float)
        The vector a (a tether vector Delta r_k or -Delta r_{k-1}), m.
    inv_a : float
        1 / |a|, 1/m.
    a_da : float
        a . da/dt, m^2/s.
    da : (float, float, float)
        da/dt, m/s.
    b : (float, float, float)
        The unit vector b: a DCM column or a fixed combination of two, unit to the DCM's orthonormality
        (1e-13), -.
    db : (float, float, float)
        db/dt, 1/s.
    """
    ax, ay, az = a
    dax, day, daz = da
    bx, by, bz = b
    dbx, dby, dbz = db
    c = (ax * bx + ay * by + az * bz) * inv_a
    dc = (dax * bx + day * by + daz * bz + ax * dbx + ay * dby + az * dbz) * inv_a - c * a_da * inv_a * inv_a
    return c, dc


@njit(**KERNEL)
def _ddot_attachment(y, f, eo, wo, a0, a1, a2):
    """d^2/dt^2 of E a (a fixed in body axes): dE/dt (w x a) + E (dw/dt x a), dE/dt = E [w]x, from y and
    f = dy/dt."""
    w0 = y[wo]
    w1 = y[wo + 1]
    w2 = y[wo + 2]
    c0 = w1 * a2 - w2 * a1
    c1 = w2 * a0 - w0 * a2
    c2 = w0 * a1 - w1 * a0
    d0 = f[wo + 1] * a2 - f[wo + 2] * a1
    d1 = f[wo + 2] * a0 - f[wo] * a2
    d2 = f[wo] * a1 - f[wo + 1] * a0
    r0 = f[eo] * c0 + f[eo + 1] * c1 + f[eo + 2] * c2 + y[eo] * d0 + y[eo + 1] * d1 + y[eo + 2] * d2
    r1 = f[eo + 3] * c0 + f[eo + 4] * c1 + f[eo + 5] * c2 + y[eo + 3] * d0 + y[eo + 4] * d1 + y[eo + 5] * d2
    r2 = f[eo + 6] * c0 + f[eo + 7] * c1 + f[eo + 8] * c2 + y[eo + 6] * d0 + y[eo + 7] * d1 + y[eo + 8] * d2
    return r0, r1, r2


@njit(**KERNEL)
def _damped_tension_rate(k, y, f, params, work, s_k, ln, L, iL):
    """(T_k, dT_k/dt) of the Kelvin-Voigt tension T = C_s eps + c_d eps' (tension_taut, D16), eps = |Delta r_k| / L - 1.

    eps'' comes from |Delta r_k|'' = (|Delta r_k'|^2 + Delta r_k . Delta r_k'' - |Delta r_k|'^2) / |Delta r_k|
    (Delta r_k'' from the accelerations and dw/dt in f) and L'' = f of L'; (0, 0) where the tension is clipped
    at 0.  The rate |Delta r_k|' = s_k / |Delta r_k| is the one tethers.stretch_rate computes by another route
    (Delta r_k' from f here, (E w) x (E a) there); the two round differently, so they are not one kernel (one
    shared kernel would move the last bits of the trajectory or of the located peaks).

    Parameters
    ----------
    k : int
        Tether, 0..2.
    y : float64[N_STATE]
        State.
    f : float64[N_STATE]
        dy/dt at (t, y) in the modes of the step.
    params : float64[:]
        Parameter vector: P_CS (N), P_CD (N s), the attachments (m).
    work : float64[N_WORK]
        Holds tether_geometry(y) and Delta r_k' in W_DDR (m/s).
    s_k : float
        Delta r_k . Delta r_k', m^2/s.
    ln : float
        |Delta r_k|, m.
    L : float
        L_k, m.
    iL : float
        1 / L_k, 1/m.
    """
    j = (k + 1) % 3
    ok = SAT_STRIDE * k
    oj = SAT_STRIDE * j
    o = OFF_REEL + 2 * k
    fb0, fb1, fb2 = _ddot_attachment(
        y,
        f,
        ok + OFF_E,
        ok + OFF_W,
        params[P_AFRONT + 3 * k],
        params[P_AFRONT + 3 * k + 1],
        params[P_AFRONT + 3 * k + 2],
    )
    bb0, bb1, bb2 = _ddot_attachment(
        y, f, oj + OFF_E, oj + OFF_W, params[P_ABACK + 3 * j], params[P_ABACK + 3 * j + 1], params[P_ABACK + 3 * j + 2]
    )
    dd0 = (f[oj + OFF_V] + bb0) - (f[ok + OFF_V] + fb0)
    dd1 = (f[oj + OFF_V + 1] + bb1) - (f[ok + OFF_V + 1] + fb1)
    dd2 = (f[oj + OFF_V + 2] + bb2) - (f[ok + OFF_V + 2] + fb2)
    v0 = work[W_DDR + 3 * k]
    v1 = work[W_DDR + 3 * k + 1]
    v2 = work[W_DDR + 3 * k + 2]
    sd = s_k / ln
    sdd = (
        v0 * v0
        + v1 * v1
        + v2 * v2
        + work[W_DR + 3 * k] * dd0
        + work[W_DR + 3 * k + 1] * dd1
        + work[W_DR + 3 * k + 2] * dd2
        - sd * sd
    ) / ln
    Ld = f[o]
    Ldd = f[o + 1]
    ed = (sd * L - ln * Ld) * iL * iL
    edd = (sdd * L - ln * Ldd) * iL * iL - 2.0 * Ld * ed * iL
    T = params[P_CS] * (ln - L) * iL + params[P_CD] * ed
    if T < 0.0:
        return 0.0, 0.0
    return T, params[P_CS] * ed + params[P_CD] * edd


@njit(inline="always", **KERNEL)
def _tether_vector_rates(y, f, params, work):
    """d(Delta r_k)/dt into work[W_DDR] (m/s) and 1 / |Delta r_k| into work[W_ILEN] (1/m), k = 0..2.

    The tether vectors (4.3) are linear in (rho, E), so their rates are the same expression on f (velocities,
    dE/dt).

    Parameters
    ----------
    y : float64[N_STATE]
        State.
    f : float64[N_STATE]
        dy/dt at y.
    params : float64[:]
        Parameter vector: the attachments P_AFRONT, P_ABACK in body axes, m.
    work : float64[N_WORK]
        Holds tether_geometry(y); W_DDR and W_ILEN are written.
    """
    for k in range(3):
        j = (k + 1) % 3
        ek = SAT_STRIDE * k + OFF_E
        ej = SAT_STRIDE * j + OFF_E
        fa0 = params[P_AFRONT + 3 * k]
        fa1 = params[P_AFRONT + 3 * k + 1]
        fa2 = params[P_AFRONT + 3 * k + 2]
        ba0 = params[P_ABACK + 3 * j]
        ba1 = params[P_ABACK + 3 * j + 1]
        ba2 = params[P_ABACK + 3 * j + 2]
        for c in range(3):
            dback = f[ej + 3 * c] * ba0 + f[ej + 3 * c + 1] * ba1 + f[ej + 3 * c + 2] * ba2
            dfront = f[ek + 3 * c] * fa0 + f[ek + 3 * c + 1] * fa1 + f[ek + 3 * c + 2] * fa2
            work[W_DDR + 3 * k + c] = (f[SAT_STRIDE * j + c] + dback) - (f[SAT_STRIDE * k + c] + dfront)
        work[W_ILEN + k] = 1.0 / work[W_LEN + k]


@njit(inline="always", **KERNEL)
def _angle_peak_rates(k, y, f, work, q, dq, wrap):
    """The angle peak quantities of satellite k (PK_ALPHA, PK_APREV_MAX, PK_APREV_MIN, PK_WRAP: cosines of the
    angles of (4.10)) and their rates, into q and dq.

    Parameters
    ----------
    k : int
        Satellite, 0..2.
    y : float64[N_STATE]
        State: E_k.
    f : float64[N_STATE]
        dy/dt at y: dE_k/dt.
    work : float64[N_WORK]
        Holds tether_geometry(y) and _tether_vector_rates (W_DDR, W_ILEN).
    q : float64[N_PEAKS]
        Output: the quantities, -.
    dq : float64[N_PEAKS]
        Output: their rates, 1/s.
    wrap : bool
        t >= t_settle: the wrap angle (PK_WRAP) is computed, else 0.
    """
    eo = SAT_STRIDE * k + OFF_E
    bx = y[eo]
    by = y[eo + 3]
    bz = y[eo + 6]
    dbx = f[eo]
    dby = f[eo + 3]
    dbz = f[eo + 6]
    dx = work[W_DR + 3 * k]
    dy = work[W_DR + 3 * k + 1]
    dz = work[W_DR + 3 * k + 2]
    ddx = work[W_DDR + 3 * k]
    ddy = work[W_DDR + 3 * k + 1]
    ddz = work[W_DDR + 3 * k + 2]
    b = (bx, by, bz)
    db = (dbx, dby, dbz)
    c, dc = _cos_rate((dx, dy, dz), work[W_ILEN + k], dx * ddx + dy * ddy + dz * ddz, (ddx, ddy, ddz), b, db)
    q[PK_ALPHA + k] = -c
    dq[PK_ALPHA + k] = -dc
    p = (k + 2) % 3
    ax = -work[W_DR + 3 * p]
    ay = -work[W_DR + 3 * p + 1]
    az = -work[W_DR + 3 * p + 2]
    dax = -work[W_DDR + 3 * p]
    day = -work[W_DDR + 3 * p + 1]
    daz = -work[W_DDR + 3 * p + 2]
    inv_p = work[W_ILEN + p]
    a_da = ax * dax + ay * day + az * daz
    a = (ax, ay, az)
    da = (dax, day, daz)
    c, dc = _cos_rate(a, inv_p, a_da, da, b, db)
    q[PK_APREV_MAX + k] = -c
    dq[PK_APREV_MAX + k] = -dc
    q[PK_APREV_MIN + k] = c
    dq[PK_APREV_MIN + k] = dc
    if wrap:
        cn = 0.5  # outward normal at the back attachment: body (cos 60, sin 60, 0)
        sn = 0.8660254037844386
        nb = (bx * cn + y[eo + 1] * sn, by * cn + y[eo + 4] * sn, bz * cn + y[eo + 7] * sn)
        dnb = (dbx * cn + f[eo + 1] * sn, dby * cn + f[eo + 4] * sn, dbz * cn + f[eo + 7] * sn)
        c, dc = _cos_rate(a, inv_p, a_da, da, nb, dnb)
        q[PK_WRAP + k] = -c
        dq[PK_WRAP + k] = -dc
    else:
        q[PK_WRAP + k] = 0.0
        dq[PK_WRAP + k] = 0.0


@njit(**KERNEL)
def geo_peak_rates(t, y, f, modes, params, work, q, dq, reuse=REUSE_NONE):
    """The N_PEAKS quantities of the PK_* layout at (t, y) and their time derivatives along f = dy/dt, in the
    modes held for the step: q[i], dq[i].

    The tether vectors' rates come from _tether_vector_rates, the angles' from _angle_peak_rates; the wrap
    angles only after t_settle (0 before).

    Parameters
    ----------
    t : float
        Time, s.
    y : float64[N_STATE]
        State.
    f : float64[N_STATE]
        dy/dt at (t, y).
    modes : int64[N_MODES]
        Modes held for the step.
    params : float64[:]
        Parameter vector.
    work : float64[N_WORK]
        Scratch: W_DDR (m/s) and W_ILEN (1/m) are written.
    q : float64[N_PEAKS]
        Output: the peak quantities (PK_*: N, -, 1/s^2).
    dq : float64[N_PEAKS]
        Output: their rates, per s.
    reuse : int
        Sum of mc/core/reuse.py's flags: REUSE_WORK, work already holds tether_geometry(y); REUSE_PEAKS, only
        the tensions and the body rates are recomputed (q, dq hold the others' values at this state before
        the handlers).
    """
    if not (reuse & REUSE_WORK):
        tether_geometry(y, params, work)
    _tether_vector_rates(y, f, params, work)
    cs = params[P_CS]
    cd = params[P_CD]
    wrap = t >= params[P_TSETTLE]
    for k in range(3):
        o = OFF_REEL + 2 * k
        ln = work[W_LEN + k]
        if modes[MODE_TAUT + k] == 1:
            s_k = (
                work[W_DR + 3 * k] * work[W_DDR + 3 * k]
                + work[W_DR + 3 * k + 1] * work[W_DDR + 3 * k + 1]
                + work[W_DR + 3 * k + 2] * work[W_DDR + 3 * k + 2]
            )
            L = y[o]
            iL = 1.0 / L
            if cd == 0.0:
                q[PK_T + k] = cs * (ln - L) * iL
                dq[PK_T + k] = cs * (s_k * work[W_ILEN + k] - ln * f[o] * iL) * iL
            else:
                q[PK_T + k], dq[PK_T + k] = _damped_tension_rate(k, y, f, params, work, s_k, ln, L, iL)
        else:
            q[PK_T + k] = 0.0
            dq[PK_T + k] = 0.0
        wo = SAT_STRIDE * k + OFF_W
        q[PK_W + k] = 0.5 * (y[wo] * y[wo] + y[wo + 1] * y[wo + 1] + y[wo + 2] * y[wo + 2])
        dq[PK_W + k] = y[wo] * f[wo] + y[wo + 1] * f[wo + 1] + y[wo + 2] * f[wo + 2]
    if reuse & REUSE_PEAKS:
        return
    for k in range(3):
        _angle_peak_rates(k, y, f, work, q, dq, wrap)


@njit(**KERNEL)
def geo_peak_threshold(i, t, params, stats):
    """The value of peak quantity i (PK_*, in its q units) that an interior maximum must exceed to move a
    statistic at time t: the current statistic (after t_settle the "after" one, which is <= the whole run's),
    or +inf where none can move (the wrap angle before t_settle).

    Parameters
    ----------
    i : int
        Peak quantity, 0..N_PEAKS-1.
    t : float
        Time, s.
    params : float64[:]
        Parameter vector (P_TSETTLE, s).
    stats : float64[:]
        Running statistics.
    """
    k = i % 3
    after = t >= params[P_TSETTLE]
    if i < PK_ALPHA:
        return stats[S_TMAX_K + k]
    if i < PK_APREV_MAX:
        return _mcos_of_half_tan(stats[S_HT_ALPHA_MAX_AFTER] if after else stats[S_HT_ALPHA_MAX_ALL])
    if i < PK_APREV_MIN:
        return _mcos_of_half_tan(stats[S_HT_APREV_MAX_AFTER] if after else stats[S_HT_APREV_MAX_ALL])
    if i < PK_WRAP:
        u = stats[S_HT_APREV_MIN_AFTER] if after else stats[S_HT_APREV_MIN_ALL]
        if u == np.inf:
            return -np.inf
        return -_mcos_of_half_tan(u)
    if i < PK_W:
        if not after:
            return np.inf
        return _mcos_of_half_tan(stats[S_HT_WRAP_MAX_AFTER])
    return 0.5 * stats[S_WMAX] * stats[S_WMAX]
