"""Tether geometry (4.3), stretch rate and tension (4.2) of the geocentric model: numba kernels.

Tether k joins the front attachment of satellite k (r_{k,k+1}, on body +x) to the back attachment of
satellite k+1 (r_{k+1,k}, 60 deg from body +x in the body x-y plane): Delta r_k of (4.3).
"""

from __future__ import annotations

import math

from numba import njit

from .geo_layout import (
    OFF_E,
    OFF_REEL,
    OFF_V,
    OFF_W,
    MODE_TAUT,
    P_ABACK,
    P_AFRONT,
    P_CD,
    P_CS,
    SAT_STRIDE,
    W_BACK,
    W_DR,
    W_FRONT,
    W_FORCE,
    W_LEN,
    W_TORQUE,
)
from .jit import KERNEL


@njit(**KERNEL)
def _mat_vec(y, e_off, a0, a1, a2, out, o):
    """out[o:o+3] = E a for the row-major DCM stored at y[e_off:e_off+9]."""
    out[o] = y[e_off] * a0 + y[e_off + 1] * a1 + y[e_off + 2] * a2
    out[o + 1] = y[e_off + 3] * a0 + y[e_off + 4] * a1 + y[e_off + 5] * a2
    out[o + 2] = y[e_off + 6] * a0 + y[e_off + 7] * a1 + y[e_off + 8] * a2


@njit(**KERNEL)
def tether_geometry(y, params, work):
    """Attachment points in inertial axes and the tether vectors Delta r_k of (4.3), for the three tethers.

    Writes into work: W_FRONT the front attachments r_{k,k+1} (inertial, relative to CM k), W_BACK the back
    attachments r_{k,k-1}, W_DR the tether vectors Delta r_k, all in m, and W_LEN their lengths |Delta r_k|, m.

    Parameters
    ----------
    y : float64[N_STATE]
        State: rho_k (m) and E_k (-).
    params : float64[:]
        Parameter vector: the attachments in body axes P_AFRONT, P_ABACK, m.
    work : float64[N_WORK]
        Output (the entries above).
    """
    for k in range(3):
        eo = SAT_STRIDE * k + OFF_E
        _mat_vec(
            y,
            eo,
            params[P_AFRONT + 3 * k],
            params[P_AFRONT + 3 * k + 1],
            params[P_AFRONT + 3 * k + 2],
            work,
            W_FRONT + 3 * k,
        )
        _mat_vec(
            y,
            eo,
            params[P_ABACK + 3 * k],
            params[P_ABACK + 3 * k + 1],
            params[P_ABACK + 3 * k + 2],
            work,
            W_BACK + 3 * k,
        )
    for k in range(3):
        _tether_vector(k, y, work)


@njit(**KERNEL)
def _tether_vector(k, y, work):
    """Delta r_k and |Delta r_k| from the attachments already in work."""
    j = (k + 1) % 3
    ok = SAT_STRIDE * k
    oj = SAT_STRIDE * j
    s = 0.0
    for c in range(3):
        d = (y[oj + c] + work[W_BACK + 3 * j + c]) - (y[ok + c] + work[W_FRONT + 3 * k + c])
        work[W_DR + 3 * k + c] = d
        s += d * d
    work[W_LEN + k] = math.sqrt(s)


@njit(**KERNEL)
def tether_geometry_one(k, y, params, work):
    """tether_geometry for tether k alone: front attachment of k, back attachment of k+1, Delta r_k, |Delta r_k|;
    the other tethers' entries in work are left as they were.

    Parameters
    ----------
    k : int
        Tether, 0..2.
    y : float64[N_STATE]
        State.
    params : float64[:]
        Parameter vector.
    work : float64[N_WORK]
        Output: the entries of tether k (W_FRONT, W_BACK, W_DR, W_LEN), m.
    """
    j = (k + 1) % 3
    _mat_vec(
        y,
        SAT_STRIDE * k + OFF_E,
        params[P_AFRONT + 3 * k],
        params[P_AFRONT + 3 * k + 1],
        params[P_AFRONT + 3 * k + 2],
        work,
        W_FRONT + 3 * k,
    )
    _mat_vec(
        y,
        SAT_STRIDE * j + OFF_E,
        params[P_ABACK + 3 * j],
        params[P_ABACK + 3 * j + 1],
        params[P_ABACK + 3 * j + 2],
        work,
        W_BACK + 3 * j,
    )
    _tether_vector(k, y, work)


