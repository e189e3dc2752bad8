"""Reels of the geocentric model: the nominal program l_k(t), l_k'(t) and the control force U_k (4.5)."""

from __future__ import annotations

from numba import njit

from .geo_layout import MODE_REEL_FREE, OFF_REEL, P_ME, P_PG, P_TAB, P_TAB_DT, P_TAB_N, P_TAB_T0, P_UMAX, P_UMIN, P_WG
from .jit import KERNEL


@njit(**KERNEL)
def program_segment(t, params):
    """Where t falls in the nominal program table: one division per time, shared by the three tethers
    (program_at).

    Parameters
    ----------
    t : float
        Time, s.
    params : float64[:]
        Parameter vector: the table's first time P_TAB_T0 (s), step P_TAB_DT (s), rows P_TAB_N and the rows
        from P_TAB.

    Returns
    -------
    (int, float, bool)
        a, the params index of its row; u in [0, 1), the fraction of the row step; hold: t is outside the
        table and row a's values are held.
    """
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
    """Nominal l_k (m) and l_k' (m/s) on the segment (a, u, hold) of program_segment: l is a cubic Hermite
    interpolant of the tabulated l, l' (C1 in time); l' is linear; outside the table the end values are held.

    Parameters
    ----------
    a : int
        params index of the row (program_segment).
    u : float
        Fraction of the row step, in [0, 1).
    hold : bool
        Hold row a's values (t outside the table).
    params : float64[:]
        Parameter vector (the program table, P_TAB_DT).
    k : int
        Tether, 0..2.
    """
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

    l is a cubic Hermite interpolant of the tabulated l, l' (C1 in time); l' is linear.  Outside the table the
    end values are held.

    Parameters
    ----------
    t : float
        Time, s.
    params : float64[:]
        Parameter vector (the program table).
    k : int
        Tether, 0..2.
    """
    a, u, hold = program_segment(t, params)
    return program_at(a, u, hold, params, k)


@njit(**KERNEL)
def control_force(k, t, y, params):
    """Reel control force U_k of (4.5), N, on the nominal program l_k(t), l_k'(t), saturated to
    params[P_UMIN] <= U_k <= params[P_UMAX] (docs/MODEL.md D12): every real mechanism saturates.

    U_k > 0 brakes the pay-out, U_k < 0 pushes tether out.  The paper's (4.5) is the limits (-inf, +inf), which
    leave U_k unchanged bit for bit; P_UMIN = 0 is a pure brake that "only brakes the tether" (section 4, D10).

    Parameters
    ----------
    k : int
        Reel, 0..2.
    t : float
        Time, s.
    y : float64[N_STATE]
        State: L_k (m), L_k' (m/s).
    params : float64[:]
        Parameter vector: the gains P_PG (kg/s^2), P_WG (kg/s), the limits P_UMIN, P_UMAX (N), the program.
    """
    a, u, hold = program_segment(t, params)
    return control_force_at(k, a, u, hold, y, params)


@njit(**KERNEL)
def control_force_at(k, a, u, hold, y, params):
    """control_force on the program segment (a, u, hold) = program_segment(t, params), computed once per time
    for the three reels.

    Parameters
    ----------
    k : int
        Reel, 0..2.
    a : int
        params index of the program row (program_segment).
    u : float
        Fraction of the row step, in [0, 1).
    hold : bool
        Hold row a's values.
    y : float64[N_STATE]
        State: L_k (m), L_k' (m/s).
    params : float64[:]
        Parameter vector (gains, limits, program).
    """
    l, ld = program_at(a, u, hold, params, k)
    U = params[P_PG] * (y[OFF_REEL + 2 * k] - l) + params[P_WG] * (y[OFF_REEL + 2 * k + 1] - ld)
    if U < params[P_UMIN]:
        return params[P_UMIN]
    if U > params[P_UMAX]:
        return params[P_UMAX]
    return U


@njit(inline="always", **KERNEL)
def reel_rates(k, T, seg, y, modes, params, dydt):
    """Reel equation (4.4) m_e L_k'' = T_k - U_k with the control force U_k of (4.5) while reel k pays out;
    L_k' = L_k'' = 0 while it is stopped (the brake-only rule of section 4).  Into dydt[OFF_REEL + 2 k : +2].

    Parameters
    ----------
    k : int
        Reel (and tether), 0..2.
    T : float
        Tension T_k, N.
    seg : (int, float, bool)
        program_segment(t, params): where t falls in the nominal program table (used while paying out).
    y : float64[N_STATE]
        State: L_k (m), L_k' (m/s).
    modes : int64[N_MODES]
        MODE_REEL_FREE + k: 1 while reel k pays out.
    params : float64[:]
        Parameter vector: P_ME (kg), the gains and limits of (4.5), the program table.
    dydt : float64[N_STATE]
        Output: L_k' (m/s), L_k'' (m/s^2).
    """
    o = OFF_REEL + 2 * k
    if modes[MODE_REEL_FREE + k] == 1:
        dydt[o] = y[o + 1]
        pa, pu, ph = seg
        dydt[o + 1] = (T - control_force_at(k, pa, pu, ph, y, params)) / params[P_ME]
    else:
        dydt[o] = 0.0
        dydt[o + 1] = 0.0
