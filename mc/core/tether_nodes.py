"""A lumped-mass tether with pay-out (issue 27): numba kernels on fixed-size node arrays.

The paper neglects the tethers' mass (Zabolotnov & Chen 2023, section 2: "the mass of the tethers is not
taken into account"; its geocentric model (4.1)-(4.3) joins the attachment points by a massless one-sided
spring (4.2)).  These kernels replace that spring by a chain of point masses, for one tether at a time,
in a form the geocentric model can take without changing its other equations.  The paper is silent on
every choice below; each is ours, documented in docs/MODEL.md (the tether-mass decision).

Geometry and names
------------------
A tether runs from its far end B (the back attachment of the satellite it is paid out *to*) to its
deployer end D (the front attachment of the satellite whose reel pays it out; section 4: "the tether
L_k is released from the k-th satellite").  Its n_slots interior node slots are numbered from B:
slot 0 is next to B.  While ``n_active`` = a of them are switched on (slots 0..a-1), the chain is

    B -- slot 0 -- slot 1 -- ... -- slot a-1 -- D,

a + 1 segments: segments 0..a-1 (B-slot 0, slot i-1 - slot i) have the fixed rest length
l_s = L_d / (n_slots + 1), the deployer segment a (slot a-1 - D, or B - D when a = 0) has the rest
length l_D = L - a l_s, where L is the paid-out length (the reel state L_k of (4.4)); its rate is L'.
At L = L_d with all slots active every segment has the rest length l_s.

Node masses: every active slot carries m_node = rho l_s (rho the linear density, kg/m): the interior
nodes' share rho L / N of a tether of N = n_slots + 1 equal segments, the end half-masses rho l_s / 2
belonging to the satellites at B and D (docs/MODEL.md: how the wiring books them).

Segments (per segment, rest length l, rest-length rate l', current length s, its rate s'):
one-sided, as (4.2): T = EA (s - l) / l while s > l, T = 0 while s <= l (a segment shorter than its rest
length is slack and carries no force: it neither pushes nor resists bending; its nodes move freely
under the other forces).  With c_d = eta S > 0 the Kelvin-Voigt term of docs/MODEL.md D16 is added,
T = EA eps + c_d eps', eps' = (s' l - s l') / l^2, clipped at 0 (a tether cannot push).  The force
T (P_next - P_prev) / s acts on the segment's first point P_prev, its opposite on P_next.

Gravity: every active node gets the differential gravity of (4.1) about the reference orbit in the
Encke form the satellites use (mc/core/gravity.py, Battin's f(q)): positions and velocities of the
nodes are, like the satellites' rho_k, relative to the exact circular reference orbit R_ref(t).

Pay-out (fixed state size): the slots' state is always there; an inactive slot's derivative is 0, its
state is not read.  Slot a is switched on (``activate_node``) when the deployer segment's rest length
reaches ``BIRTH_RATIO`` l_s = l_s (an event of the calling model: g = BIRTH_RATIO l_s - l_D, see
``birth_event``).  The new node is born *at the deployer*: at D's position, with the velocity of the
tether leaving the reel there, v_exit = v_D + L' (s_D / l_D) e (e the unit vector from D towards the
segment's first point P, slot a-1 or B; s_D / l_D the segment's stretch: a uniformly stretched segment
paid out at L').  The former deployer segment P - D becomes the interior segment P - slot a, of rest
length l_s (its tension is unchanged by the birth, to the event's location), and the new deployer
segment slot a - D starts from the rest length L - (a + 1) l_s = 0 (to the event's location) and grows
at L'.  The new node's mass m_node is taken from the deployer (which holds the tether still on its
reel), and ``birth_recoil`` gives what the deployer gives up with it (velocity; for a rigid deployer
whose reel sits at its centre of mass and whose exit D is offset from it, also a shift that keeps the
centre of mass and a spin change), so that the node leaves the exit at the exit velocity relative to the
deployer after the birth.  Because the mass appears where the deployer releases it, a birth keeps the
total momentum, the centre of mass and the angular momentum of deployer + chain to rounding.  Between births every force
is central (along a segment), so the chain keeps P and H to the integrator's tolerance
(docs/MODEL.md D20: the earlier birth halfway along the deployer segment moved the mass by 0.5 l_s and
lost 4-9e-4 of H over a deployment).

A short deployer segment: its strain is (s - l) / max(l, l_f) with l_f = ``REST_FLOOR_RATIO`` l_s (1e-6
l_s), so that a birth (l = 0, s = 0) divides by nothing; below l_f the segment is a spring of stiffness
EA / l_f (a stretch error of at most T l_f / EA, 2e-8 m at l_s = 100 m, T = 1.5 N).  The rest length may
be negative by the event's location error right after a birth (down to -l_f: TN_BAD_REST below that); a
segment of zero length has no direction and carries no force.  With births at l_s the deployer segment's
rest length stays within [0, l_s] once a node exists, every segment is l_s at L = L_d, and the last slot
is born at L = n_slots l_s.

Arrays
------
* state y: slot j of a chain whose block starts at y[o] has position y[o + NODE_STRIDE j : +3] (m) and
  velocity y[o + NODE_STRIDE j + 3 : +3] (m/s), relative to the reference orbit (inertial axes).
* parameters: a block of N_TP entries at params[op:] (TP_* offsets).
* boundary data bc (float64[N_BC], BC_* offsets): the end points B, D (position, velocity), the paid-out
  length L and its rate L', the reference orbit's position R_ref(t), its radius R0 and mu / R0^3 (0 turns
  gravity off).  The caller fills it; the kernels only read it.
* loads (float64[N_LOADS], LD_* offsets): output, the forces the tether exerts on B and D (N, inertial
  axes; their torques about the satellites' centres of mass are r_att x F, added by the caller as
  tether_load does for the massless tether) and the largest segment tension.

The kernels that can meet invalid input return a status code (TN_*); none raises.
"""