@njit(**KERNEL)
def stretch_rate(k, y, work):
    """Rate of the tether length d|Delta r_k|/dt, m/s: Delta r_k . (v_back - v_front) / |Delta r_k| with the
    attachment-point velocities v_k + (E_k w_k) x r_{k,k+1} and v_{k+1} + (E_{k+1} w_{k+1}) x r_{k+1,k}
    ((4.3) differentiated; the reference orbit's velocity cancels in the difference).

    The peak rates (peaks._damped_tension_rate) reach the same rate by another route, Delta r_k' from
    f = dy/dt (dE/dt a = E (w x a)); both stay: (E w) x (E a) and E (w x a) round differently, so one shared
    kernel would move the last bits of the tension (4.2) or of the located peaks.

    Parameters
    ----------
    k : int
        Tether, 0..2.
    y : float64[N_STATE]
        State: v_k (m/s), E_k (-), w_k (1/s).
    work : float64[N_WORK]
        Holds tether_geometry(y).
    """
    j = (k + 1) % 3
    ok = SAT_STRIDE * k
    oj = SAT_STRIDE * j
    ek = ok + OFF_E
    ej = oj + OFF_E
    wk0 = y[ek] * y[ok + OFF_W] + y[ek + 1] * y[ok + OFF_W + 1] + y[ek + 2] * y[ok + OFF_W + 2]
    wk1 = y[ek + 3] * y[ok + OFF_W] + y[ek + 4] * y[ok + OFF_W + 1] + y[ek + 5] * y[ok + OFF_W + 2]
    wk2 = y[ek + 6] * y[ok + OFF_W] + y[ek + 7] * y[ok + OFF_W + 1] + y[ek + 8] * y[ok + OFF_W + 2]
    wj0 = y[ej] * y[oj + OFF_W] + y[ej + 1] * y[oj + OFF_W + 1] + y[ej + 2] * y[oj + OFF_W + 2]
    wj1 = y[ej + 3] * y[oj + OFF_W] + y[ej + 4] * y[oj + OFF_W + 1] + y[ej + 5] * y[oj + OFF_W + 2]
    wj2 = y[ej + 6] * y[oj + OFF_W] + y[ej + 7] * y[oj + OFF_W + 1] + y[ej + 8] * y[oj + OFF_W + 2]
    fx = work[W_FRONT + 3 * k]
    fy = work[W_FRONT + 3 * k + 1]
    fz = work[W_FRONT + 3 * k + 2]
    bx = work[W_BACK + 3 * j]
    by = work[W_BACK + 3 * j + 1]
    bz = work[W_BACK + 3 * j + 2]
    dvx = (y[oj + OFF_V] + wj1 * bz - wj2 * by) - (y[ok + OFF_V] + wk1 * fz - wk2 * fy)
    dvy = (y[oj + OFF_V + 1] + wj2 * bx - wj0 * bz) - (y[ok + OFF_V + 1] + wk2 * fx - wk0 * fz)
    dvz = (y[oj + OFF_V + 2] + wj0 * by - wj1 * bx) - (y[ok + OFF_V + 2] + wk0 * fy - wk1 * fx)
    return (work[W_DR + 3 * k] * dvx + work[W_DR + 3 * k + 1] * dvy + work[W_DR + 3 * k + 2] * dvz) / work[W_LEN + k]


