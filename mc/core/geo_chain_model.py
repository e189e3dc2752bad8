"""MODEL_GEOCENTRIC_CHAIN: the geocentric model (4.1)-(4.10) with lumped-mass tethers (issue 27, docs/MODEL.md
D20).  Pure numba kernels on arrays, beside the massless model's (mc/core/geocentric.py), whose kernels are
called here unchanged and never changed for it: with ``tether_nodes`` = 0 the set-up chooses MODEL_GEOCENTRIC.

Tether k (satellite k's reel k pays it out towards satellite k+1) is the chain of mc/core/tether_nodes.py
between B = rho_{k+1} + r_{k+1,k} and D = rho_k + r_{k,k+1} (mc/core/geo_chain.py: chain_boundary,
chain_apply_loads, satellite_birth).  The state is the geocentric one followed by the node slots
(geo_layout OFF_NODES), the modes by the active counts a_k (MODE_NODES), params by the chain's block
(chain_param_offset), work by the chain's scratch (W_CHAIN + CW_*).

* rhs: the chain's end loads replace (4.2)'s forces and torques; each active node's gravity is the
  satellites' Encke form; satellite k's mass in (4.1) is m_k - a_k m_node (its reel holds the tether not
  yet paid out); the reel (4.4) sees the deployer segment's tension |F_D|.  The inertia J_k is not
  changed by the pay-out (the tether is 1.07 % of a satellite's mass).  The end half-mass rho l_s / 2 at B
  stays booked on the deployer (D20's wiring note would move it to satellite k+1 at the first birth: a
  mass jump between two bodies, which would need its own momentum rule; not done).
* The taut/slack events (0..2), the reel stops (3..5) and restarts (6..8) are the massless model's
  (mc/core/events.py) applied to tether k's *reel segment*: its deployer segment (last active node - D, rest
  length l_D = L_k - a_k l_s, rate L_k'), or, while that is shorter than SHORT_RATIO l_s, the segment
  behind it (rest length l_s), whose stretch the integrator resolves (D20: eps l_D is below the position
  tolerance right after a birth).  The segments' forces themselves are one-sided by their own length
  (tether_nodes.segment_tension), continuous in the state: MODE_TAUT only tracks the reel segment for the
  reel's rules (D18) and the slack statistics.  D18's one-cycle rule (taut again at once) acts on the
  deployer segment only; a slack segment behind a short deployer segment goes slack and taut as two
  located events.
* Births (events 9..11): tether_nodes.birth_event; handler geo_chain.satellite_birth, then a_k += 1.
* Statistics: peaks and maxima of the tension are the largest segment tension (CW_TMAX), the minima (the
  reel's margins S_TMIN_*) the reel segment's; the angle alpha_k (4.10) is read along the reel segment at
  D, alpha^(k-1) and the wrap angle along the far segment at B.  No peak quantity is located on the dense
  output (n_peaks = 0): maxima are those of the step ends, events and grid points.  The observer and the
  grid channels are in mc/core/geo_chain_observer.py.
"""

from __future__ import annotations

import math

from numba import njit

from .events import _count_restart, _count_stop
from .geo_layout import (
    CW_BC,
    CW_DIR_BACK,
    CW_DIR_FRONT,
    CW_LOADS,
    CW_REC,
    CW_RS_LEN,
    CW_RS_RATE,
    CW_RS_REST,
    CW_RS_T,
    CW_TMAX,
    EV_EPS_FORCE_N,
    EV_EPS_RATE_MPS,
    EV_EPS_STRETCH_M,
    EV_ONE_CYCLE_MAX_S,
    MODE_NODES,
    MODE_REEL_FREE,
    MODE_TAUT,
    MODE_THRUST,
    N_CHAIN_WORK,
    N_EVENTS,
    N_WORK,
    OFF_NODES,
    OFF_REEL,
    P_MASS,
    P_MU,
    P_R0,
    P_STOPSLACK,
    P_TAB,
    P_TSETTLE,
    S_FIRST_SLACK_T,
    S_LAST_SLACK_T,
    S_SLACK_AFTER,
    S_SLACK_ALL,
    S_SLACK_K,
    SAT_STRIDE,
    STOPSLACK_NEVER,
    STOPSLACK_TWO_EVENTS,
    W_CHAIN,
    W_FORCE,
)
from .dynamics import thrust_force
from .geo_chain import chain_apply_loads, chain_boundary, satellite_birth
from .gravity import encke_gravity, reference_position
from .jit import KERNEL
from .observer import out_grid_offset
from .reels import control_force, control_force_at, program_segment, reel_rates
from .rigid_body import dcm_rates, euler_rates
from .tether_nodes import (
    BC_LDOT,
    LD_FD,
    LD_TMAX,
    N_BC,
    N_LOADS,
    NODE_STRIDE,
    REST_FLOOR_RATIO,
    TN_OK,
    TP_CD,
    TP_EA,
    TP_L_SEG,
    TP_M_NODE,
    TP_N_SLOTS,
    _point,
    birth_event,
    chain_loads,
    chain_rhs,
    segment_tension,
)
from .tethers import clear_loads, tether_geometry

