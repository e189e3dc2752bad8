"""Set-up of one geocentric run: parameter vector, separation (5.1)-(5.4), initial state and modes.

Everything here is plain NumPy executed once per run; the numba kernels live in mc/core (geocentric.py names them).
SI units: m, s, kg, N, rad.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..constants import MU_EARTH_M3PS2
from .case import Case
from ..core import geo_chain_model as gc
from ..core import geo_layout as gl
from ..core import geocentric as geo
from ..core import tether_nodes as tn
from ..core.models import MODEL_GEOCENTRIC
from .nominal import NominalProgram

__all__ = ["GeoSetup", "build_setup", "inertia_diag", "body_frames", "separation"]


def _mv(M, v) -> np.ndarray:
    """M v for a 3 x 3 matrix, as three products and two sums in a fixed order (no BLAS): numpy's ``@``
    calls OpenBLAS, whose kernel (and its FMA order) is chosen for the host CPU, so that the initial
    state differed in its last bits between an AVX2 and an AVX-512 host (issue 29 A.2)."""
    M, v = np.asarray(M, dtype=float), np.asarray(v, dtype=float)
    return M[:, 0] * v[0] + M[:, 1] * v[1] + M[:, 2] * v[2]


def _dot(a, b) -> float:
    """a . b of two 3-vectors in a fixed order (no BLAS, see :func:`_mv`)."""
    return float(a[0]) * float(b[0]) + float(a[1]) * float(b[1]) + float(a[2]) * float(b[2])


def _norm(v) -> float:
    """|v| of a 3-vector (no BLAS, see :func:`_mv`)."""
    return math.sqrt(_dot(v, v))


def inertia_diag(case: Case) -> np.ndarray:
    """Principal moments (3, 3): J_x = J_s, J_y = J_s (1 - a/2), J_z = J_s (1 + a/2), J_s = m D^2/10
    (homogeneous sphere, section 6), a = |J_z - J_y|/J_s (inertia_asym)."""
    J = np.empty((3, 3))
    for k in range(3):
        Js = 0.1 * case.masses_kg[k] * case.D_m**2
        a = case.inertia_asym[k]
        J[k] = (Js, Js * (1.0 - a / 2.0), Js * (1.0 + a / 2.0))
    return J


def orbital_frame(case: Case) -> np.ndarray:
    """Initial orbital frame (columns x radial, y along-track, z orbit normal) in OXYZ."""
    ci, si = math.cos(math.radians(case.inclination_deg)), math.sin(math.radians(case.inclination_deg))
    x = np.array([1.0, 0.0, 0.0])
    y = np.array([0.0, ci, si])
    return np.stack([x, y, np.cross(x, y)], axis=1)


def body_frames(case: Case):
    """Sphere centres (3, 3) relative to the triangle's geometric centre and DCMs (3, 3, 3) of the
    ideal rigid triangle: body x_k along side k (towards satellite k+1), z_k the orbit normal."""
    O = orbital_frame(case)
    d = case.l0_m + case.D_m  # centre distance: attachment points on the line of centres
    th = math.radians(case.theta0_deg)
    ang = th + np.array([0.0, 2.0, 4.0]) * math.pi / 3  # directions of the sides 1, 2, 3
    P = np.zeros((3, 2))
    for k in range(2):
        P[k + 1] = P[k] + d * np.array([math.cos(ang[k]), math.sin(ang[k])])
    P -= P.mean(0)
    centres = np.stack([_mv(O, np.array([p[0], p[1], 0.0])) for p in P])
    E = np.empty((3, 3, 3))
    for k in range(3):
        x = _mv(O, np.array([math.cos(ang[k]), math.sin(ang[k]), 0.0]))
        z = O[:, 2]
        E[k] = np.stack([x, np.cross(z, x), z], axis=1)
    return centres, E


@dataclass(frozen=True)
class GeoSetup:
    """Inputs of the numba kernel for one run."""

    params: np.ndarray  # float64 (N_PARAMS_FIXED + 6 n_tab,)
    y0: np.ndarray  # float64 (N_STATE,)
    modes0: np.ndarray  # int64 (N_MODES,)
    atol: np.ndarray  # float64 (N_STATE,)
    n_hat_orbit: np.ndarray  # orbit normal (3,)
    t_settle_s: float
    t_out: np.ndarray = None  # float64 output grid, s (also appended to params for the observer)
    model: int = MODEL_GEOCENTRIC  # the integrator's model id: MODEL_GEOCENTRIC_CHAIN with tether_nodes > 0


def output_grid(case: Case, t_settle_s: float) -> np.ndarray:
    """Output times, s.  ``n_out >= 2``: n_out uniform points on [0, t_end].  ``n_out = 0`` (default): a
    step of at most dt_out_deploy_s up to t_settle (where separation, thrust and the reels' stick-slip
    happen), t_settle itself a grid point, then at most dt_out_settled_s to t_end.  The observer keeps the
    minimum and maximum of the tensions and angles over every interval, so a coarse step loses no peak."""
    if case.n_out >= 2:
        return np.linspace(0.0, case.t_end_s, case.n_out)
    ts = float(t_settle_s)
    if not math.isfinite(ts):  # a program that never settles (t99 NaN): the whole run is deployment
        ts = case.t_end_s
    ts = min(max(ts, 0.0), case.t_end_s)
    n1 = max(int(math.ceil(ts / case.dt_out_deploy_s - 1e-9)), 1) if ts > 0 else 0
    n2 = max(int(math.ceil((case.t_end_s - ts) / case.dt_out_settled_s - 1e-9)), 1) if case.t_end_s > ts else 0
    parts = [np.linspace(0.0, ts, n1 + 1)] if n1 else [np.zeros(1)]
    if n2:
        parts.append(np.linspace(ts, case.t_end_s, n2 + 1)[1:])
    return np.concatenate(parts)


def separation(case: Case, centres, E, J):
    """Separation (5.1)-(5.4).  Returns CM positions rho (3, 3) relative to the formation's CM, CM
    velocities v (3, 3) relative to the formation's CM velocity, body rates w (3, 3), attachment
    points (front, back) in body axes relative to each CM (3, 3) each.

    Before separation the rigid triangle spins at omega0 (given in the frame of satellite 1's body
    axes, which is the triangle frame: x along tether 1, z the orbit normal).  Satellites 1 and 3
    leave satellite 2 with V_r1 = v_sep e_21 + dv_r1 and V_r3 = v_sep e_23 + dv_r3 (dv in the initial
    orbital frame); (5.1) conserves momentum; the impulses (5.3) act at the attachment points (the
    separation pushers), so their moments about each satellite's actual CM change its spin (5.2), (5.4).
    """
    m = np.asarray(case.masses_kg)
    M = m.sum()
    D = case.D_m
    # centre-of-mass offsets in body axes (static asymmetry dD/D, direction cm_offset_dir)
    off_b = np.array(
        [case.dD_over_D[k] * D * np.asarray(case.cm_offset_dir[k]) / _norm(case.cm_offset_dir[k]) for k in range(3)]
    )
    a_front = np.array([[D / 2, 0.0, 0.0]] * 3) - off_b
    c60, s60 = 0.5, math.sqrt(3) / 2
    a_back = np.array([[D / 2 * c60, D / 2 * s60, 0.0]] * 3) - off_b
    cm = np.array([centres[k] + _mv(E[k], off_b[k]) for k in range(3)])
    c = (m[:, None] * cm).sum(0) / M
    rho = cm - c
    O = orbital_frame(case)
    w0_in = _mv(E[0], case.omega0_radps)
    v = np.array([np.cross(w0_in, rho[k]) for k in range(3)])
    e21 = (centres[0] - centres[1]) / _norm(centres[0] - centres[1])
    e23 = (centres[2] - centres[1]) / _norm(centres[2] - centres[1])
    Vr1 = case.v_sep_mps * e21 + _mv(O, case.dv_r1_mps)
    Vr3 = case.v_sep_mps * e23 + _mv(O, case.dv_r3_mps)
    d2 = -(m[0] * Vr1 + m[2] * Vr3) / M  # (5.1)
    dv = np.array([d2 + Vr1, d2, d2 + Vr3])
    v = v + dv
    S1, S3 = m[0] * dv[0], m[2] * dv[2]  # (5.3)
    if case.sep_impulse_at_attachment:
        # (5.2) literally: impulses applied at the tether attachment points
        arm = [_mv(E[0], a_front[0]), None, _mv(E[2], a_back[2])]
        dK = np.array(
            [
                np.cross(arm[0], S1),
                np.cross(_mv(E[1], a_back[1]), -S1) + np.cross(_mv(E[1], a_front[1]), -S3),
                np.cross(arm[2], S3),
            ]
        )
    else:
        # (5.2) with the impulses' lines through the spheres' geometric centres (the separation
        # system is aligned on the design centre of mass): the arm about the actual CM is the
        # offset, so zero static asymmetry leaves the spins unchanged, as section 5 states (D11)
        arm_c = [-_mv(E[k], off_b[k]) for k in range(3)]
        dK = np.array([np.cross(arm_c[0], S1), np.cross(arm_c[1], -S1 - S3), np.cross(arm_c[2], S3)])
    w = np.empty((3, 3))
    for k in range(3):
        w[k] = _mv(E[k].T, w0_in) + _mv(E[k].T, dK[k]) / J[k]  # (5.4) in principal axes
    return rho, v, w, a_front, a_back


def build_setup(case: Case, program: NominalProgram, *, t_settle_s: float | None = None) -> GeoSetup:
    """Parameter vector, initial state (just after separation), modes and error weights for a run.

    ``program`` is the nominal program the reels track (4.5): in a dispersion campaign it is designed
    once from the undispersed case and shared by every run.
    """
    J = inertia_diag(case)
    centres, E = body_frames(case)
    rho, v, w, a_front, a_back = separation(case, centres, E, J)
    ci, si = math.cos(math.radians(case.inclination_deg)), math.sin(math.radians(case.inclination_deg))
    R0 = case.R0_m
    tab = np.concatenate([program.l_m, program.ldot_mps], axis=1)
    t_settle = program.summary.t99_s if t_settle_s is None else t_settle_s
    t_out = output_grid(case, t_settle)
    params = np.zeros(geo.N_PARAMS_FIXED + tab.size + 1 + t_out.size)
    params[geo.P_MU] = MU_EARTH_M3PS2
    params[geo.P_R0] = R0
    params[geo.P_NORB] = math.sqrt(MU_EARTH_M3PS2 / R0**3)
    params[geo.P_COSI], params[geo.P_SINI] = ci, si
    params[geo.P_MASS : geo.P_MASS + 3] = case.masses_kg
    params[geo.P_J : geo.P_J + 9] = J.ravel()
    params[geo.P_AFRONT : geo.P_AFRONT + 9] = a_front.ravel()
    params[geo.P_ABACK : geo.P_ABACK + 9] = a_back.ravel()
    for k in range(3):
        ph = math.radians(case.phi_deg[k])
        # thrust in the body x-y plane at phi_k from x_k, turned away from the other tether (D2)
        params[geo.P_FDIR + 3 * k : geo.P_FDIR + 3 * k + 3] = case.thrust_N[k] * np.array(
            [math.cos(ph), -math.sin(ph), 0.0]
        )
    params[geo.P_CS] = case.C_s_N
    params[geo.P_ME] = case.m_e_kg
    params[geo.P_PG] = case.p_g_kgps2
    params[geo.P_WG] = case.w_g_kgps
    params[geo.P_UMIN] = case.U_min_N
    params[geo.P_UMAX] = case.U_max_N
    params[geo.P_CD] = case.tether_damping_Ns
    params[geo.P_STOPSLACK] = float(geo.StopSlack.ON_SLACK if case.reel_stop_on_slack else geo.StopSlack.NEVER)
    params[geo.P_TSETTLE] = t_settle
    params[geo.P_TAB_T0] = program.t_s[0]
    params[geo.P_TAB_DT] = program.t_s[1] - program.t_s[0]
    params[geo.P_TAB_N] = len(program.t_s)
    params[geo.P_TAB : geo.P_TAB + tab.size] = tab.ravel()
    og = geo.out_grid_offset(params)  # the output grid for the observer's interval extremes
    params[og] = t_out.size
    params[og + 1 : og + 1 + t_out.size] = t_out

    y0 = np.zeros(geo.N_STATE)
    for k in range(3):
        o = geo.SAT_STRIDE * k
        y0[o + geo.OFF_RHO : o + geo.OFF_RHO + 3] = rho[k]
        y0[o + geo.OFF_V : o + geo.OFF_V + 3] = v[k]
        y0[o + geo.OFF_E : o + geo.OFF_E + 9] = E[k].ravel()
        y0[o + geo.OFF_W : o + geo.OFF_W + 3] = w[k]
    # reels: unstretched tethers between the attachment points, paying out at the rate at which
    # the attachment points separate
    work = np.zeros(geo.N_WORK)
    geo.tether_geometry(y0, params, work)
    modes0 = np.zeros(geo.N_MODES, dtype=np.int64)
    modes0[geo.MODE_THRUST] = 1
    for k in range(3):
        j = (k + 1) % 3
        dr = work[geo.W_DR + 3 * k : geo.W_DR + 3 * k + 3]
        wk_in = _mv(E[k], w[k])
        wj_in = _mv(E[j], w[j])
        vel_front = v[k] + np.cross(wk_in, work[geo.W_FRONT + 3 * k : geo.W_FRONT + 3 * k + 3])
        vel_back = v[j] + np.cross(wj_in, work[geo.W_BACK + 3 * j : geo.W_BACK + 3 * j + 3])
        rate = _dot(dr, vel_back - vel_front) / work[geo.W_LEN + k]
        y0[geo.OFF_REEL + 2 * k] = work[geo.W_LEN + k]
        modes0[geo.MODE_TAUT + k] = 1
        if rate > 0.0:
            y0[geo.OFF_REEL + 2 * k + 1] = rate
            modes0[geo.MODE_REEL_FREE + k] = 1
        else:
            modes0[geo.MODE_REEL_FREE + k] = 0
    atol = np.empty(geo.N_STATE)
    for k in range(3):
        o = geo.SAT_STRIDE * k
        atol[o + geo.OFF_RHO : o + geo.OFF_RHO + 3] = case.atol_pos_m
        atol[o + geo.OFF_V : o + geo.OFF_V + 3] = case.atol_pos_m * 1e-2  # m/s
        atol[o + geo.OFF_E : o + geo.OFF_E + 9] = case.atol_pos_m * 1e-3  # DCM entries (-): 1e-9 at the default
        atol[o + geo.OFF_W : o + geo.OFF_W + 3] = case.atol_pos_m * 1e-3  # body rates, 1/s
    for k in range(3):
        atol[geo.OFF_REEL + 2 * k] = case.atol_pos_m
        atol[geo.OFF_REEL + 2 * k + 1] = case.atol_pos_m * 1e-2
    setup = GeoSetup(params, y0, modes0, atol, orbital_frame(case)[:, 2].copy(), float(t_settle), t_out)
    return with_chain(case, setup) if case.tether_nodes > 0 else setup


def with_chain(case: Case, setup: GeoSetup) -> GeoSetup:
    """The set-up of MODEL_GEOCENTRIC_CHAIN (issue 27, docs/MODEL.md D20) from the massless one: the chain's
    parameter block after the output grid (one block for the three tethers: EA = C_s, c_d, node mass
    rho l_s, l_s = L_d / (n + 1), n), the node slots after the geocentric state (atol as the satellites'
    positions and velocities), the active counts after the modes.  The slots the initial length has
    passed (l0 >= l_s) are placed by tether_nodes.initial_nodes; the separation (5.1)-(5.4) is not
    re-solved with their mass (the shipped l0 = 0.25 m places none)."""
    n = case.tether_nodes
    l_s = case.L_d_m / (n + 1)
    block = np.zeros(tn.N_TP)
    block[tn.TP_EA] = case.C_s_N
    block[tn.TP_CD] = case.tether_damping_Ns
    block[tn.TP_M_NODE] = case.tether_density_kg_m * l_s
    block[tn.TP_L_SEG] = l_s
    block[tn.TP_N_SLOTS] = n
    params = np.concatenate([setup.params, block])
    op = int(gc.chain_param_offset(params))
    if op != setup.params.size:  # pragma: no cover - the layout's promise
        raise AssertionError("chain block offset")
    n_y = geo.N_STATE + 3 * n * tn.NODE_STRIDE
    y0 = np.zeros(n_y)
    y0[: geo.N_STATE] = setup.y0
    modes0 = np.zeros(gl.MODE_NODES + gc.GC_N_MODES_TAIL, dtype=np.int64)
    modes0[: geo.N_MODES] = setup.modes0
    work = np.zeros(gc.GC_N_WORK)
    geo.tether_geometry(y0, params, work)
    bc = np.zeros(tn.N_BC)
    for k in range(3):
        gc.chain_boundary(k, 0.0, y0, params, work, bc)
        a0 = int(tn.initial_nodes(y0, int(gc.node_offset(k, n)), params, op, bc))
        modes0[gl.MODE_NODES + k] = max(a0, 0)
    atol = np.empty(n_y)
    atol[: geo.N_STATE] = setup.atol
    for j in range(3 * n):
        o = gl.OFF_NODES + tn.NODE_STRIDE * j
        atol[o : o + 3] = case.atol_pos_m
        atol[o + 3 : o + 6] = case.atol_pos_m * 1e-2
    return dataclasses.replace(
        setup, params=params, y0=y0, modes0=modes0, atol=atol, model=int(gc.MODEL_GEOCENTRIC_CHAIN)
    )
