"""The lumped-mass tether (mc/core/tether_nodes.py) on the geocentric model's satellites (issue 27): the
boundary data of tether k from the geocentric state, its loads on the two satellites, and a birth on the
deployer satellite.  Pure numba kernels on arrays, building blocks of the wiring (docs/MODEL.md D20).

Tether k runs from its far end B, the back attachment r_{k+1,k} of satellite k+1, to its deployer end D,
the front attachment r_{k,k+1} of satellite k, whose reel k pays it out (section 4: "the tether L_k is
released from the k-th satellite"): the ends of Delta r_k of (4.3), so that with no active node the
chain is the paper's massless one-sided spring (4.2) between them, its force T_k on k at r_{k,k+1} and
-T_k on k+1 at r_{k+1,k} with the torques of (4.7) (tests/core/test_geo_chain.py checks it against
tethers.tether_load).  The node slots of tether k sit in a state block at y[o:] (NODE_STRIDE per slot,
positions and velocities relative to the reference orbit, inertial axes, as rho_k and v_k) and its
parameters at params[op:] (tether_nodes.TP_*); the caller gives both offsets.
"""

from __future__ import annotations

from numba import njit

from .geo_layout import (
    OFF_E,
    OFF_REEL,
    OFF_RHO,
    OFF_SAT,
    OFF_V,
    OFF_W,
    P_AFRONT,
    P_J,
    P_MU,
    P_R0,
    SAT_STRIDE,
    W_BACK,
    W_FORCE,
    W_FRONT,
    W_TORQUE,
)
from .gravity import reference_position
from .jit import KERNEL
from .tether_nodes import (
    BC_K3,
    BC_L,
    BC_LDOT,
    BC_R0,
    BC_RB,
    BC_RD,
    BC_RREF,
    BC_VB,
    BC_VD,
    LD_FB,
    LD_FD,
    NODE_STRIDE,
    TN_OK,
    TP_M_NODE,
    activate_node,
    birth_recoil,
)


@njit(inline="always", **KERNEL)
def _attachment(y, k, work, wa, bc, br, bv):
    """bc[br:br+3] = rho_k + r_a and bc[bv:bv+3] = v_k + (E_k w_k) x r_a for the inertial attachment r_a
    held at work[wa:wa+3] (the velocity of that point of the rigid body, as tethers.stretch_rate forms it)."""
    o = OFF_SAT + SAT_STRIDE * k
    e = o + OFF_E
    w = o + OFF_W
    w0 = y[e] * y[w] + y[e + 1] * y[w + 1] + y[e + 2] * y[w + 2]
    w1 = y[e + 3] * y[w] + y[e + 4] * y[w + 1] + y[e + 5] * y[w + 2]
    w2 = y[e + 6] * y[w] + y[e + 7] * y[w + 1] + y[e + 8] * y[w + 2]
    ax, ay, az = work[wa], work[wa + 1], work[wa + 2]
    bc[br] = y[o + OFF_RHO] + ax
    bc[br + 1] = y[o + OFF_RHO + 1] + ay
    bc[br + 2] = y[o + OFF_RHO + 2] + az
    bc[bv] = y[o + OFF_V] + (w1 * az - w2 * ay)
    bc[bv + 1] = y[o + OFF_V + 1] + (w2 * ax - w0 * az)
    bc[bv + 2] = y[o + OFF_V + 2] + (w0 * ay - w1 * ax)


@njit(**KERNEL)
def chain_boundary(k, t, y, params, work, bc):
    """Boundary data of tether k's chain (tether_nodes.BC_*) from the geocentric state.

    D = rho_k + r_{k,k+1} and B = rho_{k+1} + r_{k+1,k} with their rigid-body velocities, the paid-out
    length L_k and its rate L_k' from reel k's rows (4.4), the reference orbit's R_ref(t), R0 and mu / R0^3
    (the nodes' differential gravity in the satellites' Encke form, (4.1)).

    Parameters
    ----------
    k : int
        Tether, 0..2.
    t : float
        Time, s.
    y : float64[:]
        Geocentric state (geo_layout.STATE; the node slots may follow it).
    params : float64[:]
        Parameter vector (geo_layout.PARAMS): P_R0 (m), P_MU (m^3/s^2), the orbit's P_NORB, P_COSI, P_SINI.
    work : float64[N_WORK]
        Holds tethers.tether_geometry(y) (W_FRONT, W_BACK, m).
    bc : float64[N_BC]
        Output.
    """
    j = (k + 1) % 3
    _attachment(y, j, work, W_BACK + 3 * j, bc, BC_RB, BC_VB)
    _attachment(y, k, work, W_FRONT + 3 * k, bc, BC_RD, BC_VD)
    bc[BC_L] = y[OFF_REEL + 2 * k]
    bc[BC_LDOT] = y[OFF_REEL + 2 * k + 1]
    rx, ry, rz = reference_position(t, params)
    bc[BC_RREF] = rx
    bc[BC_RREF + 1] = ry
    bc[BC_RREF + 2] = rz
    R0 = params[P_R0]
    bc[BC_R0] = R0
    bc[BC_K3] = params[P_MU] / (R0 * R0 * R0)