from __future__ import annotations

import math

from numba import njit

from .jit import KERNEL

# ---- state: one node slot = position (3) and velocity (3)
NODE_STRIDE = 6

# ---- parameter block of one tether (offsets relative to op)
TP_EA = 0  # N, axial stiffness EA = C_s of (4.2)
TP_CD = 1  # N s, Kelvin-Voigt damping c_d = eta S (0: elastic, as (4.2))
TP_M_NODE = 2  # kg, mass of one node, rho l_s
TP_L_SEG = 3  # m, rest length l_s of a full segment, L_d / (n_slots + 1)
TP_N_SLOTS = 4  # number of node slots n_slots (a float holding an integer)
N_TP = 5

# ---- boundary data
BC_RB = 0  # m, far end B, relative to the reference orbit (3)
BC_VB = 3  # m/s, its velocity (3)
BC_RD = 6  # m, deployer end D (3)
BC_VD = 9  # m/s (3)
BC_L = 12  # m, paid-out length L (rest length of the whole tether)
BC_LDOT = 13  # m/s, its rate L'
BC_RREF = 14  # m, R_ref(t) of the reference orbit (3)
BC_R0 = 17  # m, its radius
BC_K3 = 18  # 1/s^2, mu / R0^3 (0: no gravity, free space)
N_BC = 19

# ---- loads (output)
LD_FB = 0  # N, force of the tether on B (3)
LD_FD = 3  # N, force on D (3)
LD_TMAX = 6  # N, largest segment tension
N_LOADS = 7

# ---- pay-out
BIRTH_RATIO = 1.0  # a slot is switched on (at D) when the deployer segment's rest length reaches l_s
REST_FLOOR_RATIO = 1e-6  # l_f / l_s: the strain of a deployer segment shorter than l_f is (s - l) / l_f

# ---- status codes of the kernels (the model layer maps them to mc.status codes)
TN_OK = 0
TN_BAD_COUNT = 1  # n_active outside 0..n_slots
TN_BAD_REST = 2  # deployer segment rest length < -l_f (L < a l_s: more nodes active than tether paid out)
TN_FULL = 3  # activate_node with every slot active
TN_OVERDUE = 4  # deployer segment rest length > OVERDUE_RATIO l_s with a slot free: a birth was missed
OVERDUE_RATIO = 2.0  # l_D / l_s beyond which a free slot's birth is overdue (no step of a run gets there)


