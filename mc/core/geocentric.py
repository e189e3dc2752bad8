"""Geocentric model of the tethered triangle (Zabolotnov & Chen 2023, eqs 4.1-4.10): the model's public face.

The kernels are pure functions on arrays (no I/O, no globals but the layout constants, no exceptions), one
file per role under mc/core; this module re-exports every name of them, so that ``from mc.core.geocentric
import X`` and ``geo.X`` keep working.

=================  ==========================================================================================
module             contents
=================  ==========================================================================================
``geo_layout``     index layouts, declared as rows (mc/core/layout.py): state (N_STATE, SAT_STRIDE, OFF_*), modes (MODE_*), events (N_EVENTS,
                   EV_EPS_*), scratch (W_*, N_WORK), parameters (P_*), statistics (S_*, EXT_*), peaks (PK_*)
``tethers``        tether geometry Delta r_k (4.3), stretch rate, tension T_k (4.2), tether loads (4.1), (4.7)
``reels``          nominal program l_k(t), control force U_k (4.5), reel equations (4.4)
``gravity``        reference circular orbit, differential gravity in Encke form (4.1)
``rigid_body``     Euler's equations (4.6), kinematics (4.8), orthonormality of the DCMs (section 4, [19])
``dynamics``       geo_rhs: the right-hand side assembled from the kernels above
``events``         event functions and handlers: taut/slack, reel stop/restart, engine cut-off t_e
``half_angles``    the angles of (4.10) as half-angle tangents tan(theta/2)
``observer``       running statistics, per-output-interval extremes, output-grid channels, formation spin
``peaks``          peak quantities and their rates for the located maxima (rk/peaks.py: _refine_peaks)
=================  ==========================================================================================

The inertial geocentric position of satellite k is R_k = R_ref(t) + rho_k with the exact circular
reference orbit R_ref(t) (radius R0, rate n, inclination i); the equations (4.1) are unchanged, but
the differential gravity is evaluated in Battin's f(q) form, which keeps relative positions to
~1e-13 m instead of ~1e-9 m (docs/MODEL.md, "Numerical soundness").
"""

# ruff: noqa: F401  (re-exports)

from .geo_layout import (
    N_SAT,
    N_STATE,
    OFF_SAT,
    N_MODES,
    N_EVENTS,
    W_FRONT,
    W_BACK,
    W_DR,
    W_LEN,
    W_FORCE,
    W_TORQUE,
    W_ALPHA,
    W_ALPHA_PREV,
    W_WRAP,
    W_ANGLES,
    W_OUT_CURSOR,
    W_DDR,
    W_ILEN,
    N_WORK,
    MODE_THRUST,
    MODE_TAUT,
    MODE_REEL_FREE,
    SAT_STRIDE,
    OFF_RHO,
    OFF_V,
    OFF_E,
    OFF_W,
    OFF_REEL,
    EV_EPS_STRETCH_M,
    EV_EPS_RATE_MPS,
    EV_EPS_FORCE_N,
    StopSlack,
    STOPSLACK_NEVER,
    STOPSLACK_ON_SLACK,
    STOPSLACK_TWO_EVENTS,
    EV_ONE_CYCLE_MAX_S,
    P_MU,
    P_R0,
    P_NORB,
    P_COSI,
    P_SINI,
    P_MASS,
    P_J,
    P_AFRONT,
    P_ABACK,
    P_FDIR,
    P_CS,
    P_ME,
    P_PG,
    P_WG,
    P_UMIN,
    P_UMAX,
    P_STOPSLACK,
    P_TSETTLE,
    P_TAB_T0,
    P_TAB_DT,
    P_TAB_N,
    P_CD,
    P_TAB,
    N_PARAMS_FIXED,
    S_ALPHA_MAX_ALL,
    S_APREV_DEV_MAX_ALL,
    S_ALPHA_MAX_AFTER,
    S_APREV_DEV_MAX_AFTER,
    S_WRAP_MAX_AFTER,
    S_TMAX,
    S_TMIN_AFTER,
    S_DMIN,
    S_SLACK_AFTER,
    S_SLACK_ALL,
    S_LOCK_T,
    S_LOCKS,
    S_UNLOCKS,
    S_WMAX,
    S_FIRST_SLACK_T,
    S_LAST_SLACK_T,
    S_STOPS_K,
    S_RESTARTS_K,
    S_SLACK_K,
    S_TMAX_K,
    S_TMAX_T_K,
    S_UPUSH_MAX_K,
    S_UBRAKE_MAX_K,
    S_LDOT_MAX_K,
    S_POWER_MAX_K,
    S_FIRST_STOP_T,
    S_LAST_RESTART_T,
    S_HT_ALPHA_MAX_ALL,
    S_HT_ALPHA_MAX_AFTER,
    S_HT_APREV_MIN_ALL,
    S_HT_APREV_MAX_ALL,
    S_HT_APREV_MIN_AFTER,
    S_HT_APREV_MAX_AFTER,
    S_HT_WRAP_MAX_AFTER,
    S_TMIN_ALL,
    N_STATS,
    S_EXT,
    EXT_T,
    EXT_ALPHA,
    EXT_APREV,
    N_EXT_CH,
    PK_T,
    PK_ALPHA,
    PK_APREV_MAX,
    PK_APREV_MIN,
    PK_WRAP,
    PK_W,
    N_PEAKS,
)
from .tethers import (
    _mat_vec,
    tether_geometry,
    _tether_vector,
    tether_geometry_one,
    stretch_rate,
    tension_taut,
    tension,
    clear_loads,
    tether_load,
)
from .reels import (
    program_segment,
    program_at,
    nominal_program,
    control_force,
    control_force_at,
    reel_rates,
)
from .gravity import (
    reference_orbit,
    reference_position,
    encke_gravity,
)
from .rigid_body import (
    _gram,
    orthonormalize,
    dcm_drift,
    DCM_DRIFT_MAX,
    geo_post_step,
    euler_rates,
    dcm_rates,
)
from .dynamics import (
    geo_rhs,
    thrust_force,
    cm_rates,
)
from .events import (
    geo_events,
    _g_taut,
    _g_stop,
    _g_restart,
    geo_event_one,
    geo_on_event,
    _restart_if_pulled,
    _retaut_at_once,
    _count_stop,
    _count_restart,
    geo_on_stop,
)
from .half_angles import (
    HALF_TAN_PI,
    _half_tan,
    _half_tan_normed,
    angle_of_half_tan,
    alpha_half_tans,
    alpha_angles,
    _mcos_of_half_tan,
)
from .observer import (
    init_stats,
    ext_stats_size,
    ext_extremes,
    out_grid_offset,
    _out_interval,
    _out_interval_cursor,
    _ext_put,
    _max_angle,
    _max_deviation,
    grid_channels,
    geo_observe,
    formation_spin,
)
from .peaks import (
    _cos_rate,
    _ddot_attachment,
    _damped_tension_rate,
    geo_peak_rates,
    geo_peak_threshold,
)