MODEL_GEOCENTRIC_CHAIN = 11
GC_N_EVENTS = N_EVENTS + 3  # the massless model's nine, then the births of tethers 0..2
GC_N_WORK = N_WORK + N_CHAIN_WORK
GC_N_MODES_TAIL = 4  # MODE_NODES: a_0, a_1, a_2, then the first non-OK TN_* status of the rhs
SHORT_RATIO = 1e-2
"""A deployer segment shorter than SHORT_RATIO l_s is not the reel segment: the one behind it is (D20)."""


@njit(inline="always", **KERNEL)
def chain_param_offset(params):
    """Offset of the chain's parameter block (tether_nodes.TP_*) in params: after the output grid, which
    the chain set-up always writes (mc.model.geosetup).

    Parameters
    ----------
    params : float64[:]
        Parameter vector.
    """
    og = out_grid_offset(params)
    return og + 1 + int(params[og])


@njit(inline="always", **KERNEL)
def node_offset(k, n):
    """Offset in y of tether k's slot 0 when every tether has n slots.

    Parameters
    ----------
    k : int
        Tether, 0..2.
    n : int
        Slots per tether.
    """
    return OFF_NODES + NODE_STRIDE * n * k


@njit(inline="always", **KERNEL)
def sat_mass(k, modes, params, op):
    """Mass of satellite k in (4.1), kg: m_k less the nodes its reel has paid out, a_k m_node.

    Parameters
    ----------
    k : int
        Satellite, 0..2.
    modes : int64[:]
        Modes (MODE_NODES + k: a_k).
    params : float64[:]
        Parameter vector.
    op : int
        chain_param_offset(params).
    """
    return params[P_MASS + k] - modes[MODE_NODES + k] * params[op + TP_M_NODE]


@njit(**KERNEL)
def _reel_segment(k, y, o, a, params, op, work):
    """Tether k's reel segment (module docstring) into CW_RS_* and the directions at its ends into
    CW_DIR_FRONT / CW_DIR_BACK; work[W_CHAIN + CW_BC:] holds tether k's boundary data."""
    c0 = W_CHAIN
    bc = work[c0 + CW_BC : c0 + CW_BC + N_BC]
    l_s = params[op + TP_L_SEG]
    l_d = y[OFF_REEL + 2 * k] - a * l_s
    if a == 0 or l_d >= SHORT_RATIO * l_s:
        jp, jn, rest, rate = a - 1, -2, l_d, bc[BC_LDOT]
    else:
        jp, jn, rest, rate = a - 2, a - 1, l_s, 0.0
    d = (
        _point(y, o, jn, bc, 0) - _point(y, o, jp, bc, 0),
        _point(y, o, jn, bc, 1) - _point(y, o, jp, bc, 1),
        _point(y, o, jn, bc, 2) - _point(y, o, jp, bc, 2),
    )
    dv = (
        _point(y, o, jn, bc, 3) - _point(y, o, jp, bc, 3),
        _point(y, o, jn, bc, 4) - _point(y, o, jp, bc, 4),
        _point(y, o, jn, bc, 5) - _point(y, o, jp, bc, 5),
    )
    T, s = segment_tension(
        d,
        dv,
        rest,
        rate,
        params[op + TP_EA],
        params[op + TP_CD],
        REST_FLOOR_RATIO * l_s,
    )
    work[c0 + CW_RS_LEN + k] = s
    work[c0 + CW_RS_REST + k] = rest
    work[c0 + CW_RS_T + k] = T
    work[c0 + CW_RS_RATE + k] = (d[0] * dv[0] + d[1] * dv[1] + d[2] * dv[2]) / s if s > 0.0 else 0.0
    jf = 0 if a > 0 else -2
    for c in range(3):
        work[c0 + CW_DIR_FRONT + 3 * k + c] = _point(y, o, jp, bc, c) - _point(y, o, -2, bc, c)
        work[c0 + CW_DIR_BACK + 3 * k + c] = _point(y, o, -1, bc, c) - _point(y, o, jf, bc, c)