@njit(inline="always", **KERNEL)
def encke_accel(px, py, pz, rx, ry, rz, R0, k3):
    """Differential gravity -mu R/R^3 + mu R_ref/R0^3 on a point at R = R_ref + p, m/s^2: the Battin f(q)
    form of mc/core/gravity.py's encke_gravity ((4.1) in Encke form) for a point given by its components.

    Parameters
    ----------
    px, py, pz : float
        The point's position p relative to the reference orbit, m.
    rx, ry, rz : float
        R_ref(t), m.
    R0 : float
        Radius of the reference orbit, m.
    k3 : float
        mu / R0^3, 1/s^2 (0: no gravity).
    """
    q = (px * (px + 2 * rx) + py * (py + 2 * ry) + pz * (pz + 2 * rz)) / (R0 * R0)
    opq = 1.0 + q
    sq = opq * math.sqrt(opq)
    fq = q * (3.0 + 3.0 * q + q * q) / (1.0 + sq)
    g = fq / sq
    return k3 * (-px + g * (rx + px)), k3 * (-py + g * (ry + py)), k3 * (-pz + g * (rz + pz))


@njit(inline="always", **KERNEL)
def segment_tension(d, dv, rest_m, rest_rate_mps, EA_N, cd_Ns, floor_m):
    """Tension of one segment, N: EA eps (+ c_d eps', clipped at 0) while s > l, 0 while slack, with the
    strain eps = (s - l) / max(l, l_f) (the floor l_f matters only for a deployer segment just after a
    birth; every interior segment has l = l_s > l_f).

    Parameters
    ----------
    d : (float, float, float)
        The segment vector P_next - P_prev, m (s its length; s = 0: no direction, no force); a tuple,
        passed by value (no array, so the node loop allocates nothing).
    dv : (float, float, float)
        Its rate, m/s.
    rest_m : float
        Rest length l, m (>= -l_f; a deployer segment's just after a birth may be a rounding below 0).
    rest_rate_mps : float
        Rest-length rate l', m/s (the pay-out rate for the deployer segment, else 0).
    EA_N : float
        Axial stiffness EA, N.
    cd_Ns : float
        Kelvin-Voigt damping c_d, N s (0: elastic).
    floor_m : float
        The floor l_f of the strain's gauge length, m (> 0).

    Returns
    -------
    (float, float)
        The tension T, N, and the length s, m.
    """
    dx, dy, dz = d
    s = math.sqrt(dx * dx + dy * dy + dz * dz)
    if s <= rest_m or s == 0.0:
        return 0.0, s
    gauge = rest_m if rest_m > floor_m else floor_m
    T = EA_N * (s - rest_m) / gauge
    if cd_Ns != 0.0:
        s_rate = (dx * dv[0] + dy * dv[1] + dz * dv[2]) / s
        if rest_m > floor_m:  # eps' = (s' l - s l') / l^2
            T += cd_Ns * (s_rate * rest_m - s * rest_rate_mps) / (rest_m * rest_m)
        else:  # eps' = (s' - l') / l_f
            T += cd_Ns * (s_rate - rest_rate_mps) / floor_m
        if T < 0.0:
            T = 0.0
    return T, s


@njit(inline="always", **KERNEL)
def _point(y, o, j, bc, k):
    """Component k (0..5: position, velocity) of chain point j: -1 is B, -2 is D, j >= 0 is slot j."""
    if j == -1:
        return bc[BC_RB + k]
    if j == -2:
        return bc[BC_RD + k]
    return y[o + NODE_STRIDE * j + k]


@njit(**KERNEL)
def _segments(y, o, a, params, op, bc, l_dep, dydt, loads, nodes):
    """The segments' tensions: the loads on B and D and the largest tension into loads; with ``nodes`` also
    their forces over m_node added to the active slots' accelerations in dydt (not touched otherwise)."""
    l_s = params[op + TP_L_SEG]
    EA = params[op + TP_EA]
    cd = params[op + TP_CD]
    inv_m = 1.0 / params[op + TP_M_NODE]
    for c in range(N_LOADS):
        loads[c] = 0.0
    for i in range(a + 1):  # segment i joins point i-1 (B for i = 0) and point i (D for i = a)
        jp = i - 1
        jn = i if i < a else -2
        last = i == a
        T, s = segment_tension(
            (
                _point(y, o, jn, bc, 0) - _point(y, o, jp, bc, 0),
                _point(y, o, jn, bc, 1) - _point(y, o, jp, bc, 1),
                _point(y, o, jn, bc, 2) - _point(y, o, jp, bc, 2),
            ),
            (
                _point(y, o, jn, bc, 3) - _point(y, o, jp, bc, 3),
                _point(y, o, jn, bc, 4) - _point(y, o, jp, bc, 4),
                _point(y, o, jn, bc, 5) - _point(y, o, jp, bc, 5),
            ),
            l_dep if last else l_s,
            bc[BC_LDOT] if last else 0.0,
            EA,
            cd,
            REST_FLOOR_RATIO * l_s,
        )
        if T == 0.0:
            continue
        if T > loads[LD_TMAX]:
            loads[LD_TMAX] = T
        f = T / s
        for c in range(3):
            fc = f * (_point(y, o, jn, bc, c) - _point(y, o, jp, bc, c))
            if jp == -1:
                loads[LD_FB + c] += fc
            elif nodes:
                dydt[o + NODE_STRIDE * jp + 3 + c] += fc * inv_m
            if jn == -2:
                loads[LD_FD + c] -= fc
            elif nodes:
                dydt[o + NODE_STRIDE * jn + 3 + c] -= fc * inv_m


