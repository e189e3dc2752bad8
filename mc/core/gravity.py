"""The reference circular orbit of the Encke form of (4.1): numba kernels."""

from __future__ import annotations

import math

from numba import njit

from .geo_layout import P_COSI, P_NORB, P_R0, P_SINI
from .jit import KERNEL


@njit(**KERNEL)
def reference_orbit(t, params, R, V):
    """Exact circular reference orbit R_ref(t), V_ref(t) (m, m/s); OXY is the equator (section 4)."""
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
