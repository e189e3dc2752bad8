"""Index layouts of the geocentric model (mc/core/geocentric.py): state, modes, events, scratch, parameters,
statistics and peak quantities, each declared once as rows of (name, size, unit, doc) (mc/core/layout.py).

The offsets are derived from the rows in order and bound here as plain module-level ints (``P_MASS = 5``),
the names the kernels import: numba freezes them into the kernels as compile-time constants, so the
declaration costs nothing at run time.  docs/ARCHITECTURE.md's layout tables are printed from the same
rows (:func:`markdown_tables`; ``python -m mc.core.geo_layout --write docs/ARCHITECTURE.md`` rewrites them), and tests/core/test_layout.py
checks the offsets against the values the kernels were compiled with, that no two rows overlap, that every
layout fits its array, and that the document matches.

To add a block: add a row where it belongs (every offset after it moves with it, and the tests name every
constant that moved); a variable-length block goes after the fixed rows as a Tail (the tether nodes of
issue 27 will be one of the state: its length a formula of the case's node count, documented in the row).

Modes (int64[N_MODES]), held fixed within a step and switched by located events; events (N_EVENTS = 9):
0..2 taut -> slack / slack -> taut, 3..5 reel stops (L' <= 0), 6..8 reel restarts (T_k > U_k while taut).
A hysteresis of EV_EPS_STRETCH_M / EV_EPS_RATE_MPS / EV_EPS_FORCE_N keeps each event armed right after the
opposite switch (docs/MODEL.md).
"""

from __future__ import annotations

from enum import IntEnum

from .layout import Alias, Layout, Row, Tail

N_SAT = 3  # satellites; tether k joins satellite k to k + 1 (mod 3), reel k pays it out
N_EVENTS = 9  # event functions (events.geo_events)

# ---- state vector y ----------------------------------------------------------------------------------
SATELLITE = Layout(
    "State of one satellite (offsets within it; satellite k starts at OFF_SAT + SAT_STRIDE k)",
    "SAT_STRIDE",
    [
        Row("OFF_RHO", 3, "m", "centre-of-mass position rho_k relative to the circular reference orbit (Encke form)"),
        Row("OFF_V", 3, "m/s", "velocity v_k relative to the reference orbit's velocity"),
        Row(
            "OFF_E",
            9,
            "-",
            "direction-cosine matrix E_k = (e_xk, e_yk, e_zk) of (4.9), row-major: the columns are the body axes "
            "in the inertial frame OXYZ (v_in = E v_body)",
        ),
        Row("OFF_W", 3, "1/s", "body angular velocity w_k in body axes (Euler, 4.6)"),
    ],
)
_SAT_STRIDE = SATELLITE.size
STATE = Layout(
    "State `y`, float64",
    "N_STATE",
    [
        Row("OFF_SAT", N_SAT * _SAT_STRIDE, "-", "the three satellites, SAT_STRIDE entries each (the table above)"),
        Row("OFF_REEL", 2 * N_SAT, "m, m/s", "reel k at OFF_REEL + 2 k: L_k (m), L_k' (m/s) (4.4)"),
    ],
    tails=[
        Tail(
            "OFF_NODES",
            "3 n NODE_STRIDE (n = tether_nodes; MODEL_GEOCENTRIC_CHAIN only)",
            "m, m/s",
            "the lumped-mass tethers' node slots (issue 27, docs/MODEL.md D20): tether k's slot j at OFF_NODES + "
            "NODE_STRIDE (n k + j), position then velocity relative to the reference orbit, inertial axes",
        )
    ],
)

# ---- modes (int64[N_MODES]) ---------------------------------------------------------------------------
MODES = Layout(
    "Modes `modes`, int64",
    "N_MODES",
    [
        Row("MODE_THRUST", 1, "-", "1 while the engines are on (t < t_e); the integrator lands on t_e (a stop)"),
        Row("MODE_TAUT", N_SAT, "-", "1 while tether k is taut: T_k = C_s (|Delta r_k| - L_k)/L_k (4.2); 0: T_k = 0"),
        Row("MODE_REEL_FREE", N_SAT, "-", "1 while reel k pays out (4.4)-(4.5); 0 when stopped: L_k' = L_k'' = 0"),
    ],
    tails=[
        Tail(
            "MODE_NODES",
            "3 (MODEL_GEOCENTRIC_CHAIN only)",
            "count",
            "active node slots a_k of tether k (0..n), raised by one at each birth event",
        )
    ],
)

