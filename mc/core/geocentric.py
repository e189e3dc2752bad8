"""Geocentric model of the tethered triangle (Zabolotnov & Chen 2023, eqs 4.1-4.10): numba kernels.

Pure functions on arrays: no I/O, no globals but the layout constants below, no exceptions.

State vector y (N_STATE = 60), for satellite k = 0, 1, 2 at offset 18 k:
    rho_k (3)   m     centre-of-mass position relative to the reference circular orbit (Encke form)
    v_k (3)     m/s   velocity relative to the reference orbit's velocity
    E_k (9)     -     direction-cosine matrix E_k = (e_xk, e_yk, e_zk) of (4.9), row-major: the columns
                      are the body axes expressed in the inertial frame OXYZ (v_in = E v_body)
    w_k (3)     1/s   body angular velocity in body axes (Euler, 4.6)
then the reels at 54 + 2 k: L_k (m), L_k' (m/s) (4.4).

The inertial geocentric position of satellite k is R_k = R_ref(t) + rho_k with the exact circular
reference orbit R_ref(t) (radius R0, rate n, inclination i); the equations (4.1) are unchanged, but
the differential gravity is evaluated in Battin's f(q) form, which keeps relative positions to
~1e-13 m instead of ~1e-9 m (docs/MODEL.md, "Numerical soundness").

Tether k joins the front attachment of satellite k (r_{k,k+1}, on body +x) to the back attachment of
satellite k+1 (r_{k+1,k}, 60 deg from body +x in the body x-y plane): Delta r_k of (4.3).

Modes (int64[N_MODES]), held fixed within a step and switched by located events:
    MODE_THRUST           1 while t < t_e (3.2); the integrator lands on t_e (a stop)
    MODE_TAUT + k         1 when tether k is taut: T_k = C_s (|Delta r_k| - L_k)/L_k (4.2); 0: T_k = 0
    MODE_REEL_FREE + k    1 while reel k pays out (4.4)-(4.5); 0 when stopped: L_k' = L_k'' = 0
Events (N_EVENTS = 9): 0..2 taut -> slack / slack -> taut, 3..5 reel stops (L' <= 0),
6..8 reel restarts (T_k > U_k while taut).  A hysteresis of EV_EPS_STRETCH_M / EV_EPS_RATE_MPS /
EV_EPS_FORCE_N keeps each event armed right after the opposite switch (docs/MODEL.md).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .jit import KERNEL

N_STATE = 60
N_MODES = 7
N_EVENTS = 9
# ---- scratch (work) array layout: what rhs/events/observe leave there for the state they were given
W_FRONT = 0         # 9 values: front attachments r_{k,k+1} in inertial axes, relative to CM k, m
W_BACK = 9          # 9 values: back attachments r_{k,k-1} in inertial axes, relative to CM k, m
W_DR = 18           # 9 values: tether vectors Delta r_k (4.3), m
W_LEN = 27          # 3 values: |Delta r_k|, m
W_FORCE = 30        # 9 values: tether forces on each CM, inertial, N (rhs only)
W_TORQUE = 39       # 9 values: tether torques on each body, inertial, N m (rhs only)
W_ALPHA = 48        # 3 values: alpha_k (4.10), rad after alpha_angles; tan(alpha_k / 2) after observe
W_ALPHA_PREV = 51   # 3 values: alpha_k^(k-1), the same
W_WRAP = 54         # 3 values: angle between Delta r'_{k-1} and the outward normal at the back attachment, the same
W_ANGLES = W_ALPHA  # the 9 angles of alpha_angles (or their half-angle tangents, alpha_half_tans) as one block
W_OUT_CURSOR = 57   # 1 value: output interval of observe's previous call (a hint, checked on every use)
W_DDR = 58          # 9 values: d(Delta r_k)/dt, m/s (geo_peak_rates)
W_ILEN = 67         # 3 values: 1 / |Delta r_k|, 1/m (geo_peak_rates)
N_WORK = 72
"""Length of the scratch array (tether geometry W_FRONT..W_LEN+3, forces, angles, the output-interval
cursor, the tether vectors' rates; spare at the end)."""
MODE_THRUST = 0
MODE_TAUT = 1
MODE_REEL_FREE = 4

SAT_STRIDE = 18
OFF_RHO = 0
OFF_V = 3
OFF_E = 6
OFF_W = 15
OFF_REEL = 54

EV_EPS_STRETCH_M = 1e-9
"""Stretch hysteresis of the taut/slack switch, m (tension jump <= C_s*1e-9/L, ~3e-5 N at L = 0.25 m)."""
EV_EPS_RATE_MPS = 1e-9
"""Reel-rate hysteresis of the stop switch, m/s."""
EV_EPS_FORCE_N = 1e-9
"""Force hysteresis of the restart switch T > U, N."""
STOPSLACK_TWO_EVENTS = 2.0
"""params[P_STOPSLACK] of the reference path: slack, reel stop and taut again as two located events (tests)."""
EV_ONE_CYCLE_MAX_S = 1e-6
"""s: a tether that goes slack, stops its reel and would be taut again within this time is kept taut, one
event instead of two (geo_on_event, docs/MODEL.md D18); the measured slack intervals of the stick-slip are
~1e-9 s, the free flight skipped is <= this."""

# ---- parameter vector layout --------------------------------------------------------------------
# reference orbit
P_MU = 0            # m^3/s^2
P_R0 = 1            # m, reference orbit radius
P_NORB = 2          # 1/s, reference orbit rate
P_COSI = 3          # cos of the inclination
P_SINI = 4          # sin of the inclination
# the three bodies
P_MASS = 5          # 3 values, kg
P_J = 8             # 9 values: Jx, Jy, Jz per satellite, kg m^2 (principal axes)
P_AFRONT = 17       # 9 values: r_{k,k+1} in body axes of k, m
P_ABACK = 26        # 9 values: r_{k,k-1} in body axes of k, m
P_FDIR = 35         # 9 values: thrust vector F_k in body axes of k, N (on until the stop t_e, MODE_THRUST)
# tethers and reels (4.2), (4.4)-(4.5)
P_CS = 44           # N, C_s = E S
P_ME = 45           # kg
P_PG = 46           # kg/s^2
P_WG = 47           # kg/s
P_UMIN = 48         # N, lower limit of the reel force U_k of (4.5) (-inf: the paper; 0: a pure brake, D10)
P_UMAX = 49         # N, upper limit of U_k (+inf: the paper), docs/MODEL.md D12
P_STOPSLACK = 50    # 1: a reel stops when its tether goes slack (section 4, literal); 0: only when L' <= 0;
                    # STOPSLACK_TWO_EVENTS: as 1, without one event per stick-slip cycle (the reference path)
# statistics
P_TSETTLE = 51      # s, start of the "settled" part of the run (statistics after deployment)
# nominal program table
P_TAB_T0 = 52       # s, first time of the nominal program table
P_TAB_DT = 53       # s, its uniform step
P_TAB_N = 54        # number of rows
# tether material damping (our extension, docs/MODEL.md D16; 0 = the paper's purely elastic (4.2))
P_CD = 55           # N s, Kelvin-Voigt coefficient c_d of T = C_s eps + c_d eps' while taut
P_TAB = 56          # then n rows of (l_1, l_2, l_3, l_1', l_2', l_3'); then the output grid (out_grid_offset)
N_PARAMS_FIXED = 56

# ---- running statistics layout (observe) ---------------------------------------------------------
S_ALPHA_MAX_ALL = 0        # rad, max alpha_k over the run
S_APREV_DEV_MAX_ALL = 1    # rad, max |alpha_k^(k-1) - pi/3| over the run
S_ALPHA_MAX_AFTER = 2      # rad, the same after t_settle
S_APREV_DEV_MAX_AFTER = 3
S_WRAP_MAX_AFTER = 4       # rad, max angle between a tether and the outward normal at its attachment
S_TMAX = 5                 # N
S_TMIN_AFTER = 6           # N
S_DMIN = 7                 # m, min distance between satellite centres of mass
S_SLACK_AFTER = 8          # count of taut -> slack switches after t_settle
S_SLACK_ALL = 9
S_LOCK_T = 10              # 3 values: time of the last reel stop (s), -1 if never
S_LOCKS = 13               # count of reel stops
S_UNLOCKS = 14             # count of reel restarts
S_WMAX = 15                # 1/s, max body rate magnitude
S_FIRST_SLACK_T = 16       # s, time of the first taut -> slack switch, -1 if never
S_LAST_SLACK_T = 17        # s, time of the last taut -> slack switch, -1 if never
# per tether / reel k (3 values each, index + k): stick-slip and what the reel mechanism must deliver
S_STOPS_K = 18             # count of stops of reel k (L' = 0, by L' <= 0 or on slack)
S_RESTARTS_K = 21          # count of restarts of reel k (T_k > U_k while stopped)
S_SLACK_K = 24             # count of taut -> slack switches of tether k
S_TMAX_K = 27              # N, peak tension T_k (4.2)
S_TMAX_T_K = 30            # s, time of that peak
S_UPUSH_MAX_K = 33         # N, peak pushing control force max(-U_k, 0) of (4.5) while reel k pays out
S_UBRAKE_MAX_K = 36        # N, peak braking control force max(U_k, 0) of (4.5) while reel k pays out
S_LDOT_MAX_K = 39          # m/s, peak payout rate L_k'
S_POWER_MAX_K = 42         # W, peak mechanical power |U_k L_k'| at the reel
S_FIRST_STOP_T = 45        # s, time of the first reel stop (any reel), -1 if never
S_LAST_RESTART_T = 46      # s, time of the last reel restart (any reel), -1 if never
# observe compares angles by their half-angle tangents u = tan(theta/2) (alpha_half_tans: no atan2 per step,
# u increases strictly with theta in [0, pi]) and converts u to rad only when an extreme moves; it keeps the
# u of the angle extremes above here (the extreme of |alpha_prev - pi/3| is reached at the largest or the
# smallest alpha_prev, whose u both are kept)
S_HT_ALPHA_MAX_ALL = 47    # u of S_ALPHA_MAX_ALL
S_HT_ALPHA_MAX_AFTER = 48  # u of S_ALPHA_MAX_AFTER
S_HT_APREV_MIN_ALL = 49    # u of the smallest alpha_k^(k-1) over the run
S_HT_APREV_MAX_ALL = 50    # u of the largest
S_HT_APREV_MIN_AFTER = 51  # the same after t_settle
S_HT_APREV_MAX_AFTER = 52
S_HT_WRAP_MAX_AFTER = 53   # u of S_WRAP_MAX_AFTER
N_STATS = 54
"""Length of the scalar statistics; per-output-interval extremes follow (S_EXT)."""

# ---- per-output-interval extremes (observe), after the scalars -----------------------------------
# The output grid t_0 < t_1 < ... < t_{n-1} is appended to params after the program table
# (out_grid_offset); an observation at t goes to the interval i with t_{i-1} < t <= t_i (i = 0: t <= t_0).
# stats[S_EXT + 2 (N_EXT_CH i + c)] is the minimum, the next entry the maximum, of channel c.  The angle
# channels (EXT_ALPHA .. N_EXT_CH - 1) are kept as half-angle tangents tan(theta/2) during the run; read the
# extremes with ext_extremes (N, rad).
S_EXT = N_STATS
EXT_T = 0                  # N, tension T_k (3 channels)
EXT_ALPHA = 3              # alpha_k (4.10): tan(alpha_k / 2) in stats, rad from ext_extremes
EXT_APREV = 6              # alpha_k^(k-1) (4.10), the same
N_EXT_CH = 9


@njit(**KERNEL)
def init_stats(stats):
    """Initial values of the running statistics (maxima at 0, minima at +inf)."""
    for i in range(N_STATS):
        stats[i] = 0.0
    stats[S_TMIN_AFTER] = np.inf
    stats[S_DMIN] = np.inf
    stats[S_HT_APREV_MIN_ALL] = np.inf
    stats[S_HT_APREV_MIN_AFTER] = np.inf
    for k in range(3):
        stats[S_LOCK_T + k] = -1.0
    stats[S_FIRST_SLACK_T] = -1.0
    stats[S_LAST_SLACK_T] = -1.0
    stats[S_FIRST_STOP_T] = -1.0
    stats[S_LAST_RESTART_T] = -1.0
    for k in range(3):
        stats[S_TMAX_T_K + k] = -1.0
    for i in range(S_EXT, stats.size - 1, 2):     # interval extremes: min +inf, max -inf
        stats[i] = np.inf
        stats[i + 1] = -np.inf


def ext_stats_size(n_grid):
    """Length of a stats array holding the scalars and the extremes of n_grid output intervals."""
    return S_EXT + 2 * N_EXT_CH * n_grid


def ext_extremes(stats, n_grid):
    """The per-output-interval extremes of stats (plain NumPy, after the run): float64[n_grid, N_EXT_CH, 2],
    [i, c, 0] the minimum and [i, c, 1] the maximum of channel c over interval i, tensions in N, angles in
    rad (converted from the half-angle tangents observe keeps, angle_of_half_tan); +inf / -inf where no
    step ended in the interval."""
    ext = np.array(stats[S_EXT:S_EXT + 2 * N_EXT_CH * n_grid], dtype=np.float64).reshape(n_grid, N_EXT_CH, 2)
    u = ext[:, EXT_ALPHA:, :]
    ext[:, EXT_ALPHA:, :] = np.where(np.isfinite(u), angle_of_half_tan.py_func(u), u)
    return ext


@njit(**KERNEL)
def out_grid_offset(params):
    """Index in params of n_grid (the output grid follows it), or -1 when params carry no grid."""
    o = P_TAB + 6 * int(params[P_TAB_N])
    if params.size <= o:
        return -1
    return o


@njit(**KERNEL)
def _out_interval(t, params, o, n):
    """Smallest i with t <= t_i on the grid params[o+1 : o+1+n] (n - 1 beyond its end)."""
    lo = 0
    hi = n - 1
    if t > params[o + 1 + hi]:
        return hi
    while lo < hi:
        mid = (lo + hi) // 2
        if params[o + 1 + mid] < t:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(inline="always", **KERNEL)
def _out_interval_cursor(t, params, o, n, work):
    """_out_interval (the same i) from a running index: observations come in time order, so the
    interval of the previous call, kept in work[W_OUT_CURSOR], or the next one is the answer on almost
    every call, without the binary search over the grid.  The kept value is only a hint (work is scratch:
    uninitialised at the start of a run): it is used only where it satisfies t_{i-1} < t <= t_i
    (i = n - 1: t_{n-2} < t), which defines _out_interval's answer uniquely; otherwise the binary search."""
    c = work[W_OUT_CURSOR]
    if c >= 0.0 and c <= n - 1:
        i = int(c)
        g0 = o + 1
        if i == 0 or t > params[g0 + i - 1]:
            if i < n - 1 and t > params[g0 + i]:
                i += 1                          # one boundary crossed since the previous call
                if i < n - 1 and t > params[g0 + i]:
                    i = _out_interval(t, params, o, n)
            work[W_OUT_CURSOR] = i
            return i
    i = _out_interval(t, params, o, n)
    work[W_OUT_CURSOR] = i
    return i


@njit(**KERNEL)
def _ext_put(stats, base, c, v):
    i = base + 2 * c
    if v < stats[i]:
        stats[i] = v
    if v > stats[i + 1]:
        stats[i + 1] = v


@njit(**KERNEL)
def program_segment(t, params):
    """Where t falls in the nominal program table: (a, u, hold) with a the params index of its row and
    u in [0, 1) the fraction of the row step; hold: t is outside the table and row a's values are held.
    One division per time, shared by the three tethers (program_at)."""
    n = int(params[P_TAB_N])
    s = (t - params[P_TAB_T0]) / params[P_TAB_DT]
    if s <= 0.0:
        return P_TAB, 0.0, True
    if s >= n - 1:
        return P_TAB + 6 * (n - 1), 0.0, True
    i = int(s)
    if i > n - 2:
        i = n - 2
    return P_TAB + 6 * i, s - i, False


@njit(**KERNEL)
def program_at(a, u, hold, params, k):
    """Nominal l_k (m) and l_k' (m/s) on the segment (a, u, hold) of program_segment: l is a cubic
    Hermite interpolant of the tabulated l, l' (C1 in time); l' is linear; outside the table the end
    values are held."""
    if hold:
        return params[a + k], params[a + 3 + k]
    dt = params[P_TAB_DT]
    l0 = params[a + k]
    d0 = params[a + 3 + k]
    l1 = params[a + 6 + k]
    d1 = params[a + 9 + k]
    u2 = u * u
    u3 = u2 * u
    l = (2 * u3 - 3 * u2 + 1) * l0 + (u3 - 2 * u2 + u) * dt * d0 + (-2 * u3 + 3 * u2) * l1 + (u3 - u2) * dt * d1
    return l, d0 + u * (d1 - d0)


@njit(**KERNEL)
def nominal_program(t, params, k):
    """Nominal l_k(t) (m) and l_k'(t) (m/s) interpolated from the program table (for (4.5)).

    l is a cubic Hermite interpolant of the tabulated l, l' (C1 in time); l' is linear.
    Outside the table the end values are held.
    """
    a, u, hold = program_segment(t, params)
    return program_at(a, u, hold, params, k)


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


@njit(**KERNEL)
def _mat_vec(y, e_off, a0, a1, a2, out, o):
    """out[o:o+3] = E a for the row-major DCM stored at y[e_off:e_off+9]."""
    out[o] = y[e_off] * a0 + y[e_off + 1] * a1 + y[e_off + 2] * a2
    out[o + 1] = y[e_off + 3] * a0 + y[e_off + 4] * a1 + y[e_off + 5] * a2
    out[o + 2] = y[e_off + 6] * a0 + y[e_off + 7] * a1 + y[e_off + 8] * a2


@njit(**KERNEL)
def tether_geometry(y, params, work):
    """Attachment points in inertial axes and the tether vectors Delta r_k (4.3) into work:
    W_FRONT front attachments r_{k,k+1} (inertial, relative to CM k), W_BACK back attachments
    r_{k,k-1}, W_DR Delta r_k, W_LEN |Delta r_k|."""
    for k in range(3):
        eo = SAT_STRIDE * k + OFF_E
        _mat_vec(y, eo, params[P_AFRONT + 3 * k], params[P_AFRONT + 3 * k + 1], params[P_AFRONT + 3 * k + 2],
                 work, W_FRONT + 3 * k)
        _mat_vec(y, eo, params[P_ABACK + 3 * k], params[P_ABACK + 3 * k + 1], params[P_ABACK + 3 * k + 2],
                 work, W_BACK + 3 * k)
    for k in range(3):
        _tether_vector(k, y, work)


@njit(**KERNEL)
def _tether_vector(k, y, work):
    """Delta r_k and |Delta r_k| from the attachments already in work."""
    j = (k + 1) % 3
    ok = SAT_STRIDE * k
    oj = SAT_STRIDE * j
    s = 0.0
    for c in range(3):
        d = (y[oj + c] + work[W_BACK + 3 * j + c]) - (y[ok + c] + work[W_FRONT + 3 * k + c])
        work[W_DR + 3 * k + c] = d
        s += d * d
    work[W_LEN + k] = math.sqrt(s)


@njit(**KERNEL)
def tether_geometry_one(k, y, params, work):
    """tether_geometry for tether k alone (front attachment of k, back attachment of k+1, Delta r_k);
    the other tethers' entries in work are left as they were."""
    j = (k + 1) % 3
    _mat_vec(y, SAT_STRIDE * k + OFF_E, params[P_AFRONT + 3 * k], params[P_AFRONT + 3 * k + 1],
             params[P_AFRONT + 3 * k + 2], work, W_FRONT + 3 * k)
    _mat_vec(y, SAT_STRIDE * j + OFF_E, params[P_ABACK + 3 * j], params[P_ABACK + 3 * j + 1],
             params[P_ABACK + 3 * j + 2], work, W_BACK + 3 * j)
    _tether_vector(k, y, work)


@njit(**KERNEL)
def stretch_rate(k, y, work):
    """d|Delta r_k|/dt, m/s: Delta r_k . (v_back - v_front) / |Delta r_k| with the attachment-point
    velocities v_k + (E_k w_k) x r_{k,k+1} and v_{k+1} + (E_{k+1} w_{k+1}) x r_{k+1,k} ((4.3)
    differentiated; the reference orbit's velocity cancels in the difference).  Requires
    tether_geometry(y) in work."""
    j = (k + 1) % 3
    ok = SAT_STRIDE * k
    oj = SAT_STRIDE * j
    ek = ok + OFF_E
    ej = oj + OFF_E
    wk0 = y[ek] * y[ok + OFF_W] + y[ek + 1] * y[ok + OFF_W + 1] + y[ek + 2] * y[ok + OFF_W + 2]
    wk1 = y[ek + 3] * y[ok + OFF_W] + y[ek + 4] * y[ok + OFF_W + 1] + y[ek + 5] * y[ok + OFF_W + 2]
    wk2 = y[ek + 6] * y[ok + OFF_W] + y[ek + 7] * y[ok + OFF_W + 1] + y[ek + 8] * y[ok + OFF_W + 2]
    wj0 = y[ej] * y[oj + OFF_W] + y[ej + 1] * y[oj + OFF_W + 1] + y[ej + 2] * y[oj + OFF_W + 2]
    wj1 = y[ej + 3] * y[oj + OFF_W] + y[ej + 4] * y[oj + OFF_W + 1] + y[ej + 5] * y[oj + OFF_W + 2]
    wj2 = y[ej + 6] * y[oj + OFF_W] + y[ej + 7] * y[oj + OFF_W + 1] + y[ej + 8] * y[oj + OFF_W + 2]
    fx = work[W_FRONT + 3 * k]
    fy = work[W_FRONT + 3 * k + 1]
    fz = work[W_FRONT + 3 * k + 2]
    bx = work[W_BACK + 3 * j]
    by = work[W_BACK + 3 * j + 1]
    bz = work[W_BACK + 3 * j + 2]
    dvx = (y[oj + OFF_V] + wj1 * bz - wj2 * by) - (y[ok + OFF_V] + wk1 * fz - wk2 * fy)
    dvy = (y[oj + OFF_V + 1] + wj2 * bx - wj0 * bz) - (y[ok + OFF_V + 1] + wk2 * fx - wk0 * fz)
    dvz = (y[oj + OFF_V + 2] + wj0 * by - wj1 * bx) - (y[ok + OFF_V + 2] + wk0 * fy - wk1 * fx)
    return (work[W_DR + 3 * k] * dvx + work[W_DR + 3 * k + 1] * dvy + work[W_DR + 3 * k + 2] * dvz) / work[W_LEN + k]


@njit(**KERNEL)
def tension_taut(k, y, params, work):
    """Tension of taut tether k, N: (4.2) T = C_s eps with the strain eps = (|Delta r_k| - L_k) / L_k, plus,
    with params[P_CD] = c_d > 0, the Kelvin-Voigt material damping c_d eps' (docs/MODEL.md D16), where
    eps' = (|Delta r_k|' L_k - |Delta r_k| L_k') / L_k^2, clipped at 0 (a tether cannot push).  c_d = 0
    (the paper) is exactly the elastic (4.2), which may be slightly negative inside the hysteresis band.
    Requires tether_geometry(y) in work."""
    o = OFF_REEL + 2 * k
    L = y[o]
    s = work[W_LEN + k]
    T = params[P_CS] * (s - L) / L
    cd = params[P_CD]
    if cd != 0.0:
        T += cd * (stretch_rate(k, y, work) * L - s * y[o + 1]) / (L * L)
        if T < 0.0:
            T = 0.0
    return T


@njit(**KERNEL)
def tension(k, y, modes, params, work):
    """Tension T_k in the mode held for the step (N): tension_taut while taut (slightly negative inside the
    hysteresis band without damping), exactly 0 while slack."""
    if modes[MODE_TAUT + k] == 0:
        return 0.0
    return tension_taut(k, y, params, work)


@njit(**KERNEL)
def control_force(k, t, y, params):
    """Reel control force U_k of (4.5), N, on the nominal program l_k(t), l_k'(t), saturated to
    params[P_UMIN] <= U_k <= params[P_UMAX] (docs/MODEL.md D12): every real mechanism saturates.

    U_k > 0 brakes the pay-out, U_k < 0 pushes tether out.  The paper's (4.5) is the limits
    (-inf, +inf), which leave U_k unchanged bit for bit; P_UMIN = 0 is a pure brake that "only brakes
    the tether" (section 4, D10)."""
    a, u, hold = program_segment(t, params)
    return control_force_at(k, a, u, hold, y, params)


@njit(**KERNEL)
def control_force_at(k, a, u, hold, y, params):
    """control_force on the program segment (a, u, hold) = program_segment(t, params) (computed once
    per time for the three reels)."""
    l, ld = program_at(a, u, hold, params, k)
    U = params[P_PG] * (y[OFF_REEL + 2 * k] - l) + params[P_WG] * (y[OFF_REEL + 2 * k + 1] - ld)
    if U < params[P_UMIN]:
        return params[P_UMIN]
    if U > params[P_UMAX]:
        return params[P_UMAX]
    return U


@njit(**KERNEL)
def geo_rhs(t, y, modes, params, dydt, work):
    """Right-hand side of (4.1), (4.4)-(4.8) in Encke form.  Fills dydt (N_STATE,).

    work: float64 scratch of at least 60 entries (no allocation in the hot loop).
    """
    tether_geometry(y, params, work)
    # forces (inertial) on each CM in work[W_FORCE:], torques (inertial) in work[W_TORQUE:]
    for i in range(W_FORCE, W_TORQUE + 9):
        work[i] = 0.0
    seg = False                 # program_segment(t) computed (once, for the first reel paying out)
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
        sq = opq * math.sqrt(opq)              # (1+q)^(3/2) = (r/R0)^3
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


@njit(**KERNEL)
def geo_events(t, y, modes, params, g, work, fresh=False):
    """Event functions (fire when g goes from > 0 to <= 0); inactive ones are +1.
    fresh: work already holds tether_geometry(y) (left there by geo_rhs/geo_events/geo_observe)."""
    if not fresh:
        tether_geometry(y, params, work)
    seg = False                 # program_segment(t) computed (once, for the first stopped taut reel)
    pa = P_TAB
    pu = 0.0
    ph = True
    for k in range(3):
        o = OFF_REEL + 2 * k
        stretch = work[W_LEN + k] - y[o]
        taut = modes[MODE_TAUT + k] == 1
        g[k] = stretch + EV_EPS_STRETCH_M if taut else -stretch + EV_EPS_STRETCH_M
        if modes[MODE_REEL_FREE + k] == 1:
            g[3 + k] = y[o + 1] + EV_EPS_RATE_MPS
            g[6 + k] = 1.0
        else:
            g[3 + k] = 1.0
            if taut:
                T = tension_taut(k, y, params, work)
                if not seg:
                    pa, pu, ph = program_segment(t, params)
                    seg = True
                g[6 + k] = control_force_at(k, pa, pu, ph, y, params) - T + EV_EPS_FORCE_N
            else:
                g[6 + k] = 1.0


@njit(**KERNEL)
def _g_taut(k, y, modes, params, work):
    """Event k: taut -> slack (stretch + eps) or slack -> taut (-stretch + eps), m."""
    stretch = work[W_LEN + k] - y[OFF_REEL + 2 * k]
    if modes[MODE_TAUT + k] == 1:
        return stretch + EV_EPS_STRETCH_M
    return -stretch + EV_EPS_STRETCH_M


@njit(**KERNEL)
def _g_stop(k, y, modes):
    """Event 3 + k: a paying-out reel stops (L' + eps), m/s; +1 when the reel is stopped."""
    if modes[MODE_REEL_FREE + k] == 1:
        return y[OFF_REEL + 2 * k + 1] + EV_EPS_RATE_MPS
    return 1.0


@njit(**KERNEL)
def _g_restart(k, t, y, modes, params, work):
    """Event 6 + k: a stopped reel of a taut tether restarts (U - T + eps), N; +1 otherwise."""
    if modes[MODE_REEL_FREE + k] == 1 or modes[MODE_TAUT + k] == 0:
        return 1.0
    T = tension_taut(k, y, params, work)
    return control_force(k, t, y, params) - T + EV_EPS_FORCE_N


@njit(**KERNEL)
def geo_event_one(j, t, y, modes, params, work):
    """Event function j alone (the root finder's iterations): only tether j mod 3's geometry."""
    k = j % 3
    if j >= 3 and j < 6:
        return _g_stop(k, y, modes)
    if j >= 6 and (modes[MODE_REEL_FREE + k] == 1 or modes[MODE_TAUT + k] == 0):
        return 1.0
    tether_geometry_one(k, y, params, work)
    if j < 3:
        return _g_taut(k, y, modes, params, work)
    return _g_restart(k, t, y, modes, params, work)


@njit(**KERNEL)
def geo_on_event(j, t, y, modes, params, stats, work):
    """Apply event j: taut/slack switch (and the brake-only stop on slack, section 4), reel stop
    (L' = L'' = 0) or restart."""
    if j < 3:
        k = j
        if modes[MODE_TAUT + k] == 1:
            modes[MODE_TAUT + k] = 0
            stats[S_SLACK_ALL] += 1.0
            stats[S_SLACK_K + k] += 1.0
            if stats[S_FIRST_SLACK_T] < 0.0:
                stats[S_FIRST_SLACK_T] = t
            stats[S_LAST_SLACK_T] = t
            if t >= params[P_TSETTLE]:
                stats[S_SLACK_AFTER] += 1.0
            if modes[MODE_REEL_FREE + k] == 1 and params[P_STOPSLACK] != 0.0:   # "if T_k <= 0 ... stops"
                modes[MODE_REEL_FREE + k] = 0
                y[OFF_REEL + 2 * k + 1] = 0.0
                _count_stop(k, t, stats)
                tether_geometry(y, params, work)
                if (params[P_STOPSLACK] != STOPSLACK_TWO_EVENTS
                        and stretch_rate(k, y, work) * EV_ONE_CYCLE_MAX_S > 2.0 * EV_EPS_STRETCH_M):
                    _retaut_at_once(k, t, y, modes, params, stats, work)
        else:
            modes[MODE_TAUT + k] = 1
            if modes[MODE_REEL_FREE + k] == 0:
                tether_geometry(y, params, work)
                _restart_if_pulled(k, t, y, modes, params, stats, work)
    elif j < 6:
        k = j - 3
        modes[MODE_REEL_FREE + k] = 0
        y[OFF_REEL + 2 * k + 1] = 0.0
        _count_stop(k, t, stats)
    else:
        k = j - 6
        modes[MODE_REEL_FREE + k] = 1
        y[OFF_REEL + 2 * k + 1] = 0.0
        _count_restart(k, t, stats)


@njit(**KERNEL)
def _restart_if_pulled(k, t, y, modes, params, stats, work):
    """A stopped reel k of a taut tether restarts at once when its tension exceeds the control force,
    T_k - U_k > EV_EPS_FORCE_N (section 4; the restart event's condition).  Requires tether_geometry(y)."""
    T = tension_taut(k, y, params, work)
    if T - control_force(k, t, y, params) > EV_EPS_FORCE_N:
        modes[MODE_REEL_FREE + k] = 1
        _count_restart(k, t, stats)


@njit(**KERNEL)
def _retaut_at_once(k, t, y, modes, params, stats, work):
    """One event per stick-slip cycle (docs/MODEL.md D18): tether k went slack (stretch -EV_EPS_STRETCH_M)
    and the slack stopped its reel, and its ends still separate, at d|Delta r_k|/dt > 0 so fast that it
    would be taut again (stretch +EV_EPS_STRETCH_M) within EV_ONE_CYCLE_MAX_S.  Instead of a slack mode
    of ~1e-9 s and a second located event (the taut switch), the tether stays taut and that slack
    interval's only lasting effect, the stretch's rise by 2 EV_EPS_STRETCH_M, is applied to the length:
    L_k = |Delta r_k| - EV_EPS_STRETCH_M, the state at which the taut event would have fired (a jump of
    2e-9 m; the satellites' free flight over the skipped <= 1e-6 s is not flown).  The slack switch was
    counted; the taut switch's restart rule follows.  The slack event's g is then +2 EV_EPS_STRETCH_M,
    changed by the handler, so the integrator re-arms it: the next slack is located, never skipped.
    Requires tether_geometry(y)."""
    modes[MODE_TAUT + k] = 1
    y[OFF_REEL + 2 * k] = work[W_LEN + k] - EV_EPS_STRETCH_M
    _restart_if_pulled(k, t, y, modes, params, stats, work)


@njit(**KERNEL)
def _count_stop(k, t, stats):
    """Statistics of a stop of reel k at t."""
    stats[S_LOCK_T + k] = t
    stats[S_LOCKS] += 1.0
    stats[S_STOPS_K + k] += 1.0
    if stats[S_FIRST_STOP_T] < 0.0:
        stats[S_FIRST_STOP_T] = t


@njit(**KERNEL)
def _count_restart(k, t, stats):
    """Statistics of a restart of reel k at t (a stop followed by a restart is one stick-slip cycle)."""
    stats[S_UNLOCKS] += 1.0
    stats[S_RESTARTS_K + k] += 1.0
    stats[S_LAST_RESTART_T] = t


@njit(**KERNEL)
def geo_on_stop(i, t, y, modes, params):
    """Stop 0 is the engine cut-off t_e (3.2)."""
    if i == 0:
        modes[MODE_THRUST] = 0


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
    second order; tests/test_geocentric.py.)  u increases with theta, so angles are compared by their u;
    theta = angle_of_half_tan(u).  Exactly opposite vectors give HALF_TAN_PI, a zero vector 0 (as
    atan2(0, 0)), a NaN component NaN."""
    return _half_tan_normed(ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az),
                            bx, by, bz, math.sqrt(bx * bx + by * by + bz * bz))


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
        return HALF_TAN_PI              # |sum| = 0: opposite
    if dd == 0.0:
        return 0.0                      # 0 / 0: a zero vector
    return u


@njit(**KERNEL)
def angle_of_half_tan(u):
    """theta = 2 atan(u) in [0, pi] (rad) from u = tan(theta/2) (_half_tan); works on NumPy arrays through
    .py_func (ext_extremes)."""
    return 2.0 * np.arctan(u)


@njit(inline="always", **KERNEL)
def alpha_half_tans(y, params, work, out, wrap=True):
    """The angles of (4.10) as half-angle tangents tan(theta/2) (_half_tan): out[k] of alpha_k (between
    Delta r_k and e_xk), out[3+k] of alpha_k^(k-1) (between Delta r'_{k-1} = -Delta r_{k-1} and e_xk),
    out[6+k] of the angle between Delta r'_{k-1} and the outward normal of the sphere at the back attachment
    of k (only with wrap).  Requires tether_geometry(y) in work (|Delta r_k| is its W_LEN, the same
    square root of the same sum that _half_tan would take)."""
    for k in range(3):
        eo = SAT_STRIDE * k + OFF_E
        ex0 = y[eo]
        ex1 = y[eo + 3]
        ex2 = y[eo + 6]
        ne = math.sqrt(ex0 * ex0 + ex1 * ex1 + ex2 * ex2)
        out[k] = _half_tan_normed(work[W_DR + 3 * k], work[W_DR + 3 * k + 1], work[W_DR + 3 * k + 2],
                                  work[W_LEN + k], ex0, ex1, ex2, ne)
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
    """The angles of alpha_half_tans in rad: out[k] = alpha_k, out[3+k] = alpha_k^(k-1), out[6+k] (only
    with wrap) the angle to the outward normal at the back attachment (4.10).  Requires tether_geometry(y)
    in work."""
    alpha_half_tans(y, params, work, out, wrap)
    for i in range(9 if wrap else 6):
        out[i] = angle_of_half_tan(out[i])


@njit(inline="always", **KERNEL)
def _max_angle(stats, u, i_u, i_rad):
    """stats[i_rad] = the largest angle (rad) seen, kept with its half-angle tangent stats[i_u]; u: the new
    one's."""
    if u > stats[i_u]:
        stats[i_u] = u
        stats[i_rad] = angle_of_half_tan(u)


@njit(inline="always", **KERNEL)
def _max_deviation(stats, u, i_min, i_max, i_dev, ref):
    """stats[i_dev] = max |theta - ref| (rad) over the angles seen: reached at the largest or the smallest
    theta, whose half-angle tangents stats[i_max], stats[i_min] keep; u: the new angle's."""
    if u > stats[i_max]:
        stats[i_max] = u
        d = angle_of_half_tan(u) - ref
        if d > stats[i_dev]:
            stats[i_dev] = d
    if u < stats[i_min]:
        stats[i_min] = u
        d = ref - angle_of_half_tan(u)
        if d > stats[i_dev]:
            stats[i_dev] = d


@njit(**KERNEL)
def grid_channels(y_out, params, n_hat_orbit, work, ang, side, tension, omega, omega_rel):
    """Derived channels on the output grid, one call for all rows: for every row i of y_out whose entries
    are all finite, ang[i] = the nine angles of alpha_angles (rad), side[i] = |Delta r_k| (m),
    tension[i] = tension_taut where |Delta r_k| > L_k, else 0 (N, (4.2) as if taut), omega[i], omega_rel[i] =
    formation_spin (1/s).  Other rows are left as they are.  work: scratch (N_WORK)."""
    n = y_out.shape[1]
    for i in range(y_out.shape[0]):
        y = y_out[i]
        finite = True
        for j in range(n):
            if not math.isfinite(y[j]):
                finite = False
                break
        if not finite:
            continue
        tether_geometry(y, params, work)
        alpha_angles(y, params, work, ang[i], True)
        for k in range(3):
            s = work[W_LEN + k]
            L = y[OFF_REEL + 2 * k]
            side[i, k] = s
            tension[i, k] = tension_taut(k, y, params, work) if s > L else 0.0
        w, w_rel = formation_spin(y, params, n_hat_orbit)
        omega[i] = w
        omega_rel[i] = w_rel


@njit(**KERNEL)
def geo_observe(t, y, modes, params, stats, work, fresh=False):
    """Update the running statistics after an accepted step (maxima of alpha, tension extrema, ...),
    the reel demand of (4.5) while a reel pays out, and the extremes of the current output interval
    when params carry an output grid and stats has room for it (ext_stats_size).  Angles are compared by
    their half-angle tangents (alpha_half_tans, the S_HT_* entries): one atan only where an angle extreme
    moves, instead of nine atan2 per step (docs/MODEL.md "Cost").
    fresh: work already holds tether_geometry(y)."""
    if not fresh:
        tether_geometry(y, params, work)
    after = t >= params[P_TSETTLE]
    alpha_half_tans(y, params, work, work[W_ANGLES:W_ANGLES + 9], after)    # wrap angles: after t_settle only
    ext = -1
    og = out_grid_offset(params)
    if og >= 0:
        n_grid = int(params[og])
        if n_grid > 0 and stats.size >= S_EXT + 2 * N_EXT_CH * n_grid:
            ext = S_EXT + 2 * N_EXT_CH * _out_interval_cursor(t, params, og, n_grid, work)
    seg = False                 # program_segment(t) computed (once, for the first reel paying out)
    pa = P_TAB
    pu = 0.0
    ph = True
    for k in range(3):
        a = work[W_ALPHA + k]                   # half-angle tangents (alpha_half_tans)
        ap = work[W_ALPHA_PREV + k]
        _max_angle(stats, a, S_HT_ALPHA_MAX_ALL, S_ALPHA_MAX_ALL)
        _max_deviation(stats, ap, S_HT_APREV_MIN_ALL, S_HT_APREV_MAX_ALL, S_APREV_DEV_MAX_ALL, math.pi / 3)
        T = tension(k, y, modes, params, work)
        if T < 0.0:
            T = 0.0
        if T > stats[S_TMAX]:
            stats[S_TMAX] = T
        if T > stats[S_TMAX_K + k]:
            stats[S_TMAX_K + k] = T
            stats[S_TMAX_T_K + k] = t
        if ext >= 0:
            _ext_put(stats, ext, EXT_T + k, T)
            _ext_put(stats, ext, EXT_ALPHA + k, a)
            _ext_put(stats, ext, EXT_APREV + k, ap)
        if modes[MODE_REEL_FREE + k] == 1:
            if not seg:
                pa, pu, ph = program_segment(t, params)
                seg = True
            U = control_force_at(k, pa, pu, ph, y, params)
            ld = y[OFF_REEL + 2 * k + 1]
            if -U > stats[S_UPUSH_MAX_K + k]:
                stats[S_UPUSH_MAX_K + k] = -U
            if U > stats[S_UBRAKE_MAX_K + k]:
                stats[S_UBRAKE_MAX_K + k] = U
            if ld > stats[S_LDOT_MAX_K + k]:
                stats[S_LDOT_MAX_K + k] = ld
            pw = abs(U * ld)
            if pw > stats[S_POWER_MAX_K + k]:
                stats[S_POWER_MAX_K + k] = pw
        if after:
            _max_angle(stats, a, S_HT_ALPHA_MAX_AFTER, S_ALPHA_MAX_AFTER)
            _max_deviation(stats, ap, S_HT_APREV_MIN_AFTER, S_HT_APREV_MAX_AFTER, S_APREV_DEV_MAX_AFTER,
                           math.pi / 3)
            _max_angle(stats, max(a, work[W_WRAP + k]), S_HT_WRAP_MAX_AFTER, S_WRAP_MAX_AFTER)
            if T < stats[S_TMIN_AFTER]:
                stats[S_TMIN_AFTER] = T
        j = (k + 1) % 3
        d = 0.0
        for c in range(3):
            dd = y[SAT_STRIDE * j + c] - y[SAT_STRIDE * k + c]
            d += dd * dd
        d = math.sqrt(d)
        if d < stats[S_DMIN]:
            stats[S_DMIN] = d
        wo = SAT_STRIDE * k + OFF_W
        wm = math.sqrt(y[wo] ** 2 + y[wo + 1] ** 2 + y[wo + 2] ** 2)
        if wm > stats[S_WMAX]:
            stats[S_WMAX] = wm


# ---- peaks located on the dense output (dopri5._refine_peaks) ---------------------------------------
# The quantities whose maxima the statistics keep, each as a smooth function q of the state whose maximum
# inside a step the driver locates (q' = 0 on the step's dense output) where q' changes sign from + to -
# over the step and the tangent lines at its two ends allow a value above the statistic's current one
# (geo_peak_threshold); observe is then called on the located state.  Angles as q = -cos(theta) (max of
# theta) or q = +cos (min), the body rate as |w|^2 / 2.
PK_T = 0             # 3 values: T_k (4.2), N (0 while slack)
PK_ALPHA = 3         # 3 values: -cos alpha_k
PK_APREV_MAX = 6     # 3 values: -cos alpha_k^(k-1) (its largest value)
PK_APREV_MIN = 9     # 3 values: +cos alpha_k^(k-1) (its smallest value)
PK_WRAP = 12         # 3 values: -cos of the angle to the outward normal at the back attachment
PK_W = 15            # 3 values: |w_k|^2 / 2, 1/s^2
N_PEAKS = 18


@njit(inline="always", **KERNEL)
def _cos_rate(ax, ay, az, inv_a, a_da, dax, day, daz, bx, by, bz, dbx, dby, dbz):
    """(cos theta, d cos theta / dt) of the angle between a (1/|a| = inv_a, a . da/dt = a_da, rate da) and a
    unit vector b (rate db: b is a DCM column or a fixed combination of two, unit to the DCM's
    orthonormality, 1e-13)."""
    c = (ax * bx + ay * by + az * bz) * inv_a
    dc = (dax * bx + day * by + daz * bz + ax * dbx + ay * dby + az * dbz) * inv_a - c * a_da * inv_a * inv_a
    return c, dc


@njit(**KERNEL)
def _ddot_attachment(y, f, eo, wo, a0, a1, a2):
    """d^2/dt^2 of E a (a fixed in body axes): dE/dt (w x a) + E (dw/dt x a), dE/dt = E [w]x, from y and
    f = dy/dt."""
    w0 = y[wo]
    w1 = y[wo + 1]
    w2 = y[wo + 2]
    c0 = w1 * a2 - w2 * a1
    c1 = w2 * a0 - w0 * a2
    c2 = w0 * a1 - w1 * a0
    d0 = f[wo + 1] * a2 - f[wo + 2] * a1
    d1 = f[wo + 2] * a0 - f[wo] * a2
    d2 = f[wo] * a1 - f[wo + 1] * a0
    r0 = f[eo] * c0 + f[eo + 1] * c1 + f[eo + 2] * c2 + y[eo] * d0 + y[eo + 1] * d1 + y[eo + 2] * d2
    r1 = f[eo + 3] * c0 + f[eo + 4] * c1 + f[eo + 5] * c2 + y[eo + 3] * d0 + y[eo + 4] * d1 + y[eo + 5] * d2
    r2 = f[eo + 6] * c0 + f[eo + 7] * c1 + f[eo + 8] * c2 + y[eo + 6] * d0 + y[eo + 7] * d1 + y[eo + 8] * d2
    return r0, r1, r2


@njit(**KERNEL)
def _damped_tension_rate(k, y, f, params, work, s_k, ln, L, iL):
    """(T_k, dT_k/dt) of the Kelvin-Voigt tension T = C_s eps + c_d eps' (tension_taut, D16) with
    eps = |Delta r_k| / L - 1: eps'' from |Delta r_k|'' = (|Delta r_k'|^2 + Delta r_k . Delta r_k'' - |Delta r_k|'^2)
    / |Delta r_k| (Delta r_k'' from the accelerations and dw/dt in f) and L'' = f of L'; (0, 0) where the
    tension is clipped at 0.  s_k = Delta r_k . Delta r_k', ln = |Delta r_k|, L = L_k, iL = 1 / L."""
    j = (k + 1) % 3
    ok = SAT_STRIDE * k
    oj = SAT_STRIDE * j
    o = OFF_REEL + 2 * k
    fb0, fb1, fb2 = _ddot_attachment(y, f, ok + OFF_E, ok + OFF_W, params[P_AFRONT + 3 * k],
                                     params[P_AFRONT + 3 * k + 1], params[P_AFRONT + 3 * k + 2])
    bb0, bb1, bb2 = _ddot_attachment(y, f, oj + OFF_E, oj + OFF_W, params[P_ABACK + 3 * j],
                                     params[P_ABACK + 3 * j + 1], params[P_ABACK + 3 * j + 2])
    dd0 = (f[oj + OFF_V] + bb0) - (f[ok + OFF_V] + fb0)
    dd1 = (f[oj + OFF_V + 1] + bb1) - (f[ok + OFF_V + 1] + fb1)
    dd2 = (f[oj + OFF_V + 2] + bb2) - (f[ok + OFF_V + 2] + fb2)
    v0 = work[W_DDR + 3 * k]
    v1 = work[W_DDR + 3 * k + 1]
    v2 = work[W_DDR + 3 * k + 2]
    sd = s_k / ln
    sdd = (v0 * v0 + v1 * v1 + v2 * v2 + work[W_DR + 3 * k] * dd0 + work[W_DR + 3 * k + 1] * dd1
           + work[W_DR + 3 * k + 2] * dd2 - sd * sd) / ln
    Ld = f[o]
    Ldd = f[o + 1]
    ed = (sd * L - ln * Ld) * iL * iL
    edd = (sdd * L - ln * Ldd) * iL * iL - 2.0 * Ld * ed * iL
    T = params[P_CS] * (ln - L) * iL + params[P_CD] * ed
    if T < 0.0:
        return 0.0, 0.0
    return T, params[P_CS] * ed + params[P_CD] * edd


PK_PART_ALL = 0
PK_PART_HANDLED = 1
"""geo_peak_rates' ``part``: all quantities, or only those an event handler changes at the same state (the
tensions: a mode switch, L' = 0; the body rates' derivatives: the tension torques); the angles depend on the
positions, velocities and DCMs only, which no handler changes."""


@njit(**KERNEL)
def geo_peak_rates(t, y, f, modes, params, work, q, dq, fresh=False, part=PK_PART_ALL):
    """The N_PEAKS quantities of the PK_* layout at (t, y) and their time derivatives along f = dy/dt (in the
    modes held for the step): q[i], dq[i].  The tether vectors are linear in (rho, E), so their rates are
    the same expression on f (velocities, dE/dt): d(Delta r_k)/dt into work[W_DDR].  fresh: work already
    holds tether_geometry(y).  part = PK_PART_HANDLED: only the tensions and the body rates (q, dq hold the
    others' values at this state before the handlers).  The wrap angles only after t_settle (0 before)."""
    if not fresh:
        tether_geometry(y, params, work)
    for k in range(3):
        j = (k + 1) % 3
        ek = SAT_STRIDE * k + OFF_E
        ej = SAT_STRIDE * j + OFF_E
        fa0 = params[P_AFRONT + 3 * k]
        fa1 = params[P_AFRONT + 3 * k + 1]
        fa2 = params[P_AFRONT + 3 * k + 2]
        ba0 = params[P_ABACK + 3 * j]
        ba1 = params[P_ABACK + 3 * j + 1]
        ba2 = params[P_ABACK + 3 * j + 2]
        for c in range(3):
            dback = f[ej + 3 * c] * ba0 + f[ej + 3 * c + 1] * ba1 + f[ej + 3 * c + 2] * ba2
            dfront = f[ek + 3 * c] * fa0 + f[ek + 3 * c + 1] * fa1 + f[ek + 3 * c + 2] * fa2
            work[W_DDR + 3 * k + c] = (f[SAT_STRIDE * j + c] + dback) - (f[SAT_STRIDE * k + c] + dfront)
        work[W_ILEN + k] = 1.0 / work[W_LEN + k]
    cs = params[P_CS]
    cd = params[P_CD]
    wrap = t >= params[P_TSETTLE]
    for k in range(3):
        o = OFF_REEL + 2 * k
        ln = work[W_LEN + k]
        if modes[MODE_TAUT + k] == 1:
            s_k = (work[W_DR + 3 * k] * work[W_DDR + 3 * k] + work[W_DR + 3 * k + 1] * work[W_DDR + 3 * k + 1]
                   + work[W_DR + 3 * k + 2] * work[W_DDR + 3 * k + 2])
            L = y[o]
            iL = 1.0 / L
            if cd == 0.0:
                q[PK_T + k] = cs * (ln - L) * iL
                dq[PK_T + k] = cs * (s_k * work[W_ILEN + k] - ln * f[o] * iL) * iL
            else:
                q[PK_T + k], dq[PK_T + k] = _damped_tension_rate(k, y, f, params, work, s_k, ln, L, iL)
        else:
            q[PK_T + k] = 0.0
            dq[PK_T + k] = 0.0
        wo = SAT_STRIDE * k + OFF_W
        q[PK_W + k] = 0.5 * (y[wo] * y[wo] + y[wo + 1] * y[wo + 1] + y[wo + 2] * y[wo + 2])
        dq[PK_W + k] = y[wo] * f[wo] + y[wo + 1] * f[wo + 1] + y[wo + 2] * f[wo + 2]
    if part == PK_PART_HANDLED:
        return
    for k in range(3):
        eo = SAT_STRIDE * k + OFF_E
        bx = y[eo]
        by = y[eo + 3]
        bz = y[eo + 6]
        dbx = f[eo]
        dby = f[eo + 3]
        dbz = f[eo + 6]
        dx = work[W_DR + 3 * k]
        dy = work[W_DR + 3 * k + 1]
        dz = work[W_DR + 3 * k + 2]
        ddx = work[W_DDR + 3 * k]
        ddy = work[W_DDR + 3 * k + 1]
        ddz = work[W_DDR + 3 * k + 2]
        c, dc = _cos_rate(dx, dy, dz, work[W_ILEN + k], dx * ddx + dy * ddy + dz * ddz, ddx, ddy, ddz,
                          bx, by, bz, dbx, dby, dbz)
        q[PK_ALPHA + k] = -c
        dq[PK_ALPHA + k] = -dc
        p = (k + 2) % 3
        ax = -work[W_DR + 3 * p]
        ay = -work[W_DR + 3 * p + 1]
        az = -work[W_DR + 3 * p + 2]
        dax = -work[W_DDR + 3 * p]
        day = -work[W_DDR + 3 * p + 1]
        daz = -work[W_DDR + 3 * p + 2]
        inv_p = work[W_ILEN + p]
        a_da = ax * dax + ay * day + az * daz
        c, dc = _cos_rate(ax, ay, az, inv_p, a_da, dax, day, daz, bx, by, bz, dbx, dby, dbz)
        q[PK_APREV_MAX + k] = -c
        dq[PK_APREV_MAX + k] = -dc
        q[PK_APREV_MIN + k] = c
        dq[PK_APREV_MIN + k] = dc
        if wrap:
            cn = 0.5                           # outward normal at the back attachment: body (cos 60, sin 60, 0)
            sn = 0.8660254037844386
            c, dc = _cos_rate(ax, ay, az, inv_p, a_da, dax, day, daz,
                              bx * cn + y[eo + 1] * sn, by * cn + y[eo + 4] * sn, bz * cn + y[eo + 7] * sn,
                              dbx * cn + f[eo + 1] * sn, dby * cn + f[eo + 4] * sn, dbz * cn + f[eo + 7] * sn)
            q[PK_WRAP + k] = -c
            dq[PK_WRAP + k] = -dc
        else:
            q[PK_WRAP + k] = 0.0
            dq[PK_WRAP + k] = 0.0


@njit(inline="always", **KERNEL)
def _mcos_of_half_tan(u):
    """-cos theta from u = tan(theta/2) (the S_HT_* entries): (u^2 - 1) / (u^2 + 1); 1 for HALF_TAN_PI."""
    if u >= 1e150:
        return 1.0
    u2 = u * u
    return (u2 - 1.0) / (u2 + 1.0)


@njit(**KERNEL)
def geo_peak_threshold(i, t, params, stats):
    """The value of peak quantity i (PK_*, in its q units) that an interior maximum must exceed to move a
    statistic at time t: the current statistic (after t_settle the "after" one, which is <= the whole run's),
    or +inf where none can move (the wrap angle before t_settle)."""
    k = i % 3
    after = t >= params[P_TSETTLE]
    if i < PK_ALPHA:
        return stats[S_TMAX_K + k]
    if i < PK_APREV_MAX:
        return _mcos_of_half_tan(stats[S_HT_ALPHA_MAX_AFTER] if after else stats[S_HT_ALPHA_MAX_ALL])
    if i < PK_APREV_MIN:
        return _mcos_of_half_tan(stats[S_HT_APREV_MAX_AFTER] if after else stats[S_HT_APREV_MAX_ALL])
    if i < PK_WRAP:
        u = stats[S_HT_APREV_MIN_AFTER] if after else stats[S_HT_APREV_MIN_ALL]
        if u == np.inf:
            return -np.inf
        return -_mcos_of_half_tan(u)
    if i < PK_W:
        if not after:
            return np.inf
        return _mcos_of_half_tan(stats[S_HT_WRAP_MAX_AFTER])
    return 0.5 * stats[S_WMAX] * stats[S_WMAX]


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


@njit(**KERNEL)
def formation_spin(y, params, n_hat_orbit):
    """Formation spin about its centre of mass (1/s, absolute) and relative to the orbital frame.

    omega = (H . n) / I_n with H = sum m_k (rho_k - rho_c) x (v_k - v_c), n the unit normal of the
    triangle of the centres of mass (oriented along H), I_n = sum m_k |(rho_k - rho_c) x n|^2.
    For a rigid triangle spinning in its plane this is its spin rate.
    """
    M = params[P_MASS] + params[P_MASS + 1] + params[P_MASS + 2]
    cx = cy = cz = vx = vy = vz = 0.0
    for k in range(3):
        m = params[P_MASS + k]
        o = SAT_STRIDE * k
        cx += m * y[o]
        cy += m * y[o + 1]
        cz += m * y[o + 2]
        vx += m * y[o + 3]
        vy += m * y[o + 4]
        vz += m * y[o + 5]
    cx /= M; cy /= M; cz /= M; vx /= M; vy /= M; vz /= M
    hx = hy = hz = 0.0
    for k in range(3):
        m = params[P_MASS + k]
        o = SAT_STRIDE * k
        px = y[o] - cx; py = y[o + 1] - cy; pz = y[o + 2] - cz
        qx = y[o + 3] - vx; qy = y[o + 4] - vy; qz = y[o + 5] - vz
        hx += m * (py * qz - pz * qy)
        hy += m * (pz * qx - px * qz)
        hz += m * (px * qy - py * qx)
    ax = y[SAT_STRIDE] - y[0]; ay = y[SAT_STRIDE + 1] - y[1]; az = y[SAT_STRIDE + 2] - y[2]
    bx = y[2 * SAT_STRIDE] - y[0]; by = y[2 * SAT_STRIDE + 1] - y[1]; bz = y[2 * SAT_STRIDE + 2] - y[2]
    nx = ay * bz - az * by; ny = az * bx - ax * bz; nz = ax * by - ay * bx
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx /= nn; ny /= nn; nz /= nn
    if nx * hx + ny * hy + nz * hz < 0.0:
        nx = -nx; ny = -ny; nz = -nz
    In = 0.0
    for k in range(3):
        m = params[P_MASS + k]
        o = SAT_STRIDE * k
        px = y[o] - cx; py = y[o + 1] - cy; pz = y[o + 2] - cz
        dx = py * nz - pz * ny; dy = pz * nx - px * nz; dz = px * ny - py * nx
        In += m * (dx * dx + dy * dy + dz * dz)
    w = (hx * nx + hy * ny + hz * nz) / In
    w_rel = w - params[P_NORB] * (nx * n_hat_orbit[0] + ny * n_hat_orbit[1] + nz * n_hat_orbit[2])
    return w, w_rel