@njit(**KERNEL)
def chain_state(t, y, modes, params, work):
    """tether_geometry(y), then for each tether its boundary data, its loads (CW_TMAX: the largest segment
    tension) and its reel segment (CW_RS_*, CW_DIR_*), for the events, their handlers and the observer.

    Parameters
    ----------
    t : float
        Time, s.
    y : float64[:]
        State (geocentric rows, then the node slots).
    modes : int64[:]
        Modes (MODE_NODES: the active counts).
    params : float64[:]
        Parameter vector.
    work : float64[GC_N_WORK]
        Scratch, written.

    Returns
    -------
    int
        TN_OK or the first tether's non-OK tether_nodes status.
    """
    tether_geometry(y, params, work)
    op = chain_param_offset(params)
    n = int(params[op + TP_N_SLOTS])
    c0 = W_CHAIN
    for k in range(3):
        a = modes[MODE_NODES + k]
        o = node_offset(k, n)
        bc = work[c0 + CW_BC : c0 + CW_BC + N_BC]
        chain_boundary(k, t, y, params, work, bc)
        st = chain_loads(y, o, a, params, op, bc, work[c0 + CW_LOADS : c0 + CW_LOADS + N_LOADS])
        if st != TN_OK:
            return st
        work[c0 + CW_TMAX + k] = work[c0 + CW_LOADS + LD_TMAX]
        _reel_segment(k, y, o, a, params, op, work)
    return TN_OK


@njit(inline="always", **KERNEL)
def _reel_tension(k, y, a, params, op, bc, loads):
    """The tension reel k (4.4) sees, N: its deployer segment's |F_D|, or, while that is shorter than
    SHORT_RATIO l_s, the tension of the segment behind it (the reel segment: the one its restart rule reads;
    the short segment's tension is the stiff spring EA / l_D on a position error, D20)."""
    n = int(params[op + TP_N_SLOTS])
    l_s = params[op + TP_L_SEG]
    if a == 0 or y[OFF_REEL + 2 * k] - a * l_s >= SHORT_RATIO * l_s:
        fx, fy, fz = loads[LD_FD], loads[LD_FD + 1], loads[LD_FD + 2]
        return math.sqrt(fx * fx + fy * fy + fz * fz)
    o = node_offset(k, n)
    jp, jn = a - 2, a - 1
    T, _ = segment_tension(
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
        l_s,
        0.0,
        params[op + TP_EA],
        params[op + TP_CD],
        REST_FLOOR_RATIO * l_s,
    )
    return T


@njit(inline="always", **KERNEL)
def _cm_rates_m(k, y, params, work, thrust, grav, m, dydt):
    """(4.1) of satellite k (dynamics.cm_rates) with its mass m, kg, given."""
    o = SAT_STRIDE * k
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