# ---- scratch (work): what rhs/events/observe leave there for the state they were given ----------------
WORK = Layout(
    "Scratch `work`, float64",
    "N_WORK",
    [
        Row("W_FRONT", 9, "m", "front attachments r_{k,k+1} in inertial axes, relative to CM k"),
        Row("W_BACK", 9, "m", "back attachments r_{k,k-1} in inertial axes, relative to CM k"),
        Row("W_DR", 9, "m", "tether vectors Delta r_k (4.3)"),
        Row("W_LEN", 3, "m", "tether lengths |Delta r_k|"),
        Row("W_FORCE", 9, "N", "tether forces on each CM, inertial (rhs only)"),
        Row("W_TORQUE", 9, "N m", "tether torques on each body, inertial (rhs only)"),
        Row("W_ALPHA", 3, "rad or -", "alpha_k (4.10), rad after alpha_angles; tan(alpha_k / 2) after observe"),
        Row("W_ALPHA_PREV", 3, "rad or -", "alpha_k^(k-1) (4.10), the same"),
        Row(
            "W_WRAP",
            3,
            "rad or -",
            "angle between Delta r'_{k-1} and the outward normal at the back attachment, the same",
        ),
        Row("W_OUT_CURSOR", 1, "-", "output interval of observe's previous call (a hint, checked on every use)"),
        Row("W_DDR", 9, "m/s", "d(Delta r_k)/dt (geo_peak_rates)"),
        Row("W_ILEN", 3, "1/m", "1 / |Delta r_k| (geo_peak_rates)"),
        Row("W_SPARE", 2, "-", "unused"),
    ],
    tails=[
        Tail(
            "W_CHAIN",
            "N_CHAIN_WORK (MODEL_GEOCENTRIC_CHAIN only)",
            "-",
            "the lumped-mass tethers' scratch (the CHAIN_WORK table below, offsets relative to W_CHAIN)",
        )
    ],
    aliases=[
        Alias(
            "W_ANGLES",
            "W_ALPHA",
            "W_WRAP",
            "the 9 angles of alpha_angles (or their half-angle tangents, alpha_half_tans) as one block",
        )
    ],
)


class StopSlack(IntEnum):
    """What params[P_STOPSLACK] asks of a reel whose tether goes slack (a float parameter: the kernels compare
    it with ``float(StopSlack.X)``, the STOPSLACK_* floats below)."""

    NEVER = 0
    """A reel stops only when L' <= 0 (the slack tether leaves it running)."""
    ON_SLACK = 1
    """A reel stops when its tether goes slack (the paper, section 4, literally: "if T_k <= 0 ... stops"); a
    tether that would be taut again within EV_ONE_CYCLE_MAX_S is kept taut, one event per stick-slip cycle
    (docs/MODEL.md D18)."""
    TWO_EVENTS = 2
    """As ON_SLACK, with slack, stop and taut again as two located events (the reference path of the tests)."""


STOPSLACK_NEVER = float(StopSlack.NEVER)
STOPSLACK_ON_SLACK = float(StopSlack.ON_SLACK)
STOPSLACK_TWO_EVENTS = float(StopSlack.TWO_EVENTS)
"""params[P_STOPSLACK] of the reference path: slack, reel stop and taut again as two located events (tests)."""

EV_EPS_STRETCH_M = 1e-9
"""Stretch hysteresis of the taut/slack switch, m (tension jump <= C_s*1e-9/L, ~3e-5 N at L = 0.25 m)."""
EV_EPS_RATE_MPS = 1e-9
"""Reel-rate hysteresis of the stop switch, m/s."""
EV_EPS_FORCE_N = 1e-9
"""Force hysteresis of the restart switch T > U, N."""
EV_ONE_CYCLE_MAX_S = 1e-6
"""s: a tether that goes slack, stops its reel and would be taut again within this time is kept taut, one
event instead of two (geo_on_event, docs/MODEL.md D18); the measured slack intervals of the stick-slip are
~1e-9 s, the free flight skipped is <= this."""