@njit(**KERNEL)
def chain_loads(y, o, n_active, params, op, bc, loads):
    """The loads of the chain alone (chain_rhs without the slots' derivatives), for observers.

    Parameters
    ----------
    y : float64[:]
        State holding the slots at y[o:].
    o : int
        Offset of slot 0.
    n_active : int
        Active slots a.
    params : float64[:]
        Parameters (the tether's block at params[op:]).
    op : int
        Offset of the block.
    bc : float64[N_BC]
        Boundary data.
    loads : float64[N_LOADS]
        Output: the forces on B and D (N) and the largest segment tension (N).

    Returns
    -------
    int
        TN_OK, TN_BAD_COUNT, TN_BAD_REST or TN_OVERDUE (loads not filled).
    """
    n = int(params[op + TP_N_SLOTS])
    if n_active < 0 or n_active > n:
        return TN_BAD_COUNT
    l_dep = bc[BC_L] - n_active * params[op + TP_L_SEG]
    if not l_dep >= -REST_FLOOR_RATIO * params[op + TP_L_SEG]:
        return TN_BAD_REST
    if n_active < n and l_dep > OVERDUE_RATIO * params[op + TP_L_SEG]:
        return TN_OVERDUE
    _segments(y, o, n_active, params, op, bc, l_dep, loads, loads, False)
    return TN_OK


@njit(**KERNEL)
def chain_rhs(y, o, n_active, params, op, bc, dydt, loads):
    """Derivatives of the chain's node slots and the loads on its ends (module docstring).

    Writes dydt[o : o + NODE_STRIDE n_slots]: for an active slot dr/dt = v and dv/dt = the differential
    gravity plus the adjacent segments' forces over m_node; for an inactive slot 0.

    Parameters
    ----------
    y : float64[:]
        State holding the slots at y[o:].
    o : int
        Offset of slot 0 in y (and dydt).
    n_active : int
        Active slots a (0..n_slots), the model's mode.
    params : float64[:]
        Parameters; the tether's block (TP_*) at params[op:].
    op : int
        Offset of the block.
    bc : float64[N_BC]
        Boundary data (BC_*).
    dydt : float64[:]
        Output: the slots' derivatives.
    loads : float64[N_LOADS]
        Output: the forces on B and D (N) and the largest segment tension (N).

    Returns
    -------
    int
        TN_OK, TN_BAD_COUNT, TN_BAD_REST or TN_OVERDUE (then dydt and loads are not filled; TN_OVERDUE: a
        free slot whose birth the pay-out has passed by more than a segment, e.g. a start with L >= l_s and
        no slot placed: its birth event started below 0 and cannot fire; initial_nodes places them).
    """
    n = int(params[op + TP_N_SLOTS])
    a = n_active
    if a < 0 or a > n:
        return TN_BAD_COUNT
    l_s = params[op + TP_L_SEG]
    l_dep = bc[BC_L] - a * l_s
    if not l_dep >= -REST_FLOOR_RATIO * l_s:
        return TN_BAD_REST
    if a < n and l_dep > OVERDUE_RATIO * l_s:
        return TN_OVERDUE
    rx, ry, rz = bc[BC_RREF], bc[BC_RREF + 1], bc[BC_RREF + 2]
    R0, k3 = bc[BC_R0], bc[BC_K3]
    for j in range(n):
        b = o + NODE_STRIDE * j
        if j < a:
            dydt[b] = y[b + 3]
            dydt[b + 1] = y[b + 4]
            dydt[b + 2] = y[b + 5]
            if k3 != 0.0:
                gx, gy, gz = encke_accel(y[b], y[b + 1], y[b + 2], rx, ry, rz, R0, k3)
                dydt[b + 3] = gx
                dydt[b + 4] = gy
                dydt[b + 5] = gz
            else:
                dydt[b + 3] = 0.0
                dydt[b + 4] = 0.0
                dydt[b + 5] = 0.0
        else:
            for c in range(NODE_STRIDE):
                dydt[b + c] = 0.0
    _segments(y, o, a, params, op, bc, l_dep, dydt, loads, True)
    return TN_OK


