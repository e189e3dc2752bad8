"""MODEL_TETHER_CHAIN: one lumped-mass tether (mc/core/tether_nodes.py) between two end points, a test
model of the integrator (mc/core/models.py) for the verification of the chain on its own (issue 27).

State y = [B (6)] [slots (NODE_STRIDE n_slots)] [D (6)]: the far end B, the node slots, the deployer end
D, each position (m) then velocity (m/s), relative to the reference orbit (inertial axes).  The ends
are either prescribed (they move at their initial velocity: fixed ends with zero velocity) or free
point masses m_B, m_D driven by the tether's end forces (and gravity).  The paid-out length is
prescribed, L(t) = L0 + L' t (a locked reel with L' = 0); the reference orbit is the circle of radius
R0 at rate n in the x-y plane, R_ref(t) = R0 (cos nt, sin nt, 0); with k3 = mu / R0^3 = 0 there is no
gravity (free space).

params (TC_*): the tether block of tether_nodes (TP_*) at TC_TP, then TC_FREE_ENDS (1: free ends, 0:
prescribed), TC_M_B, TC_M_D (kg), TC_L0 (m), TC_LDOT (m/s), TC_K3 (1/s^2), TC_R0 (m), TC_NORB (1/s).
modes (MD_*): MD_ACTIVE active slots, MD_BIRTHS births located, MD_STATUS the first non-OK TN_* status
(then the rhs is NaN and the integrator stops with NONFINITE_STATE).
Event 0: the next birth (tether_nodes.birth_event); its handler switches the slot on at D and, with free
ends, books the birth's recoil on D (tether_nodes.birth_recoil for a point deployer), whose mass is TC_M_D
less the active nodes' (deployer_mass: D holds the tether still on its reel), so that a birth keeps the
total momentum, the centre of mass and the angular momentum to rounding.  stats[0] = the largest segment tension
seen (N), stats[1] = the largest |force on D| (N).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .jit import KERNEL
from .tether_nodes import (
    TP_CD,
    TP_EA,
    TP_L_SEG,
    TP_M_NODE,
    BC_K3,
    BC_L,
    BC_LDOT,
    BC_R0,
    BC_RB,
    BC_RD,
    BC_RREF,
    LD_FB,
    LD_FD,
    LD_TMAX,
    N_BC,
    N_LOADS,
    NODE_STRIDE,
    TN_OK,
    TP_N_SLOTS,
    activate_node,
    birth_event,
    birth_recoil,
    chain_loads,
    chain_rhs,
    encke_accel,
)

MODEL_TETHER_CHAIN = 5

TC_TP = 0  # the tether block (tether_nodes.TP_*), N_TP entries
TC_FREE_ENDS = 5  # 1: the ends are free point masses; 0: they move at their initial velocity
TC_M_B = 6  # kg, mass of the end B (free ends)
TC_M_D = 7  # kg, mass of the end D (free ends)
TC_L0 = 8  # m, paid-out length at t = 0
TC_LDOT = 9  # m/s, pay-out rate (0: locked reel)
TC_K3 = 10  # 1/s^2, mu / R0^3 (0: no gravity)
TC_R0 = 11  # m, radius of the reference orbit
TC_NORB = 12  # 1/s, its rate
N_TC = 13

MD_ACTIVE = 0
MD_BIRTHS = 1
MD_STATUS = 2
N_MD = 3

# work: the boundary data, the loads, birth_recoil's output and its inputs (J, E, w, a_b, u_exit)
W_BC = 0
W_LOADS = N_BC
W_BIRTH = N_BC + N_LOADS
W_RIN = W_BIRTH + 12
TC_N_WORK = W_RIN + 21
TC_N_EVENTS = 1

O_SLOTS = 6  # slot 0 at y[6]


@njit(inline="always", **KERNEL)
def _o_d(params):
    """Offset of the end D in y."""
    return O_SLOTS + NODE_STRIDE * int(params[TC_TP + TP_N_SLOTS])


@njit(inline="always", **KERNEL)
def deployer_mass(n_active, params):
    """Mass of the free end D with n_active nodes paid out, kg: TC_M_D (D with the whole tether on its reel)
    less n_active m_node (each birth moves m_node from D's reel into the chain).

    Parameters
    ----------
    n_active : int
        Active slots.
    params : float64[N_TC]
        Parameters.
    """
    return params[TC_M_D] - n_active * params[TC_TP + TP_M_NODE]


@njit(**KERNEL)
def _fill_bc(t, y, params, work):
    """Boundary data of the chain at (t, y) into work[W_BC:]."""
    od = _o_d(params)
    for c in range(6):
        work[W_BC + BC_RB + c] = y[c]
        work[W_BC + BC_RD + c] = y[od + c]
    work[W_BC + BC_L] = params[TC_L0] + params[TC_LDOT] * t
    work[W_BC + BC_LDOT] = params[TC_LDOT]
    R0 = params[TC_R0]
    nt = params[TC_NORB] * t
    work[W_BC + BC_RREF] = R0 * math.cos(nt)
    work[W_BC + BC_RREF + 1] = R0 * math.sin(nt)
    work[W_BC + BC_RREF + 2] = 0.0
    work[W_BC + BC_R0] = R0
    work[W_BC + BC_K3] = params[TC_K3]


@njit(**KERNEL)
def _end_rhs(y, oe, m, params, work, ol, dydt):
    """Derivative of an end point at y[oe:]: prescribed (constant velocity) or a free mass m under the
    load work[ol:ol+3] and gravity."""
    for c in range(3):
        dydt[oe + c] = y[oe + 3 + c]
    if params[TC_FREE_ENDS] == 0.0:
        for c in range(3):
            dydt[oe + 3 + c] = 0.0
        return
    gx, gy, gz = 0.0, 0.0, 0.0
    k3 = params[TC_K3]
    if k3 != 0.0:
        b = W_BC + BC_RREF
        gx, gy, gz = encke_accel(y[oe], y[oe + 1], y[oe + 2], work[b], work[b + 1], work[b + 2], params[TC_R0], k3)
    dydt[oe + 3] = gx + work[ol] / m
    dydt[oe + 4] = gy + work[ol + 1] / m
    dydt[oe + 5] = gz + work[ol + 2] / m


@njit(**KERNEL)
def chain_model_rhs(t, y, modes, params, dydt, work):
    """MODEL_TETHER_CHAIN: dy/dt into dydt (NaN where a kernel returned a non-OK status, kept in modes).

    Parameters
    ----------
    t : float
        Time, s.
    y : float64[:]
        State (module docstring).
    modes : int64[N_MD]
        Modes (MD_*).
    params : float64[N_TC]
        Parameters (TC_*).
    dydt : float64[:]
        Output: dy/dt.
    work : float64[TC_N_WORK]
        Scratch.
    """
    _fill_bc(t, y, params, work)
    st = chain_rhs(y, O_SLOTS, modes[MD_ACTIVE], params, TC_TP, work[W_BC : W_BC + N_BC], dydt, work[W_LOADS:])
    if st != TN_OK:
        if modes[MD_STATUS] == TN_OK:
            modes[MD_STATUS] = st
        for i in range(dydt.size):
            dydt[i] = math.nan
        return
    _end_rhs(y, 0, params[TC_M_B], params, work, W_LOADS + LD_FB, dydt)
    _end_rhs(y, _o_d(params), deployer_mass(modes[MD_ACTIVE], params), params, work, W_LOADS + LD_FD, dydt)


@njit(**KERNEL)
def chain_model_events(t, y, modes, params, g, work):
    """MODEL_TETHER_CHAIN: g[0] = the next birth's event function (tether_nodes.birth_event), m.

    Parameters
    ----------
    t : float
        Time, s.
    y : float64[:]
        State.
    modes : int64[N_MD]
        Modes.
    params : float64[N_TC]
        Parameters.
    g : float64[1]
        Output.
    work : float64[TC_N_WORK]
        Scratch.
    """
    _fill_bc(t, y, params, work)
    g[0] = birth_event(modes[MD_ACTIVE], params, TC_TP, work[W_BC : W_BC + N_BC])


@njit(**KERNEL)
def chain_model_on_event(j, t, y, modes, params, work):
    """MODEL_TETHER_CHAIN: a birth (event 0): activate_node (at D), then with free ends the recoil on D
    (birth_recoil); counts it in modes.

    Parameters
    ----------
    j : int
        Event (0).
    t : float
        Time of the birth, s.
    y : float64[:]
        State, changed in place.
    modes : int64[N_MD]
        Modes, changed in place.
    params : float64[N_TC]
        Parameters.
    work : float64[TC_N_WORK]
        Scratch.
    """
    _fill_bc(t, y, params, work)
    bc = work[W_BC : W_BC + N_BC]
    st = activate_node(y, O_SLOTS, modes[MD_ACTIVE], params, TC_TP, bc)
    if st != TN_OK:
        if modes[MD_STATUS] == TN_OK:
            modes[MD_STATUS] = st
        return
    if params[TC_FREE_ENDS] != 0.0:
        _point_recoil(y, modes[MD_ACTIVE], params, work)
    modes[MD_ACTIVE] += 1
    modes[MD_BIRTHS] += 1


@njit(**KERNEL)
def _point_recoil(y, a, params, work):
    """Book the recoil of the birth of slot a on the free point deployer D (birth_recoil with a_b = 0):
    D's velocity and the node's change so that P is kept and the node leaves D' at the exit velocity."""
    od = _o_d(params)
    r = W_RIN
    for c in range(21):
        work[r + c] = 0.0
    work[r + 3] = work[r + 7] = work[r + 11] = 1.0  # E = I
    b = O_SLOTS + NODE_STRIDE * a
    for c in range(3):
        work[r + 18 + c] = y[b + 3 + c] - y[od + 3 + c]  # u_exit
    out = work[W_BIRTH : W_BIRTH + 12]
    birth_recoil(
        params[TC_TP + TP_M_NODE],
        deployer_mass(a, params),
        work[r : r + 3],
        work[r + 3 : r + 12],
        work[r + 12 : r + 15],
        work[r + 15 : r + 18],
        work[r + 18 : r + 21],
        out,
    )
    for c in range(3):
        y[od + c] += out[c]
        y[b + c] += out[c]
        y[od + 3 + c] += out[3 + c]
        y[b + 3 + c] += out[9 + c]


@njit(**KERNEL)
def chain_model_observe(t, y, modes, params, stats, work):
    """MODEL_TETHER_CHAIN: stats[0] = max segment tension (N), stats[1] = max |force on D| (N), each
    written only where stats is long enough.

    Parameters
    ----------
    t : float
        Time, s.
    y : float64[:]
        State.
    modes : int64[N_MD]
        Modes.
    params : float64[N_TC]
        Parameters.
    stats : float64[:]
        Running statistics (any length).
    work : float64[TC_N_WORK]
        Scratch.
    """
    _fill_bc(t, y, params, work)
    if stats.size == 0:
        return
    lo = work[W_LOADS : W_LOADS + N_LOADS]
    if chain_loads(y, O_SLOTS, modes[MD_ACTIVE], params, TC_TP, work[W_BC : W_BC + N_BC], lo) != TN_OK:
        return
    if lo[LD_TMAX] > stats[0]:
        stats[0] = lo[LD_TMAX]
    if stats.size > 1:
        f = math.sqrt(lo[LD_FD] ** 2 + lo[LD_FD + 1] ** 2 + lo[LD_FD + 2] ** 2)
        if f > stats[1]:
            stats[1] = f


def straight_chain(
    n_slots,
    length_m,
    EA_N,
    rho_kgpm,
    *,
    tension_N=0.0,
    damping_Ns=0.0,
    free_ends=False,
    end_masses_kg=(10.0, 10.0),
    pay_out_mps=0.0,
    orbit=(0.0, 6.878e6, 0.0),
):
    """Parameters, initial state and modes of MODEL_TETHER_CHAIN for a straight tether along x with every
    slot active (plain Python, for tests and benchmarks).

    B is at the origin, D at x = length_m (1 + tension_N / EA_N), the slots evenly between, all at rest:
    the tether of rest length length_m in equilibrium at the tension tension_N (no gravity).

    Parameters
    ----------
    n_slots : int
        Interior node slots n (n + 1 segments of rest length length_m / (n + 1)).
    length_m : float
        Rest length L (the paid-out length at t = 0), m.
    EA_N : float
        Axial stiffness, N.
    rho_kgpm : float
        Linear density, kg/m.
    tension_N : float
        Initial static tension, N.
    damping_Ns : float
        Kelvin-Voigt damping c_d, N s.
    free_ends : bool
        Free end masses (True) or prescribed ends (False, at rest).
    end_masses_kg : (float, float)
        Masses of B and D (free ends), kg.
    pay_out_mps : float
        Pay-out rate L', m/s (0: a locked reel).
    orbit : (float, float, float)
        The reference orbit's (k3, R0, n): mu / R0^3 in 1/s^2 (0: no gravity), its radius R0 in m and its
        rate n in 1/s.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray, numpy.ndarray)
        y0 (float64), params (float64[N_TC]), modes (int64[N_MD]).
    """
    n = int(n_slots)
    l_s = length_m / (n + 1)
    p = np.zeros(N_TC)
    p[TC_TP + TP_EA] = EA_N
    p[TC_TP + TP_CD] = damping_Ns
    p[TC_TP + TP_M_NODE] = rho_kgpm * l_s
    p[TC_TP + TP_L_SEG] = l_s
    p[TC_TP + TP_N_SLOTS] = n
    p[TC_FREE_ENDS] = 1.0 if free_ends else 0.0
    p[TC_M_B], p[TC_M_D] = end_masses_kg
    p[TC_L0] = length_m
    p[TC_LDOT] = pay_out_mps
    p[TC_K3], p[TC_R0], p[TC_NORB] = orbit
    stretch = 1.0 + tension_N / EA_N
    y0 = np.zeros(O_SLOTS + NODE_STRIDE * n + 6)
    for j in range(n):
        y0[O_SLOTS + NODE_STRIDE * j] = (j + 1) * l_s * stretch
    y0[O_SLOTS + NODE_STRIDE * n] = length_m * stretch
    modes = np.zeros(N_MD, dtype=np.int64)
    modes[MD_ACTIVE] = n
    return y0, p, modes