# ---- parameter vector ---------------------------------------------------------------------------------
PARAMS = Layout(
    "Parameters `params`, float64 (built by `mc.model.geosetup.build_setup`)",
    "N_PARAMS_FIXED",
    [
        Row("P_MU", 1, "m^3/s^2", "gravitational parameter of the Earth"),
        Row("P_R0", 1, "m", "reference orbit radius"),
        Row("P_NORB", 1, "1/s", "reference orbit rate"),
        Row("P_COSI", 1, "-", "cos of the inclination"),
        Row("P_SINI", 1, "-", "sin of the inclination"),
        Row("P_MASS", N_SAT, "kg", "satellite masses"),
        Row("P_J", 3 * N_SAT, "kg m^2", "Jx, Jy, Jz per satellite (principal axes)"),
        Row("P_AFRONT", 3 * N_SAT, "m", "front attachment r_{k,k+1} in body axes of k"),
        Row("P_ABACK", 3 * N_SAT, "m", "back attachment r_{k,k-1} in body axes of k"),
        Row("P_FDIR", 3 * N_SAT, "N", "thrust vector F_k in body axes of k (on until the stop t_e, MODE_THRUST)"),
        Row("P_CS", 1, "N", "C_s = E S of the tethers (4.2)"),
        Row("P_ME", 1, "kg", "reel inertia m_e of (4.4): m_e L'' = T - U"),
        Row("P_PG", 1, "kg/s^2", "position gain p_g of the reel law (4.5), U = p_g (L - l) + w_g (L' - l')"),
        Row("P_WG", 1, "kg/s", "rate gain w_g of the reel law (4.5)"),
        Row("P_UMIN", 1, "N", "lower limit of U_k (-inf: the paper; 0: a pure brake, D10)"),
        Row("P_UMAX", 1, "N", "upper limit of U_k (+inf: the paper), docs/MODEL.md D12"),
        Row("P_STOPSLACK", 1, "-", "a StopSlack value as a float: NEVER 0, ON_SLACK 1, TWO_EVENTS 2"),
        Row("P_TSETTLE", 1, "s", 'start of the "settled" part of the run (statistics after deployment)'),
        Row("P_TAB_T0", 1, "s", "first time of the nominal program table"),
        Row("P_TAB_DT", 1, "s", "its uniform step"),
        Row("P_TAB_N", 1, "-", "its number of rows n"),
        Row("P_CD", 1, "N s", "Kelvin-Voigt coefficient c_d of T = C_s eps + c_d eps' while taut (D16; 0: the paper)"),
    ],
    tails=[
        Tail("P_TAB", "6 n", "m, m/s", "the nominal program table: n rows of (l_1, l_2, l_3, l_1', l_2', l_3')"),
        Tail(
            "out_grid_offset(params)",
            "1 + n_grid",
            "-, s",
            "optionally n_grid, then the output grid t_0 < ... < t_{n_grid-1} (the extremes' intervals)",
        ),
        Tail(
            "chain_param_offset(params)",
            "N_TP (MODEL_GEOCENTRIC_CHAIN only)",
            "N, N s, kg, m, -",
            "the lumped-mass tethers' block (tether_nodes.TP_*: EA, c_d, node mass, rest length l_s, slots n), "
            "shared by the three tethers",
        ),
    ],
)