@njit(**KERNEL)
def chain_apply_loads(k, loads, work):
    """Add the loads of tether k's chain (tether_nodes.chain_rhs or chain_loads) to the satellites' forces
    (4.1) and torques (4.7) in work: F_D on satellite k at r_{k,k+1}, F_B on satellite k+1 at r_{k+1,k}, and
    r x F about each centre of mass, as tethers.tether_load adds the massless tether's.

    Parameters
    ----------
    k : int
        Tether, 0..2.
    loads : float64[N_LOADS]
        The chain's loads (N, inertial).
    work : float64[N_WORK]
        Holds tether_geometry(y); W_FORCE (N) and W_TORQUE (N m) are added to.
    """
    j = (k + 1) % 3
    for s, wa, ld in ((k, W_FRONT + 3 * k, LD_FD), (j, W_BACK + 3 * j, LD_FB)):
        fx, fy, fz = loads[ld], loads[ld + 1], loads[ld + 2]
        ax, ay, az = work[wa], work[wa + 1], work[wa + 2]
        work[W_FORCE + 3 * s] += fx
        work[W_FORCE + 3 * s + 1] += fy
        work[W_FORCE + 3 * s + 2] += fz
        work[W_TORQUE + 3 * s] += ay * fz - az * fy
        work[W_TORQUE + 3 * s + 1] += az * fx - ax * fz
        work[W_TORQUE + 3 * s + 2] += ax * fy - ay * fx


@njit(**KERNEL)
def satellite_birth(k, y, o, n_active, params, op, bc, m_sat_kg, rec):
    """A birth on tether k's chain with satellite k as the deployer: tether_nodes.activate_node puts slot
    a = n_active at D with the exit velocity, then tether_nodes.birth_recoil (the satellite's principal
    inertia P_J, its DCM and body rate, its front attachment P_AFRONT in body axes) gives the shift of
    satellite and node that keeps the centre of mass, the satellite's velocity change that keeps the
    momentum and its body-rate change that keeps the angular momentum (orbital plus E J w), all applied
    here in y: the node leaves the exit at the exit velocity relative to the satellite after the birth.

    Parameters
    ----------
    k : int
        Tether (and deployer satellite), 0..2.
    y : float64[:]
        State (the geocentric rows and the node slots), changed in place.
    o : int
        Offset of tether k's slot 0 in y.
    n_active : int
        Its active slots before the birth.
    params : float64[:]
        Parameter vector (P_J, P_AFRONT; tether k's block at params[op:]).
    op : int
        Offset of the block.
    bc : float64[N_BC]
        chain_boundary(k, t, y, params, work, bc) at the birth.
    m_sat_kg : float
        Satellite k's mass before the birth (its reel's tether included), kg.
    rec : float64[15]
        Scratch: the exit velocity (3), then birth_recoil's output (12).

    Returns
    -------
    int
        activate_node's status (TN_OK, TN_FULL, TN_BAD_COUNT, TN_BAD_REST; nothing changed unless TN_OK).
    """
    st = activate_node(y, o, n_active, params, op, bc)
    if st != TN_OK:
        return st
    b = o + NODE_STRIDE * n_active
    for c in range(3):
        rec[c] = y[b + 3 + c] - bc[BC_VD + c]
    s = OFF_SAT + SAT_STRIDE * k
    out = rec[3:15]
    birth_recoil(
        params[op + TP_M_NODE],
        m_sat_kg,
        params[P_J + 3 * k : P_J + 3 * k + 3],
        y[s + OFF_E : s + OFF_E + 9],
        y[s + OFF_W : s + OFF_W + 3],
        params[P_AFRONT + 3 * k : P_AFRONT + 3 * k + 3],
        rec[0:3],
        out,
    )
    for c in range(3):
        y[s + OFF_RHO + c] += out[c]
        y[b + c] += out[c]
        y[s + OFF_V + c] += out[3 + c]
        y[s + OFF_W + c] += out[6 + c]
        y[b + 3 + c] += out[9 + c]
    return TN_OK
