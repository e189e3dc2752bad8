"""Right-hand side of the geocentric model, (4.1)-(4.8) in Encke form: numba kernel."""

from __future__ import annotations

import math

from numba import njit

from .geo_layout import (
    MODE_REEL_FREE,
    MODE_THRUST,
    OFF_E,
    OFF_REEL,
    OFF_W,
    P_COSI,
    P_FDIR,
    P_J,
    P_MASS,
    P_ME,
    P_MU,
    P_NORB,
    P_R0,
    P_SINI,
    P_TAB,
    SAT_STRIDE,
    W_BACK,
    W_DR,
    W_FORCE,
    W_FRONT,
    W_LEN,
    W_TORQUE,
)
from .jit import KERNEL
from .reels import control_force_at, program_segment
from .tethers import tension, tether_geometry


@njit(**KERNEL)
def geo_rhs(t, y, modes, params, dydt, work):
    """Right-hand side of (4.1), (4.4)-(4.8) in Encke form.  Fills dydt (N_STATE,).

    work: float64 scratch of at least 60 entries (no allocation in the hot loop).
    """
    tether_geometry(y, params, work)
    # forces (inertial) on each CM in work[W_FORCE:], torques (inertial) in work[W_TORQUE:]
    for i in range(W_FORCE, W_TORQUE + 9):
        work[i] = 0.0
    seg = False  # program_segment(t) computed (once, for the first reel paying out)
    pa = P_TAB
    pu = 0.0
    ph = True
    for k in range(3):
        T = tension(k, y, modes, params, work)
        if T != 0.0:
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
        # reel (4.4)-(4.5) with the brake-only rule
        o = OFF_REEL + 2 * k
        if modes[MODE_REEL_FREE + k] == 1:
            dydt[o] = y[o + 1]
            if not seg:
                pa, pu, ph = program_segment(t, params)
                seg = True
            dydt[o + 1] = (T - control_force_at(k, pa, pu, ph, y, params)) / params[P_ME]
        else:
            dydt[o] = 0.0
            dydt[o + 1] = 0.0
    # reference orbit and differential gravity (Battin's f(q), exact rewrite of G_k/m_k - g_ref)
    R0 = params[P_R0]
    n = params[P_NORB]
    c = math.cos(n * t)
    s = math.sin(n * t)
    rx = R0 * c
    ry = R0 * s * params[P_COSI]
    rz = R0 * s * params[P_SINI]
    k3 = params[P_MU] / (R0 * R0 * R0)
    thrust = modes[MODE_THRUST] == 1
    for k in range(3):
        o = SAT_STRIDE * k
        px = y[o]
        py = y[o + 1]
        pz = y[o + 2]
        q = (px * (px + 2 * rx) + py * (py + 2 * ry) + pz * (pz + 2 * rz)) / (R0 * R0)
        opq = 1.0 + q
        sq = opq * math.sqrt(opq)  # (1+q)^(3/2) = (r/R0)^3
        fq = q * (3.0 + 3.0 * q + q * q) / (1.0 + sq)
        g = fq / sq
        m = params[P_MASS + k]
        Fx = work[W_FORCE + 3 * k]
        Fy = work[W_FORCE + 1 + 3 * k]
        Fz = work[W_FORCE + 2 + 3 * k]
        eo = o + OFF_E
        if thrust:
            fb0 = params[P_FDIR + 3 * k]
            fb1 = params[P_FDIR + 3 * k + 1]
            fb2 = params[P_FDIR + 3 * k + 2]
            Fx += y[eo] * fb0 + y[eo + 1] * fb1 + y[eo + 2] * fb2
            Fy += y[eo + 3] * fb0 + y[eo + 4] * fb1 + y[eo + 5] * fb2
            Fz += y[eo + 6] * fb0 + y[eo + 7] * fb1 + y[eo + 8] * fb2
        dydt[o] = y[o + 3]
        dydt[o + 1] = y[o + 4]
        dydt[o + 2] = y[o + 5]
        dydt[o + 3] = k3 * (-px + g * (rx + px)) + Fx / m
        dydt[o + 4] = k3 * (-py + g * (ry + py)) + Fy / m
        dydt[o + 5] = k3 * (-pz + g * (rz + pz)) + Fz / m
        # Euler's equations (4.6): torque to body axes M_b = E^T M_in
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
        # Euler-Poisson (4.8): de_x/dt = w_in x e_x etc.  <=>  dE/dt = E [w_body]x
        for r in range(3):
            e0 = y[eo + 3 * r]
            e1 = y[eo + 3 * r + 1]
            e2 = y[eo + 3 * r + 2]
            dydt[eo + 3 * r] = e1 * wz - e2 * wy
            dydt[eo + 3 * r + 1] = e2 * wx - e0 * wz
            dydt[eo + 3 * r + 2] = e0 * wy - e1 * wx