# ---- running statistics (observe) ---------------------------------------------------------------------
# observe compares angles by their half-angle tangents u = tan(theta/2) (alpha_half_tans: no atan2 per step,
# u increases strictly with theta in [0, pi]) and converts u to rad only when an extreme moves; it keeps the
# u of the angle extremes (S_HT_*: the extreme of |alpha_prev - pi/3| is reached at the largest or the
# smallest alpha_prev, whose u both are kept)
STATS = Layout(
    "Statistics `stats`, float64 (kept by `observe`; `init_stats` sets the initial values)",
    "N_STATS",
    [
        Row("S_ALPHA_MAX_ALL", 1, "rad", "max alpha_k over the run"),
        Row("S_APREV_DEV_MAX_ALL", 1, "rad", "max |alpha_k^(k-1) - pi/3| over the run"),
        Row("S_ALPHA_MAX_AFTER", 1, "rad", "max alpha_k after t_settle"),
        Row("S_APREV_DEV_MAX_AFTER", 1, "rad", "max |alpha_k^(k-1) - pi/3| after t_settle"),
        Row("S_WRAP_MAX_AFTER", 1, "rad", "max angle between a tether and the outward normal at its attachment"),
        Row("S_TMAX", 1, "N", "peak tension"),
        Row("S_TMIN_AFTER", 1, "N", "min tension after t_settle"),
        Row("S_DMIN", 1, "m", "min distance between satellite centres of mass"),
        Row("S_SLACK_AFTER", 1, "count", "taut -> slack switches after t_settle"),
        Row("S_SLACK_ALL", 1, "count", "taut -> slack switches over the run"),
        Row("S_LOCK_T", N_SAT, "s", "time of the last stop of reel k, -1 if never"),
        Row("S_LOCKS", 1, "count", "reel stops"),
        Row("S_UNLOCKS", 1, "count", "reel restarts"),
        Row("S_WMAX", 1, "1/s", "max body rate magnitude"),
        Row("S_FIRST_SLACK_T", 1, "s", "time of the first taut -> slack switch, -1 if never"),
        Row("S_LAST_SLACK_T", 1, "s", "time of the last taut -> slack switch, -1 if never"),
        Row("S_STOPS_K", N_SAT, "count", "stops of reel k (L' = 0, by L' <= 0 or on slack)"),
        Row("S_RESTARTS_K", N_SAT, "count", "restarts of reel k (T_k > U_k while stopped)"),
        Row("S_SLACK_K", N_SAT, "count", "taut -> slack switches of tether k"),
        Row("S_TMAX_K", N_SAT, "N", "peak tension T_k (4.2)"),
        Row("S_TMAX_T_K", N_SAT, "s", "time of that peak"),
        Row("S_UPUSH_MAX_K", N_SAT, "N", "peak pushing control force max(-U_k, 0) of (4.5) while reel k pays out"),
        Row("S_UBRAKE_MAX_K", N_SAT, "N", "peak braking control force max(U_k, 0) of (4.5) while reel k pays out"),
        Row("S_LDOT_MAX_K", N_SAT, "m/s", "peak payout rate L_k'"),
        Row("S_POWER_MAX_K", N_SAT, "W", "peak mechanical power |U_k L_k'| at reel k"),
        Row("S_FIRST_STOP_T", 1, "s", "time of the first reel stop (any reel), -1 if never"),
        Row("S_LAST_RESTART_T", 1, "s", "time of the last reel restart (any reel), -1 if never"),
        Row("S_HT_ALPHA_MAX_ALL", 1, "-", "u = tan(theta/2) of S_ALPHA_MAX_ALL"),
        Row("S_HT_ALPHA_MAX_AFTER", 1, "-", "u of S_ALPHA_MAX_AFTER"),
        Row("S_HT_APREV_MIN_ALL", 1, "-", "u of the smallest alpha_k^(k-1) over the run"),
        Row("S_HT_APREV_MAX_ALL", 1, "-", "u of the largest"),
        Row("S_HT_APREV_MIN_AFTER", 1, "-", "u of the smallest alpha_k^(k-1) after t_settle"),
        Row("S_HT_APREV_MAX_AFTER", 1, "-", "u of the largest after t_settle"),
        Row("S_HT_WRAP_MAX_AFTER", 1, "-", "u of S_WRAP_MAX_AFTER"),
        Row(
            "S_TMIN_ALL",
            1,
            "N",
            "min tension over the tethers after separation (t > 0; at t = 0 every tether is at zero stretch): "
            "0 once a tether goes slack, the onset of the stick-slip stall (docs/STATISTICS.md, margins)",
        ),
    ],
    tails=[
        Tail(
            "S_EXT",
            "2 N_EXT_CH n_grid (`ext_stats_size`)",
            "N, -",
            "per-output-interval extremes: stats[S_EXT + 2 (N_EXT_CH i + c)] the minimum of channel c over "
            "interval i (t_{i-1} < t <= t_i; i = 0: t <= t_0), the next entry its maximum (`ext_extremes`)",
        )
    ],
)
EXT_CHANNELS = Layout(
    "Channels of the per-interval extremes (the angles as half-angle tangents during the run; "
    "`ext_extremes` gives N, rad)",
    "N_EXT_CH",
    [
        Row("EXT_T", N_SAT, "N", "tension T_k"),
        Row("EXT_ALPHA", N_SAT, "-", "alpha_k (4.10): tan(alpha_k / 2) in stats, rad from ext_extremes"),
        Row("EXT_APREV", N_SAT, "-", "alpha_k^(k-1) (4.10), the same"),
    ],
)