@njit(**KERNEL)
def chain_geo_rhs(t, y, modes, params, dydt, work):
    """Right-hand side of MODEL_GEOCENTRIC_CHAIN (module docstring): fills dydt, NaN on a chain error (whose
    TN_* status goes to modes[MODE_NODES + 3]; the integrator then stops).

    Parameters
    ----------
    t : float
        Time, s.
    y : float64[:]
        State (geocentric rows, then the node slots).
    modes : int64[:]
        Modes held for the step (the geocentric ones, then MODE_NODES).
    params : float64[:]
        Parameter vector (the geocentric one, then the chain's block).
    dydt : float64[:]
        Output.
    work : float64[GC_N_WORK]
        Scratch.
    """
    tether_geometry(y, params, work)
    clear_loads(work)
    if modes[MODE_REEL_FREE] == 1 or modes[MODE_REEL_FREE + 1] == 1 or modes[MODE_REEL_FREE + 2] == 1:
        seg = program_segment(t, params)
    else:
        seg = (P_TAB, 0.0, True)
    op = chain_param_offset(params)
    n = int(params[op + TP_N_SLOTS])
    c0 = W_CHAIN
    for k in range(3):
        bc = work[c0 + CW_BC : c0 + CW_BC + N_BC]
        loads = work[c0 + CW_LOADS : c0 + CW_LOADS + N_LOADS]
        chain_boundary(k, t, y, params, work, bc)
        st = chain_rhs(y, node_offset(k, n), modes[MODE_NODES + k], params, op, bc, dydt, loads)
        if st != TN_OK:
            if modes[MODE_NODES + 3] == TN_OK:
                modes[MODE_NODES + 3] = st
            for i in range(dydt.size):
                dydt[i] = math.nan
            return
        chain_apply_loads(k, loads, work)
        reel_rates(k, _reel_tension(k, y, modes[MODE_NODES + k], params, op, bc, loads), seg, y, modes, params, dydt)
    rx, ry, rz = reference_position(t, params)
    R0 = params[P_R0]
    k3 = params[P_MU] / (R0 * R0 * R0)
    thrust = modes[MODE_THRUST] == 1
    for k in range(3):
        grav = encke_gravity(k, y, rx, ry, rz, R0, k3)
        _cm_rates_m(k, y, params, work, thrust, grav, sat_mass(k, modes, params, op), dydt)
        euler_rates(k, y, params, work, dydt)
        dcm_rates(k, y, dydt)


@njit(**KERNEL)
def chain_geo_events(t, y, modes, params, g, work):
    """The twelve event functions of MODEL_GEOCENTRIC_CHAIN into g: 0..8 those of events.geo_events on each
    tether's reel segment (taut/slack, reel stop, restart; m, m/s, N), 9 + k the next birth on tether k
    (tether_nodes.birth_event, m); +1 where inactive.

    Parameters
    ----------
    t : float
        Time, s.
    y : float64[:]
        State.
    modes : int64[:]
        Modes held for the step.
    params : float64[:]
        Parameter vector.
    g : float64[GC_N_EVENTS]
        Output.
    work : float64[GC_N_WORK]
        Scratch; holds chain_state(y) afterwards.
    """
    st = chain_state(t, y, modes, params, work)
    if st != TN_OK:
        for i in range(GC_N_EVENTS):
            g[i] = 1.0
        return
    op = chain_param_offset(params)
    c0 = W_CHAIN
    seg = False
    pa = P_TAB
    pu = 0.0
    ph = True
    for k in range(3):
        o = OFF_REEL + 2 * k
        stretch = work[c0 + CW_RS_LEN + k] - work[c0 + CW_RS_REST + k]
        taut = modes[MODE_TAUT + k] == 1
        g[k] = stretch + EV_EPS_STRETCH_M if taut else -stretch + EV_EPS_STRETCH_M
        if modes[MODE_REEL_FREE + k] == 1:
            g[3 + k] = y[o + 1] + EV_EPS_RATE_MPS
            g[6 + k] = 1.0
        else:
            g[3 + k] = 1.0
            if taut:
                if not seg:
                    pa, pu, ph = program_segment(t, params)
                    seg = True
                g[6 + k] = control_force_at(k, pa, pu, ph, y, params) - work[c0 + CW_RS_T + k] + EV_EPS_FORCE_N
            else:
                g[6 + k] = 1.0
        # the birth reads L_k from the boundary data: chain_state leaves only the last tether's, so refill
        chain_boundary(k, t, y, params, work, work[c0 + CW_BC : c0 + CW_BC + N_BC])
        g[9 + k] = birth_event(modes[MODE_NODES + k], params, op, work[c0 + CW_BC : c0 + CW_BC + N_BC])


@njit(**KERNEL)
def _restart_if_pulled_chain(k, t, y, modes, params, stats, work):
    """events._restart_if_pulled on the reel segment's tension (chain_state(y) in work)."""
    if work[W_CHAIN + CW_RS_T + k] - control_force(k, t, y, params) > EV_EPS_FORCE_N:
        modes[MODE_REEL_FREE + k] = 1
        _count_restart(k, t, stats)