@njit(**KERNEL)
def chain_elastic_energy(y, o, n_active, params, op, bc):
    """Elastic energy of the chain, J: the sum of EA (s - l)^2 / (2 max(l, l_f)) over its taut segments (the
    potential of the elastic part of the segment tension at fixed rest lengths; 0 for a slack one).

    Parameters
    ----------
    y : float64[:]
        State holding the slots at y[o:].
    o : int
        Offset of slot 0.
    n_active : int
        Active slots.
    params : float64[:]
        Parameters (the tether's block at params[op:]).
    op : int
        Offset of the block.
    bc : float64[N_BC]
        Boundary data.

    Returns
    -------
    float
        The energy, J (NaN for an invalid n_active or rest length).
    """
    n = int(params[op + TP_N_SLOTS])
    a = n_active
    l_s = params[op + TP_L_SEG]
    l_dep = bc[BC_L] - a * l_s
    floor = REST_FLOOR_RATIO * l_s
    if a < 0 or a > n or not l_dep >= -floor:
        return math.nan
    EA = params[op + TP_EA]
    e = 0.0
    for i in range(a + 1):
        jp = i - 1
        jn = i if i < a else -2
        l = l_dep if i == a else l_s
        s2 = 0.0
        for c in range(3):
            d = _point(y, o, jn, bc, c) - _point(y, o, jp, bc, c)
            s2 += d * d
        s = math.sqrt(s2)
        if s > l:
            e += 0.5 * EA * (s - l) * (s - l) / (l if l > floor else floor)
    return e


@njit(inline="always", **KERNEL)
def birth_event(n_active, params, op, bc):
    """Event function of the next birth, m: BIRTH_RATIO l_s - l_D (fires when it falls to 0, i.e. when the
    deployer segment's rest length l_D = L - a l_s reaches l_s); a positive constant once every slot
    is active.

    Parameters
    ----------
    n_active : int
        Active slots a.
    params : float64[:]
        Parameters (the tether's block at params[op:]).
    op : int
        Offset of the block.
    bc : float64[N_BC]
        Boundary data (BC_L is read).

    Returns
    -------
    float
        g, m.
    """
    if n_active >= int(params[op + TP_N_SLOTS]):
        return 1.0
    l_s = params[op + TP_L_SEG]
    return BIRTH_RATIO * l_s - (bc[BC_L] - n_active * l_s)


@njit(**KERNEL)
def activate_node(y, o, n_active, params, op, bc):
    """Switch slot a = n_active on, born at the deployer: at D's position r_D, with the velocity of the
    tether leaving the reel there, v_exit = v_D + L' (s_D / l_D) e (e the unit vector from D to the
    deployer segment's first point P, slot a-1 or B when a = 0; s_D = |r_P - r_D|: a uniformly stretched
    segment paid out at L').  The caller then counts a + 1 active slots, and takes the node's mass and
    momentum from the deployer (birth_recoil).

    Parameters
    ----------
    y : float64[:]
        State, slot a written in place.
    o : int
        Offset of slot 0.
    n_active : int
        Active slots a before the birth.
    params : float64[:]
        Parameters (the tether's block at params[op:]).
    op : int
        Offset of the block.
    bc : float64[N_BC]
        Boundary data at the birth.

    Returns
    -------
    int
        TN_OK, TN_FULL (every slot already active), TN_BAD_COUNT or TN_BAD_REST (the deployer segment's rest
        length is below l_s - l_f: no birth is due; nothing written).
    """
    n = int(params[op + TP_N_SLOTS])
    a = n_active
    if a < 0 or a > n:
        return TN_BAD_COUNT
    if a == n:
        return TN_FULL
    l_s = params[op + TP_L_SEG]
    l_dep = bc[BC_L] - a * l_s
    if not l_dep >= (BIRTH_RATIO - REST_FLOOR_RATIO) * l_s:
        return TN_BAD_REST
    jp = a - 1  # -1: B
    b = o + NODE_STRIDE * a
    # the tether leaves D along e at the spatial pay-out rate L' s_D / l_D: (L' / l_D) (r_P - r_D)
    w = bc[BC_LDOT] / l_dep
    for k in range(3):
        y[b + k] = bc[BC_RD + k]
        y[b + 3 + k] = bc[BC_VD + k] + w * (_point(y, o, jp, bc, k) - bc[BC_RD + k])
    return TN_OK


