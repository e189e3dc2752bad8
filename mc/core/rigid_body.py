"""Rigid-body attitude of the three satellites: orthonormality of the direction-cosine matrices (section 4, [19])."""

from __future__ import annotations

from numba import njit

from .geo_layout import OFF_E, SAT_STRIDE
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
    """Optimal (nearest orthonormal, Frobenius norm) correction of the DCM at y[off:off+9] [19]:
    E <- E (E^T E)^(-1/2), evaluated by the Newton-Schulz / Bjorck iteration E <- E (3 I - E^T E)/2,
    which converges quadratically to the polar factor; two sweeps take an error of 1e-8 to round-off.
    Unlike Gram-Schmidt it treats the three axes alike."""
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
    """max |E^T E - I| (entrywise) of the DCM at y[off:off+9]: its distance from orthonormality."""
    s00, s11, s22, s01, s02, s12 = _gram(y, off)
    return max(abs(s00 - 1.0), abs(s11 - 1.0), abs(s22 - 1.0), abs(s01), abs(s02), abs(s12))


DCM_DRIFT_MAX = 1e-13
"""A DCM is re-orthonormalised once max|E^T E - I| exceeds this (~450 ulp): far below the DCM atol
(1e-9) and the 1e-12 of the orthonormality test, so the projection stays an O(round-off) correction,
and most steps skip it (their geometry, computed in the FSAL stage, then serves events/observe)."""


@njit(**KERNEL)
def geo_post_step(y, params):
    """Orthonormality correction of the three DCMs after an accepted step (section 4, [19]), each only
    when its drift exceeds DCM_DRIFT_MAX. Returns True when y was changed."""
    changed = False
    for k in range(3):
        off = SAT_STRIDE * k + OFF_E
        if dcm_drift(y, off) > DCM_DRIFT_MAX:
            orthonormalize(y, off)
            changed = True
    return changed