@njit(**KERNEL)
def _on_slack(k, t, y, modes, params, stats, work):
    """Tether k's reel segment went slack: events.geo_on_event's slack branch (count; the reel stops on slack;
    D18's one-cycle rule on a deployer reel segment: taut again at once, its rest length set to s - eps)."""
    modes[MODE_TAUT + k] = 0
    stats[S_SLACK_ALL] += 1.0
    stats[S_SLACK_K + k] += 1.0
    if stats[S_FIRST_SLACK_T] < 0.0:
        stats[S_FIRST_SLACK_T] = t
    stats[S_LAST_SLACK_T] = t
    if t >= params[P_TSETTLE]:
        stats[S_SLACK_AFTER] += 1.0
    if modes[MODE_REEL_FREE + k] == 0 or params[P_STOPSLACK] == STOPSLACK_NEVER:
        return
    modes[MODE_REEL_FREE + k] = 0
    y[OFF_REEL + 2 * k + 1] = 0.0
    _count_stop(k, t, stats)
    if params[P_STOPSLACK] == STOPSLACK_TWO_EVENTS:
        return
    chain_state(t, y, modes, params, work)
    op = chain_param_offset(params)
    a = modes[MODE_NODES + k]
    l_s = params[op + TP_L_SEG]
    L = y[OFF_REEL + 2 * k]
    deployer = a == 0 or L - a * l_s >= SHORT_RATIO * l_s
    L_taut = a * l_s + work[W_CHAIN + CW_RS_LEN + k] - EV_EPS_STRETCH_M
    # only at a located crossing (stretch -eps): not where the reel segment's switch to the deployer segment
    # made g jump (a deployer segment slack by more than the hysteresis is not taut again at once)
    if (
        deployer
        and L_taut >= L - 3.0 * EV_EPS_STRETCH_M
        and work[W_CHAIN + CW_RS_RATE + k] * EV_ONE_CYCLE_MAX_S > 2.0 * EV_EPS_STRETCH_M
    ):
        modes[MODE_TAUT + k] = 1
        y[OFF_REEL + 2 * k] = L_taut
        chain_state(t, y, modes, params, work)
        _restart_if_pulled_chain(k, t, y, modes, params, stats, work)


@njit(**KERNEL)
def chain_geo_on_event(j, t, y, modes, params, stats, work):
    """Apply event j of chain_geo_events at the located time t: taut/slack of a reel segment (with the reel's
    stop on slack and D18's rules), reel stop, restart, or a birth (geo_chain.satellite_birth, a_k += 1).

    Parameters
    ----------
    j : int
        Event, 0..GC_N_EVENTS-1.
    t : float
        Time, s.
    y : float64[:]
        State, changed in place.
    modes : int64[:]
        Modes, switched in place.
    params : float64[:]
        Parameter vector.
    stats : float64[:]
        Running statistics.
    work : float64[GC_N_WORK]
        Scratch.
    """
    if j < 3:
        k = j
        if modes[MODE_TAUT + k] == 1:
            _on_slack(k, t, y, modes, params, stats, work)
        else:
            modes[MODE_TAUT + k] = 1
            if modes[MODE_REEL_FREE + k] == 0:
                chain_state(t, y, modes, params, work)
                _restart_if_pulled_chain(k, t, y, modes, params, stats, work)
    elif j < 6:
        k = j - 3
        modes[MODE_REEL_FREE + k] = 0
        y[OFF_REEL + 2 * k + 1] = 0.0
        _count_stop(k, t, stats)
    elif j < 9:
        k = j - 6
        modes[MODE_REEL_FREE + k] = 1
        y[OFF_REEL + 2 * k + 1] = 0.0
        _count_restart(k, t, stats)
    else:
        k = j - 9
        op = chain_param_offset(params)
        n = int(params[op + TP_N_SLOTS])
        c0 = W_CHAIN
        tether_geometry(y, params, work)
        bc = work[c0 + CW_BC : c0 + CW_BC + N_BC]
        chain_boundary(k, t, y, params, work, bc)
        a = modes[MODE_NODES + k]
        rec = work[c0 + CW_REC : c0 + CW_REC + 15]
        st = satellite_birth(k, y, node_offset(k, n), a, params, op, bc, sat_mass(k, modes, params, op), rec)
        if st == TN_OK:
            modes[MODE_NODES + k] = a + 1
            # the new deployer segment's rest length exactly 0: the event's location error (~1e-9 m) moves
            # L_k, not the rest length, whose error the strain floor l_f = 1e-6 l_s would turn into a tension
            # spike EA |error| / l_f (70 N per 1e-6 m at l_s = 100 m: measured before this line)
            y[OFF_REEL + 2 * k] = (a + 1) * params[op + TP_L_SEG]
        elif modes[MODE_NODES + 3] == TN_OK:
            modes[MODE_NODES + 3] = st