# ---- peaks located on the dense output (rk/peaks.py: _refine_peaks) ------------------------------------
# The quantities whose maxima the statistics keep, each as a smooth function q of the state whose maximum
# inside a step the driver locates (q' = 0 on the step's dense output) where q' changes sign from + to -
# over the step and the tangent lines at its two ends allow a value above the statistic's current one
# (geo_peak_threshold); observe is then called on the located state.  Angles as q = -cos(theta) (max of
# theta) or q = +cos (min), the body rate as |w|^2 / 2.
PEAKS = Layout(
    "Peak quantities (`geo_peak_rates` fills them and their time derivatives)",
    "N_PEAKS",
    [
        Row("PK_T", N_SAT, "N", "T_k (4.2) (0 while slack)"),
        Row("PK_ALPHA", N_SAT, "-", "-cos alpha_k"),
        Row("PK_APREV_MAX", N_SAT, "-", "-cos alpha_k^(k-1) (its largest value)"),
        Row("PK_APREV_MIN", N_SAT, "-", "+cos alpha_k^(k-1) (its smallest value)"),
        Row("PK_WRAP", N_SAT, "-", "-cos of the angle to the outward normal at the back attachment"),
        Row("PK_W", N_SAT, "1/s^2", "|w_k|^2 / 2"),
    ],
)

# ---- the lumped-mass tethers' scratch (MODEL_GEOCENTRIC_CHAIN, issue 27), at work[W_CHAIN:] -------------
# the "reel segment" of tether k: its deployer segment (last node - D), or the segment behind it while the
# deployer segment is shorter than geo_chain_model.SHORT_RATIO l_s (docs/MODEL.md D20)
CHAIN_WORK = Layout(
    "Chain scratch at `work[W_CHAIN:]`, float64 (MODEL_GEOCENTRIC_CHAIN)",
    "N_CHAIN_WORK",
    [
        Row("CW_BC", 19, "m, m/s", "boundary data of the tether in hand (tether_nodes.BC_*, N_BC = 19)"),
        Row("CW_LOADS", 7, "N", "its loads (tether_nodes.LD_*, N_LOADS = 7)"),
        Row("CW_REC", 15, "m/s, -", "satellite_birth's scratch"),
        Row("CW_RS_LEN", N_SAT, "m", "length s of tether k's reel segment"),
        Row("CW_RS_REST", N_SAT, "m", "its rest length l"),
        Row("CW_RS_T", N_SAT, "N", "its tension (segment_tension)"),
        Row("CW_RS_RATE", N_SAT, "m/s", "its length's rate s'"),
        Row("CW_TMAX", N_SAT, "N", "largest segment tension of tether k"),
        Row("CW_DIR_FRONT", 3 * N_SAT, "m", "from D towards B along the reel segment (the tether at r_{k,k+1})"),
        Row("CW_DIR_BACK", 3 * N_SAT, "m", "from slot 0 (D if none) to B (the tether at r_{k+1,k})"),
        Row("CW_ANG", 9, "-", "half-angle tangents of the angles read at the back attachments (second pass)"),
    ],
)

LAYOUTS = (SATELLITE, STATE, MODES, WORK, PARAMS, STATS, EXT_CHANNELS, PEAKS, CHAIN_WORK)
"""Every layout of the geocentric model, in the order of docs/ARCHITECTURE.md's tables."""

# the module-level ints the kernels import (P_MASS, W_DR, S_TMAX_K, N_WORK, ...), derived from the rows
for _layout in LAYOUTS:
    globals().update(_layout.constants())
del _layout

DOC_BEGIN = (
    "<!-- layout tables: generated from mc/core/geo_layout.py by"
    " `python -m mc.core.geo_layout --write docs/ARCHITECTURE.md`; do not edit by hand -->"
)
DOC_END = "<!-- end of the generated layout tables -->"


def markdown_tables():
    """docs/ARCHITECTURE.md's layout tables, printed from the rows above (between DOC_BEGIN and DOC_END).

    Returns
    -------
    str
        The markdown text, markers included.
    """
    return DOC_BEGIN + "\n\n" + "\n".join(layout.markdown() for layout in LAYOUTS) + "\n" + DOC_END


def write_tables(path):
    """Replace the generated layout tables of the markdown file at ``path`` (DOC_BEGIN .. DOC_END) by
    :func:`markdown_tables`.

    Parameters
    ----------
    path : str or pathlib.Path
        The document (docs/ARCHITECTURE.md), which must hold both markers once.
    """
    from pathlib import Path  # noqa: PLC0415 - the kernels never need it

    text = Path(path).read_text()
    i, j = text.index(DOC_BEGIN), text.index(DOC_END) + len(DOC_END)
    Path(path).write_text(text[:i] + markdown_tables() + text[j:])


if __name__ == "__main__":  # python -m mc.core.geo_layout [--write docs/ARCHITECTURE.md]
    import sys

    if sys.argv[1:2] == ["--write"]:
        write_tables(sys.argv[2])
    else:
        print(markdown_tables())