@njit(**KERNEL)
def tension_taut(k, y, params, work):
    """Tension of taut tether k, N: (4.2) T = C_s eps with the strain eps = (|Delta r_k| - L_k) / L_k.

    With params[P_CD] = c_d > 0 the Kelvin-Voigt material damping c_d eps' is added (docs/MODEL.md D16), where
    eps' = (|Delta r_k|' L_k - |Delta r_k| L_k') / L_k^2, clipped at 0 (a tether cannot push).  c_d = 0 (the
    paper) is exactly the elastic (4.2), which may be slightly negative inside the hysteresis band.

    Parameters
    ----------
    k : int
        Tether, 0..2.
    y : float64[N_STATE]
        State: L_k (m), L_k' (m/s), and for the damping the velocities and body rates.
    params : float64[:]
        Parameter vector: P_CS = C_s (N), P_CD = c_d (N s).
    work : float64[N_WORK]
        Holds tether_geometry(y).
    """
    o = OFF_REEL + 2 * k
    L = y[o]
    s = work[W_LEN + k]
    T = params[P_CS] * (s - L) / L
    cd = params[P_CD]
    if cd != 0.0:
        T += cd * (stretch_rate(k, y, work) * L - s * y[o + 1]) / (L * L)
        if T < 0.0:
            T = 0.0
    return T


@njit(**KERNEL)
def tension(k, y, modes, params, work):
    """Tension T_k in the mode held for the step, N: tension_taut while taut (slightly negative inside the
    hysteresis band without damping), exactly 0 while slack.

    Parameters
    ----------
    k : int
        Tether, 0..2.
    y : float64[N_STATE]
        State.
    modes : int64[N_MODES]
        Modes; MODE_TAUT + k is 1 while tether k is taut.
    params : float64[:]
        Parameter vector.
    work : float64[N_WORK]
        Holds tether_geometry(y).
    """
    if modes[MODE_TAUT + k] == 0:
        return 0.0
    return tension_taut(k, y, params, work)


@njit(inline="always", **KERNEL)
def clear_loads(work):
    """Zero the tether forces work[W_FORCE:] and torques work[W_TORQUE:] (9 values each) before tether_load.

    Parameters
    ----------
    work : float64[N_WORK]
        Scratch.
    """
    for i in range(W_FORCE, W_TORQUE + 9):
        work[i] = 0.0


@njit(inline="always", **KERNEL)
def tether_load(k, T, work):
    """Add the load of tether k to the forces (4.1) and torques (4.7) in work: the force T_k = T Delta r_k /
    |Delta r_k| of (4.2) acts on satellite k at its front attachment r_{k,k+1} and T'_k = -T_k on satellite
    k+1 at its back attachment r_{k+1,k}; the torques are r x T about each centre of mass.

    Parameters
    ----------
    k : int
        Tether, 0..2 (from satellite k to satellite k+1 mod 3).
    T : float
        Tension T_k, N (tension).
    work : float64[N_WORK]
        Holds tether_geometry(y) (W_FRONT, W_BACK, W_DR, W_LEN, m); the forces (N, inertial) are added to
        work[W_FORCE + 3 k : +3], the torques (N m, inertial) to work[W_TORQUE + 3 k : +3] (and of k+1).
    """
    j = (k + 1) % 3
    inv = T / work[W_LEN + k]
    fx = work[W_DR + 3 * k] * inv
    fy = work[W_DR + 3 * k + 1] * inv
    fz = work[W_DR + 3 * k + 2] * inv
    # on k: +T e_k at r_{k,k+1}; on j: -T e_k at r_{j,k}   (4.1), (4.7)
    work[W_FORCE + 3 * k] += fx
    work[W_FORCE + 1 + 3 * k] += fy
    work[W_FORCE + 2 + 3 * k] += fz
    work[W_FORCE + 3 * j] -= fx
    work[W_FORCE + 1 + 3 * j] -= fy
    work[W_FORCE + 2 + 3 * j] -= fz
    ax = work[W_FRONT + 3 * k]
    ay = work[W_FRONT + 3 * k + 1]
    az = work[W_FRONT + 3 * k + 2]
    work[W_TORQUE + 3 * k] += ay * fz - az * fy
    work[W_TORQUE + 1 + 3 * k] += az * fx - ax * fz
    work[W_TORQUE + 2 + 3 * k] += ax * fy - ay * fx
    bx = work[W_BACK + 3 * j]
    by = work[W_BACK + 3 * j + 1]
    bz = work[W_BACK + 3 * j + 2]
    work[W_TORQUE + 3 * j] -= by * fz - bz * fy
    work[W_TORQUE + 1 + 3 * j] -= bz * fx - bx * fz
    work[W_TORQUE + 2 + 3 * j] -= bx * fy - by * fx