@njit(**KERNEL)
def initial_nodes(y, o, params, op, bc):
    """The slots a start with L already paid out has passed: a0 = min(floor(L / l_s), n_slots) (with births at
    l_s, the count a pay-out from 0 would have), placed on the straight segment B - D at the rest-length
    fractions (j + 1) l_s / L from B, with the velocity of the material there, interpolated between v_B and
    the exit velocity v_D + L' (s / L) e (e from D towards B): a uniformly stretched tether paid out at L'.
    The caller sets n_active = a0 and books the nodes' mass on the deployer (m less a0 m_node).

    Parameters
    ----------
    y : float64[:]
        State, slots 0..a0-1 written in place.
    o : int
        Offset of slot 0.
    params : float64[:]
        Parameters (the tether's block at params[op:]).
    op : int
        Offset of the block.
    bc : float64[N_BC]
        Boundary data at the start (B, D, L, L').

    Returns
    -------
    int
        a0 (>= 0), or -TN_BAD_REST where L <= 0 (nothing written).
    """
    L = bc[BC_L]
    if not L > 0.0:
        return -TN_BAD_REST
    l_s = params[op + TP_L_SEG]
    n = int(params[op + TP_N_SLOTS])
    a0 = int(L // l_s)
    if a0 > n:
        a0 = n
    w = bc[BC_LDOT] / L  # the exit velocity relative to D: (L' / L) (r_B - r_D)
    for j in range(a0):
        f = (j + 1) * l_s / L
        b = o + NODE_STRIDE * j
        for k in range(3):
            rb, rd = bc[BC_RB + k], bc[BC_RD + k]
            vb = bc[BC_VB + k]
            ve = bc[BC_VD + k] + w * (rb - rd)
            y[b + k] = rb + f * (rd - rb)
            y[b + 3 + k] = vb + f * (ve - vb)
    return a0


@njit(**KERNEL)
def birth_recoil(m_node_kg, m_donor_kg, J_body, E, w_body, att_body, u_exit, out):
    """What the deployer gives up at a birth, so that the momentum, the centre of mass and the angular
    momentum of deployer (its stored tether included) + node are kept to rounding, and the node leaves the
    exit at the exit velocity relative to the deployer *after* the birth.

    The deployer: mass M before the birth (its reel, with the tether on it, at its centre of mass r_c),
    velocity v_c, rotation E (body to inertial), body rate w, principal inertia J (the stored tether at the
    centre of mass adds none), exit (attachment) point D at body offset a_b (a = E a_b).  ``activate_node``
    has put the node at r_D with the velocity v_D + u_e (u_e the exit velocity relative to D).  The birth
    moves m from the reel at r_c to the exit at r_D; keeping the centre of mass shifts deployer and node by
    delta = -m a / M (the node stays at the exit: r_n = r_c' + a).  With the final velocities v_c' = v_c
    + dv, w' = w + dw and v_n = v_c' + E (w' x a_b) + u_e, kept momentum gives dv = -(m / M) (E (w' x a_b)
    + u_e) and kept angular momentum (orbital about the origin plus E J w) gives, in body axes,

        (J - mu A^2) dw = mu A^2 w - mu A u_b,   mu = m (1 - m / M),  A = [a_b]x,  u_b = E^T u_e,

    a 3 x 3 symmetric positive definite system (J - mu A^2 = J + mu (|a_b|^2 I - a_b a_b^T)): the recoil of
    the paid-out material on the deployer, which the massless model neglects (it is the time integral,
    over one birth interval, of the exit's momentum flux rho L'^2 at the lever a, and of the moved mass's
    share of the inertia).  A point deployer (a_b = 0) keeps its J and w (dw = 0).  The kernel only
    computes; the caller applies the changes.

    Parameters
    ----------
    m_node_kg : float
        The node's mass m, kg.
    m_donor_kg : float
        The deployer's mass M before the birth, kg (> m).
    J_body : float64[3]
        Its principal moments of inertia, kg m^2 (unused for a_b = 0).
    E : float64[9]
        Its direction-cosine matrix, row-major, v_in = E v_body.
    w_body : float64[3]
        Its body rate, 1/s.
    att_body : float64[3]
        The exit's offset from its centre of mass, body axes, m.
    u_exit : float64[3]
        The exit velocity relative to D, inertial, m/s (activate_node's v_node - v_D).
    out : float64[12]
        Output: the shift delta of deployer and node (m, inertial), dv of the deployer (m/s), dw (1/s, body),
        and the change of the node's velocity from activate_node's (m/s): dv + E (dw x a_b).
    """
    m = m_node_kg
    M = m_donor_kg
    mu = m * (1.0 - m / M)
    ax, ay, az = att_body[0], att_body[1], att_body[2]
    ub0 = E[0] * u_exit[0] + E[3] * u_exit[1] + E[6] * u_exit[2]
    ub1 = E[1] * u_exit[0] + E[4] * u_exit[1] + E[7] * u_exit[2]
    ub2 = E[2] * u_exit[0] + E[5] * u_exit[1] + E[8] * u_exit[2]
    d0 = d1 = d2 = 0.0
    a2 = ax * ax + ay * ay + az * az
    if a2 > 0.0:
        # K = J + mu (|a|^2 I - a a^T); rhs = mu (A^2 w - A u_b), A^2 w = a (a.w) - |a|^2 w, A u_b = a x u_b
        aw = ax * w_body[0] + ay * w_body[1] + az * w_body[2]
        r0 = mu * (ax * aw - a2 * w_body[0] - (ay * ub2 - az * ub1))
        r1 = mu * (ay * aw - a2 * w_body[1] - (az * ub0 - ax * ub2))
        r2 = mu * (az * aw - a2 * w_body[2] - (ax * ub1 - ay * ub0))
        k00 = J_body[0] + mu * (a2 - ax * ax)
        k11 = J_body[1] + mu * (a2 - ay * ay)
        k22 = J_body[2] + mu * (a2 - az * az)
        k01 = -mu * ax * ay
        k02 = -mu * ax * az
        k12 = -mu * ay * az
        c00 = k11 * k22 - k12 * k12  # the cofactors (K symmetric)
        c01 = k02 * k12 - k01 * k22
        c02 = k01 * k12 - k02 * k11
        c11 = k00 * k22 - k02 * k02
        c12 = k01 * k02 - k00 * k12
        c22 = k00 * k11 - k01 * k01
        det = k00 * c00 + k01 * c01 + k02 * c02
        d0 = (c00 * r0 + c01 * r1 + c02 * r2) / det
        d1 = (c01 * r0 + c11 * r1 + c12 * r2) / det
        d2 = (c02 * r0 + c12 * r1 + c22 * r2) / det
    # the exit's velocity relative to the centre of mass after the birth, E (w' x a_b), inertial
    w0, w1, w2 = w_body[0] + d0, w_body[1] + d1, w_body[2] + d2
    q0, q1, q2 = w1 * az - w2 * ay, w2 * ax - w0 * az, w0 * ay - w1 * ax
    g = m / M
    dq0, dq1, dq2 = d1 * az - d2 * ay, d2 * ax - d0 * az, d0 * ay - d1 * ax
    for i in range(3):
        out[i] = -g * (E[3 * i] * ax + E[3 * i + 1] * ay + E[3 * i + 2] * az)
        qi = E[3 * i] * q0 + E[3 * i + 1] * q1 + E[3 * i + 2] * q2
        out[3 + i] = -g * (qi + u_exit[i])
        out[9 + i] = out[3 + i] + E[3 * i] * dq0 + E[3 * i + 1] * dq1 + E[3 * i + 2] * dq2
    out[6] = d0
    out[7] = d1
    out[8] = d2
