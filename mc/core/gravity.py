"""The reference circular orbit of the Encke form of (4.1): numba kernels."""

from __future__ import annotations

import math

from numba import njit

from .geo_layout import P_COSI, P_NORB, P_R0, P_SINI, SAT_STRIDE
from .jit import KERNEL


@njit(**KERNEL)
def reference_orbit(t, params, R, V):
    """Exact circular reference orbit R_ref(t), V_ref(t) (section 4; OXY is the equator).

    Parameters
    ----------
    t : float
        Time, s.
    params : float64[:]
        Parameter vector: P_R0 (m), P_NORB (1/s), P_COSI, P_SINI.
    R : float64[3]
        Output: R_ref(t), m.
    V : float64[3]
        Output: V_ref(t), m/s.
    """
    R0 = params[P_R0]
    n = params[P_NORB]
    c = math.cos(n * t)
    s = math.sin(n * t)
    ci = params[P_COSI]
    si = params[P_SINI]
    R[0] = R0 * c
    R[1] = R0 * s * ci
    R[2] = R0 * s * si
    V[0] = -R0 * n * s
    V[1] = R0 * n * c * ci
    V[2] = R0 * n * c * si


@njit(inline="always", **KERNEL)
def reference_position(t, params):
    """Position R_ref(t) of the exact circular reference orbit (section 4; OXY is the equator), m.

    Parameters
    ----------
    t : float
        Time, s.
    params : float64[:]
        Parameter vector: P_R0 (m), P_NORB (1/s), P_COSI, P_SINI (cos, sin of the inclination).

    Returns
    -------
    (float, float, float)
        R_ref(t) in OXYZ, m (the same values as reference_orbit's R).
    """
    R0 = params[P_R0]
    n = params[P_NORB]
    c = math.cos(n * t)
    s = math.sin(n * t)
    return R0 * c, R0 * s * params[P_COSI], R0 * s * params[P_SINI]


@njit(inline="always", **KERNEL)
def encke_gravity(k, y, rx, ry, rz, R0, k3):
    """Differential gravity G_k/m_k - g_ref of (4.1) on satellite k, m/s^2, in Battin's f(q) form: an exact
    rewrite of -mu R_k/R_k^3 + mu R_ref/R0^3 with R_k = R_ref + rho_k that keeps relative positions to
    ~1e-13 m (the direct difference loses them to ~1e-9 m; docs/MODEL.md "Numerical soundness").

    Parameters
    ----------
    k : int
        Satellite, 0..2.
    y : float64[N_STATE]
        State; rho_k = y[SAT_STRIDE k : +3], m, relative to the reference orbit.
    rx, ry, rz : float
        R_ref(t) (reference_position), m.
    R0 : float
        Radius of the reference orbit, m.
    k3 : float
        mu / R0^3, 1/s^2.
    """
    o = SAT_STRIDE * k
    px = y[o]
    py = y[o + 1]
    pz = y[o + 2]
    q = (px * (px + 2 * rx) + py * (py + 2 * ry) + pz * (pz + 2 * rz)) / (R0 * R0)
    opq = 1.0 + q
    sq = opq * math.sqrt(opq)  # (1+q)^(3/2) = (r/R0)^3
    fq = q * (3.0 + 3.0 * q + q * q) / (1.0 + sq)
    g = fq / sq
    return k3 * (-px + g * (rx + px)), k3 * (-py + g * (ry + py)), k3 * (-pz + g * (rz + pz))
