"""Rigid-body attitude of the three satellites: orthonormality of the direction-cosine matrices (section 4, [19])."""

from __future__ import annotations

from numba import njit

from .geo_layout import OFF_E, OFF_W, P_J, SAT_STRIDE, W_TORQUE
from .jit import KERNEL


@njit(**KERNEL)
def _gram(y, off):
    """The six distinct entries (00, 11, 22, 01, 02, 12) of S = E^T E for the DCM E at y[off:off+9]."""
    s00 = y[off] ** 2 + y[off + 3] ** 2 + y[off + 6] ** 2
    s11 = y[off + 1] ** 2 + y[off + 4] ** 2 + y[off + 7] ** 2
    s22 = y[off + 2] ** 2 + y[off + 5] ** 2 + y[off + 8] ** 2
    s01 = y[off] * y[off + 1] + y[off + 3] * y[off + 4] + y[off + 6] * y[off + 7]
    s02 = y[off] * y[off + 2] + y[off + 3] * y[off + 5] + y[off + 6] * y[off + 8]
    s12 = y[off + 1] * y[off + 2] + y[off + 4] * y[off + 5] + y[off + 7] * y[off + 8]
    return s00, s11, s22, s01, s02, s12


@njit(**KERNEL)
def orthonormalize(y, off):
    """Optimal (nearest orthonormal, Frobenius norm) correction of a DCM [19]: E <- E (E^T E)^(-1/2).

    Evaluated by the Newton-Schulz / Bjorck iteration E <- E (3 I - E^T E)/2, which converges quadratically to
    the polar factor; two sweeps take an error of 1e-8 to round-off.  Unlike Gram-Schmidt it treats the three
    axes alike.

    Parameters
    ----------
    y : float64[:]
        Array holding the row-major DCM at y[off : off + 9], corrected in place.
    off : int
        Offset of the DCM in y (SAT_STRIDE k + OFF_E).
    """
    for _ in range(2):
        s00, s11, s22, s01, s02, s12 = _gram(y, off)  # S = E^T E
        # X = (3 I - S)/2
        x00 = 0.5 * (3.0 - s00)
        x11 = 0.5 * (3.0 - s11)
        x22 = 0.5 * (3.0 - s22)
        x01 = -0.5 * s01
        x02 = -0.5 * s02
        x12 = -0.5 * s12
        for r in range(3):
            a0 = y[off + 3 * r]
            a1 = y[off + 3 * r + 1]
            a2 = y[off + 3 * r + 2]
            y[off + 3 * r] = a0 * x00 + a1 * x01 + a2 * x02
            y[off + 3 * r + 1] = a0 * x01 + a1 * x11 + a2 * x12
            y[off + 3 * r + 2] = a0 * x02 + a1 * x12 + a2 * x22


@njit(**KERNEL)
def dcm_drift(y, off):
    """Distance of a DCM from orthonormality, max |E^T E - I| (entrywise).

    Parameters
    ----------
    y : float64[:]
        Array holding the row-major DCM at y[off : off + 9].
    off : int
        Offset of the DCM in y.
    """
    s00, s11, s22, s01, s02, s12 = _gram(y, off)
    return max(abs(s00 - 1.0), abs(s11 - 1.0), abs(s22 - 1.0), abs(s01), abs(s02), abs(s12))


DCM_DRIFT_MAX = 1e-13
"""A DCM is re-orthonormalised once max|E^T E - I| exceeds this (~450 ulp): far below the DCM atol
(1e-9) and the 1e-12 of the orthonormality test, so the projection stays an O(round-off) correction,
and most steps skip it (their geometry, computed in the FSAL stage, then serves events/observe)."""


@njit(**KERNEL)
def geo_post_step(y, params):
    """Orthonormality correction of the three DCMs after an accepted step (section 4, [19]), each only when its
    drift exceeds DCM_DRIFT_MAX.

    Parameters
    ----------
    y : float64[N_STATE]
        Accepted state, corrected in place.
    params : float64[:]
        Parameter vector (unused).

    Returns
    -------
    bool
        True when y was changed.
    """
    changed = False
    for k in range(3):
        off = SAT_STRIDE * k + OFF_E
        if dcm_drift(y, off) > DCM_DRIFT_MAX:
            orthonormalize(y, off)
            changed = True
    return changed


@njit(inline="always", **KERNEL)
def euler_rates(k, y, params, work, dydt):
    """Euler's equations (4.6) of satellite k in its principal axes, dw/dt = J^-1 (M_b - w x J w), with the
    tether torque (4.7) taken to body axes, M_b = E_k^T M_in.  Into dydt[SAT_STRIDE k + OFF_W : +3].

    Parameters
    ----------
    k : int
        Satellite, 0..2.
    y : float64[N_STATE]
        State: E_k (-) and the body rate w_k (1/s).
    params : float64[:]
        Parameter vector: principal moments of inertia P_J + 3 k (Jx, Jy, Jz), kg m^2.
    work : float64[N_WORK]
        work[W_TORQUE + 3 k : +3]: the tether torque on satellite k, inertial, N m (tether_load).
    dydt : float64[N_STATE]
        Output: dw_k/dt, 1/s^2.
    """
    o = SAT_STRIDE * k
    eo = o + OFF_E
    Mx = work[W_TORQUE + 3 * k]
    My = work[W_TORQUE + 1 + 3 * k]
    Mz = work[W_TORQUE + 2 + 3 * k]
    mbx = y[eo] * Mx + y[eo + 3] * My + y[eo + 6] * Mz
    mby = y[eo + 1] * Mx + y[eo + 4] * My + y[eo + 7] * Mz
    mbz = y[eo + 2] * Mx + y[eo + 5] * My + y[eo + 8] * Mz
    wo = o + OFF_W
    wx = y[wo]
    wy = y[wo + 1]
    wz = y[wo + 2]
    Jx = params[P_J + 3 * k]
    Jy = params[P_J + 3 * k + 1]
    Jz = params[P_J + 3 * k + 2]
    dydt[wo] = (mbx - (wy * Jz * wz - wz * Jy * wy)) / Jx
    dydt[wo + 1] = (mby - (wz * Jx * wx - wx * Jz * wz)) / Jy
    dydt[wo + 2] = (mbz - (wx * Jy * wy - wy * Jx * wx)) / Jz


@njit(inline="always", **KERNEL)
def dcm_rates(k, y, dydt):
    """Kinematics (4.8) of satellite k, Euler-Poisson: de_x/dt = w_in x e_x etc., i.e. dE/dt = E [w_body]x
    for the row-major DCM E_k.  Into dydt[SAT_STRIDE k + OFF_E : +9].

    Parameters
    ----------
    k : int
        Satellite, 0..2.
    y : float64[N_STATE]
        State: E_k (-) and the body rate w_k (1/s).
    dydt : float64[N_STATE]
        Output: dE_k/dt, 1/s.
    """
    o = SAT_STRIDE * k
    eo = o + OFF_E
    wo = o + OFF_W
    wx = y[wo]
    wy = y[wo + 1]
    wz = y[wo + 2]
    for r in range(3):
        e0 = y[eo + 3 * r]
        e1 = y[eo + 3 * r + 1]
        e2 = y[eo + 3 * r + 2]
        dydt[eo + 3 * r] = e1 * wz - e2 * wy
        dydt[eo + 3 * r + 1] = e2 * wx - e0 * wz
        dydt[eo + 3 * r + 2] = e0 * wy - e1 * wx
