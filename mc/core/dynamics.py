"""Right-hand side of the geocentric model, (4.1)-(4.8) in Encke form, assembled from one kernel per physics
term: tether loads (tethers.py), reels (reels.py), differential gravity (gravity.py), Euler's equations and
the kinematics (rigid_body.py)."""

from __future__ import annotations

from numba import njit

from .geo_layout import MODE_REEL_FREE, MODE_THRUST, OFF_E, P_FDIR, P_MASS, P_MU, P_R0, P_TAB, SAT_STRIDE, W_FORCE
from .gravity import encke_gravity, reference_position
from .jit import KERNEL
from .reels import program_segment, reel_rates
from .rigid_body import dcm_rates, euler_rates
from .tethers import clear_loads, tension, tether_geometry, tether_load


@njit(**KERNEL)
def geo_rhs(t, y, modes, params, dydt, work):
    """Right-hand side of (4.1), (4.4)-(4.8) in Encke form: fills dydt.

    Parameters
    ----------
    t : float
        Time, s.
    y : float64[N_STATE]
        State (geo_layout): rho_k (m), v_k (m/s), E_k (-), w_k (1/s), L_k (m), L_k' (m/s).
    modes : int64[N_MODES]
        Modes held for the step: thrust on, tethers taut, reels paying out.
    params : float64[:]
        Parameter vector (geo_layout P_*).
    dydt : float64[N_STATE]
        Output: dy/dt in the units of y per s.
    work : float64[N_WORK]
        Scratch; left holding tether_geometry(y) and the tether loads (no allocation in the hot loop).
    """
    tether_geometry(y, params, work)
    clear_loads(work)
    if modes[MODE_REEL_FREE] == 1 or modes[MODE_REEL_FREE + 1] == 1 or modes[MODE_REEL_FREE + 2] == 1:
        seg = program_segment(t, params)  # once per time, shared by the reels paying out
    else:
        seg = (P_TAB, 0.0, True)
    for k in range(3):
        T = tension(k, y, modes, params, work)
        if T != 0.0:
            tether_load(k, T, work)
        reel_rates(k, T, seg, y, modes, params, dydt)
    rx, ry, rz = reference_position(t, params)
    R0 = params[P_R0]
    k3 = params[P_MU] / (R0 * R0 * R0)
    thrust = modes[MODE_THRUST] == 1
    for k in range(3):
        cm_rates(k, y, params, work, thrust, encke_gravity(k, y, rx, ry, rz, R0, k3), dydt)
        euler_rates(k, y, params, work, dydt)
        dcm_rates(k, y, dydt)


@njit(inline="always", **KERNEL)
def thrust_force(k, y, params):
    """Thrust F_k of satellite k in inertial axes, E_k F_k,body (section 4, on while MODE_THRUST), N.

    Parameters
    ----------
    k : int
        Satellite, 0..2.
    y : float64[N_STATE]
        State; its DCM E_k is used.
    params : float64[:]
        Parameter vector; params[P_FDIR + 3 k : +3] is the thrust in body axes, N.
    """
    eo = SAT_STRIDE * k + OFF_E
    fb0 = params[P_FDIR + 3 * k]
    fb1 = params[P_FDIR + 3 * k + 1]
    fb2 = params[P_FDIR + 3 * k + 2]
    return (
        y[eo] * fb0 + y[eo + 1] * fb1 + y[eo + 2] * fb2,
        y[eo + 3] * fb0 + y[eo + 4] * fb1 + y[eo + 5] * fb2,
        y[eo + 6] * fb0 + y[eo + 7] * fb1 + y[eo + 8] * fb2,
    )


@njit(inline="always", **KERNEL)
def cm_rates(k, y, params, work, thrust, grav, dydt):
    """Centre-of-mass equations (4.1) of satellite k in Encke form: d rho_k/dt = v_k and
    d v_k/dt = (G_k/m_k - g_ref) + (T_k + T'_{k-1} + F_k)/m_k, into dydt[SAT_STRIDE k : +6].

    Parameters
    ----------
    k : int
        Satellite, 0..2.
    y : float64[N_STATE]
        State: v_k (m/s) and, with thrust, E_k.
    params : float64[:]
        Parameter vector: masses P_MASS (kg), thrust P_FDIR (N, body axes).
    work : float64[N_WORK]
        work[W_FORCE + 3 k : +3]: the tether forces on satellite k, inertial, N (tether_load).
    thrust : bool
        The engines are on (MODE_THRUST).
    grav : tuple of 3 float
        Differential gravity G_k/m_k - g_ref, m/s^2 (encke_gravity).
    dydt : float64[N_STATE]
        Output.
    """
    o = SAT_STRIDE * k
    m = params[P_MASS + k]
    Fx = work[W_FORCE + 3 * k]
    Fy = work[W_FORCE + 1 + 3 * k]
    Fz = work[W_FORCE + 2 + 3 * k]
    if thrust:
        tx, ty, tz = thrust_force(k, y, params)
        Fx += tx
        Fy += ty
        Fz += tz
    dydt[o] = y[o + 3]
    dydt[o + 1] = y[o + 4]
    dydt[o + 2] = y[o + 5]
    dydt[o + 3] = grav[0] + Fx / m
    dydt[o + 4] = grav[1] + Fy / m
    dydt[o + 5] = grav[2] + Fz / m
