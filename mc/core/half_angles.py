"""The angles of (4.10) as half-angle tangents u = tan(theta/2): numba kernels.

The observer compares angles by their u (no atan2 per step: u increases strictly with theta in [0, pi]) and
converts u to rad only where an extreme moves.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .geo_layout import OFF_E, SAT_STRIDE, W_DR, W_LEN
from .jit import KERNEL


HALF_TAN_PI = 1e300
"""The half-angle tangent that stands for theta = pi (2 atan(1e300) is pi in double precision): _half_tan's
value for exactly opposite vectors; finite, so that the +-inf of init_stats keep meaning "not observed"."""


@njit(inline="always", **KERNEL)
def _half_tan(ax, ay, az, bx, by, bz):
    """u = tan(theta/2) of the angle theta in [0, pi] between two vectors, in Kahan's form
    u = | |b| a - |a| b | / | |b| a + |a| b | (W. Kahan, "How futile are mindless assessments of roundoff in
    floating-point computation?", 2006, sec. 12): three square roots and a division, no atan2, and
    2 atan(u) accurate to a few ulps over all of [0, pi], as atan2(|a x b|, a . b) is.  (The shorter
    |a x b| / (|a| |b| + a . b) loses ~2 u / (pi - theta) rad near pi, its denominator cancelling to
    second order; tests/core/test_geocentric.py.)  u increases with theta, so angles are compared by their u;
    theta = angle_of_half_tan(u).  Exactly opposite vectors give HALF_TAN_PI, a zero vector 0 (as
    atan2(0, 0)), a NaN component NaN."""
    return _half_tan_normed(
        ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az), bx, by, bz, math.sqrt(bx * bx + by * by + bz * bz)
    )


@njit(inline="always", **KERNEL)
def _half_tan_normed(ax, ay, az, na, bx, by, bz, nb):
    """_half_tan with the lengths na = |a|, nb = |b| given (alpha_half_tans: the tether lengths are in
    work already, each body axis serves two angles)."""
    dx = nb * ax - na * bx
    dy = nb * ay - na * by
    dz = nb * az - na * bz
    sx = nb * ax + na * bx
    sy = nb * ay + na * by
    sz = nb * az + na * bz
    dd = dx * dx + dy * dy + dz * dz
    u = math.sqrt(dd / (sx * sx + sy * sy + sz * sz))
    if u < HALF_TAN_PI:
        return u
    if dd > 0.0:
        return HALF_TAN_PI  # |sum| = 0: opposite
    if dd == 0.0:
        return 0.0  # 0 / 0: a zero vector
    return u


@njit(**KERNEL)
def angle_of_half_tan(u):
    """theta = 2 atan(u) in [0, pi] (rad) from u = tan(theta/2) (_half_tan); works on NumPy arrays through
    .py_func (ext_extremes).

    Parameters
    ----------
    u : float or float64 array
        Half-angle tangent tan(theta/2), -.
    """
    return 2.0 * np.arctan(u)


@njit(inline="always", **KERNEL)
def alpha_half_tans(y, params, work, out, wrap=True):
    """The angles of (4.10) as half-angle tangents tan(theta/2) (_half_tan), into out.

    out[k] of alpha_k (between Delta r_k and e_xk), out[3+k] of alpha_k^(k-1) (between Delta r'_{k-1} =
    -Delta r_{k-1} and e_xk), out[6+k] of the angle between Delta r'_{k-1} and the outward normal of the sphere
    at the back attachment of k (only with wrap).  |Delta r_k| is taken from work's W_LEN, the same square root
    of the same sum that _half_tan would take.

    Parameters
    ----------
    y : float64[N_STATE]
        State: E_k (-).
    params : float64[:]
        Parameter vector (unused).
    work : float64[N_WORK]
        Holds tether_geometry(y).
    out : float64[9]
        Output: the half-angle tangents, -.
    wrap : bool
        Also the angles to the outward normal (out[6:9]).
    """
    for k in range(3):
        eo = SAT_STRIDE * k + OFF_E
        ex0 = y[eo]
        ex1 = y[eo + 3]
        ex2 = y[eo + 6]
        ne = math.sqrt(ex0 * ex0 + ex1 * ex1 + ex2 * ex2)
        out[k] = _half_tan_normed(
            work[W_DR + 3 * k], work[W_DR + 3 * k + 1], work[W_DR + 3 * k + 2], work[W_LEN + k], ex0, ex1, ex2, ne
        )
        p = (k + 2) % 3
        bx = -work[W_DR + 3 * p]
        by = -work[W_DR + 3 * p + 1]
        bz = -work[W_DR + 3 * p + 2]
        lp = work[W_LEN + p]
        out[3 + k] = _half_tan_normed(bx, by, bz, lp, ex0, ex1, ex2, ne)
        if not wrap:
            continue
        # outward normal at the back attachment: body (cos 60, sin 60, 0)
        c = 0.5
        s = 0.8660254037844386
        n0 = y[eo] * c + y[eo + 1] * s
        n1 = y[eo + 3] * c + y[eo + 4] * s
        n2 = y[eo + 6] * c + y[eo + 7] * s
        out[6 + k] = _half_tan_normed(bx, by, bz, lp, n0, n1, n2, math.sqrt(n0 * n0 + n1 * n1 + n2 * n2))


@njit(inline="always", **KERNEL)
def alpha_angles(y, params, work, out, wrap=True):
    """The angles of alpha_half_tans in rad (4.10): out[k] = alpha_k, out[3+k] = alpha_k^(k-1), out[6+k] (only
    with wrap) the angle to the outward normal at the back attachment.

    Parameters
    ----------
    y : float64[N_STATE]
        State.
    params : float64[:]
        Parameter vector (unused).
    work : float64[N_WORK]
        Holds tether_geometry(y).
    out : float64[9]
        Output: the angles, rad.
    wrap : bool
        Also the angles to the outward normal (out[6:9]).
    """
    alpha_half_tans(y, params, work, out, wrap)
    for i in range(9 if wrap else 6):
        out[i] = angle_of_half_tan(out[i])


@njit(inline="always", **KERNEL)
def _mcos_of_half_tan(u):
    """-cos theta from u = tan(theta/2) (the S_HT_* entries): (u^2 - 1) / (u^2 + 1); 1 for HALF_TAN_PI."""
    if u >= 1e150:
        return 1.0
    u2 = u * u
    return (u2 - 1.0) / (u2 + 1.0)
