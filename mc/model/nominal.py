"""Nominal deployment program from the planar point-mass (Lagrange) model, sections 2-3.

Model (Zabolotnov & Chen 2023, eqs 2.1-2.9): three point masses in the orbital plane, massless
inextensible tethers whose tensions are the controlled forces, the system's centre of mass on a
circular orbit, gravity expanded to O(1/R^3) (eq 2.4).  Writing the Lagrangian (2.3)-(2.4) in
Cartesian coordinates of the masses relative to the centre of mass, in the orbital frame Cxy
(x radial, y along-track, rotating at the orbital rate omega), gives the Hill equations

    x_i'' - 2 omega y_i' - 3 omega^2 x_i = f_xi / m_i - sum_j f_xj / m
    y_i'' + 2 omega x_i'                 = f_yi / m_i - sum_j f_yj / m

where f_i = T_i e_i - T_{i-1} e_{i-1} + F_i are the tension and thrust forces of (2.9).  The last
term keeps the centre of mass on the circular orbit, as the generalised forces (2.9) do (the
projection of a net force on d r_i / d q vanishes only for its mass-proportional part).  This is
the same dynamics as (2.5)-(2.8) in other coordinates: l_i, theta_i are recovered from the
positions (tests/model/test_nominal.py checks the symmetric reduction to (3.3)-(3.4) and the closed
form (3.5)-(3.8)).

Tether k joins satellite k to satellite k+1 (indices mod 3) and its direction e_k = (r_{k+1} -
r_k)/l_k is the direction of Delta r_k in (4.3); theta_k is the angle of e_k from the local
vertical Cx towards Cy.  The triangle 1-2-3 is counter-clockwise and spins counter-clockwise.

Tension law (3.1) with the floor T_min (Table 1):
    T_k = max(T_min, m l_k (theta_k' + omega)^2 / 9 + p (l_k - L_d) + w l_k'),  m = m1 + m2 + m3.
Relay thrust (3.2): F_k = F_k (cos phi_k e_k - sin phi_k n_k) for t < t_e, n_k = z x e_k; the angle is
measured from the tether against the spin (docs/MODEL.md, decision D2).

All quantities SI: m, s, kg, N, rad, rad/s.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from .case import Case
from ..errors import InputError, NotDeployed
from mc.paths import write_atomic_with

__all__ = [
    "NominalProgram",
    "compute_nominal",
    "closed_form_after_cutoff",
    "aperiodicity",
    "initial_state_planar",
    "AperiodicityWarning",
    "FORMED_SIDE_TOL_REL",
    "deployment_problem",
    "check_deploys",
]

FORMED_SIDE_TOL_REL = 0.01
"""formed: every final side within 1 % of L_d (docs/MODEL.md, definition of **formed**); the nominal program
must meet it too (:func:`check_deploys`), else no dispersed run can."""


class NominalError(InputError):
    """The nominal program of a case cannot be built (budget exhausted, non-finite state): one line, exit 2."""


class _BudgetExhausted(Exception):
    pass


class AperiodicityWarning(UserWarning):
    """Raised (as a warning) when condition (3.7) does not hold for the case's p, w, m."""


@dataclass(frozen=True)
class Aperiodicity:
    """Condition (3.7): w > 0 and 0 < 4 m p / (9 w^2) < 1 (m = total mass, kg)."""

    ratio: float  # 4 m p / (9 w^2), dimensionless
    w_positive: bool
    holds: bool
    lambda1_1ps: float  # fast root of (3.5), 1/s (nan if complex)
    lambda2_1ps: float  # slow root of (3.5), 1/s (nan if complex)
    message: str


def aperiodicity(case: Case) -> Aperiodicity:
    """Check the aperiodicity condition (3.7) and return the roots lambda_{1,2} of (3.5)."""
    m, p, w = case.m_total_kg, case.p_kgps2, case.w_kgps
    ratio = 4.0 * m * p / (9.0 * w * w) if w > 0 else math.inf
    holds = (w > 0) and (0.0 < ratio < 1.0)
    if w > 0 and ratio <= 1.0:
        s = math.sqrt(1.0 - ratio)
        lam1 = -9.0 * w / (2.0 * m) * (1.0 + s)
        lam2 = -9.0 * w / (2.0 * m) * (1.0 - s)
    else:
        lam1 = lam2 = math.nan
    if holds:
        msg = f"(3.7) holds: 4 m p/(9 w^2) = {ratio:.4g} < 1"
    elif not w > 0:
        msg = f"(3.7) violated: w = {w} must be > 0"
    elif ratio >= 1.0:
        msg = f"(3.7) violated: 4 m p/(9 w^2) = {ratio:.4g} >= 1 (oscillatory approach, l' < 0 expected)"
    else:
        msg = f"(3.7) violated: 4 m p/(9 w^2) = {ratio:.4g} <= 0 (p must be > 0)"
    return Aperiodicity(ratio, w > 0, holds, lam1, lam2, msg)


def _norm2(d) -> float:
    """|d| of a planar vector in a fixed order (numpy's norm calls BLAS, whose kernel is the host's)."""
    return math.sqrt(float(d[0]) * float(d[0]) + float(d[1]) * float(d[1]))


def closed_form_after_cutoff(t_s, t_e_s, dl_e_m, dldot_e_mps, Omega_e_radps, case: Case):
    """Closed-form solution (3.5)-(3.6) after engine cut-off, symmetric case.

    Returns (l_m, ldot_mps, Omega_radps) at times ``t_s`` (array).  Omega is the ABSOLUTE spin
    theta' + omega: (3.6) follows from conservation of the angular momentum m l^2 Omega / 3, so it
    holds for the absolute rate (docs/MODEL.md, decision D5).
    """
    ap = aperiodicity(case)
    if not (ap.w_positive and ap.ratio <= 1.0):
        raise ValueError(ap.message)
    lam1, lam2 = ap.lambda1_1ps, ap.lambda2_1ps
    # Delta l(t_e) = C1 + C2 ; Delta l'(t_e) = lam1 C1 + lam2 C2
    C1 = (dldot_e_mps - lam2 * dl_e_m) / (lam1 - lam2)
    C2 = dl_e_m - C1
    s = np.asarray(t_s, dtype=float) - t_e_s
    dl = C1 * np.exp(lam1 * s) + C2 * np.exp(lam2 * s)
    dld = lam1 * C1 * np.exp(lam1 * s) + lam2 * C2 * np.exp(lam2 * s)
    L_d = case.L_d_m
    Omega = Omega_e_radps * ((C1 + C2 + L_d) / (dl + L_d)) ** 2
    return dl + L_d, dld, Omega


def limit_rate(l_e_m: float, Omega_e_radps: float, L_d_m: float) -> float:
    """Limit spin (3.8): Omega_d = Omega(t_e) (C1 + C2 + L_d)^2 / L_d^2, with C1 + C2 + L_d = l(t_e)."""
    return Omega_e_radps * (l_e_m / L_d_m) ** 2


def _rot90(v):
    return np.array([-v[1], v[0]])


def initial_state_planar(case: Case) -> np.ndarray:
    """Positions and velocities (orbital frame, relative to the system's centre of mass) just after
    separation (5.1): the rigid triangle of side l0 spins at omega0_z (absolute); satellites 1 and 3
    leave satellite 2 with V_r1, V_r3 of magnitude v_sep along the sides (plus the in-plane parts of
    the dispersions dv_r1, dv_r3).  State = [x1, y1, x2, y2, x3, y3, vx1, ..., vy3] (m, m/s).
    """
    m = np.asarray(case.masses_kg)
    l0 = case.l0_m
    th = math.radians(case.theta0_deg)
    e1 = np.array([math.cos(th), math.sin(th)])
    e13 = np.array([math.cos(th + math.pi / 3), math.sin(th + math.pi / 3)])
    P = np.array([[0.0, 0.0], l0 * e1, l0 * e13])
    P -= (m[:, None] * P).sum(0) / m.sum()
    w_rel = case.omega0_radps[2] - case.omega_orb_radps
    V = np.array([w_rel * _rot90(p) for p in P])
    e21 = (P[0] - P[1]) / _norm2(P[0] - P[1])
    e23 = (P[2] - P[1]) / _norm2(P[2] - P[1])
    Vr1 = case.v_sep_mps * e21 + np.asarray(case.dv_r1_mps[:2])
    Vr3 = case.v_sep_mps * e23 + np.asarray(case.dv_r3_mps[:2])
    d2 = -(m[0] * Vr1 + m[2] * Vr3) / m.sum()
    V[0] += d2 + Vr1
    V[1] += d2
    V[2] += d2 + Vr3
    return np.concatenate([P.ravel(), V.ravel()])


@njit(cache=True, nogil=True)
def planar_rhs(t, y, m, w, law, thrust, thrust_on, dydt):
    """Right-hand side of the planar point-mass model (Hill form of 2.5-2.9 with 3.1-3.2): fills dydt.

    Parameters
    ----------
    t : float
        Time, s (the model is autonomous; kept for the solver's signature).
    y : float64[12]
        State [x1, y1, x2, y2, x3, y3, vx1, vy1, vx2, vy2, vx3, vy3], m and m/s, orbital frame, relative
        to the centre of mass.
    m : float64[3]
        Masses, kg.
    w : float
        Orbital rate, 1/s.
    law : float64[4]
        The tension law (3.1): p (kg/s^2), w (kg/s), L_d (m), T_min (N).
    thrust : float64[3, 3]
        Rows: thrust magnitudes F_k (N), cos phi_k, sin phi_k of the thrust angles (3.2).
    thrust_on : int
        1 while the engines are on (t < t_e), else 0.
    dydt : float64[12]
        Output: dy/dt.
    """
    p = law[0]
    wf = law[1]
    L_d = law[2]
    T_min = law[3]
    F = thrust[0]
    cphi = thrust[1]
    sphi = thrust[2]
    M = m[0] + m[1] + m[2]
    fx = np.zeros(3)
    fy = np.zeros(3)
    for k in range(3):
        j = (k + 1) % 3
        dx = y[2 * j] - y[2 * k]
        dy = y[2 * j + 1] - y[2 * k + 1]
        dvx = y[6 + 2 * j] - y[6 + 2 * k]
        dvy = y[6 + 2 * j + 1] - y[6 + 2 * k + 1]
        l = math.sqrt(dx * dx + dy * dy)
        ex = dx / l
        ey = dy / l
        ldot = ex * dvx + ey * dvy
        thdot = (dx * dvy - dy * dvx) / (l * l)
        T = M * l * (thdot + w) ** 2 / 9.0 + p * (l - L_d) + wf * ldot
        if T < T_min:
            T = T_min
        fx[k] += T * ex
        fy[k] += T * ey
        fx[j] -= T * ex
        fy[j] -= T * ey
        if thrust_on:
            # F_k = F_k (cos phi e_k - sin phi n_k), n_k = z x e_k = (-ey, ex)
            fx[k] += F[k] * (cphi[k] * ex + sphi[k] * ey)
            fy[k] += F[k] * (cphi[k] * ey - sphi[k] * ex)
    sx = (fx[0] + fx[1] + fx[2]) / M
    sy = (fy[0] + fy[1] + fy[2]) / M
    for k in range(3):
        dydt[2 * k] = y[6 + 2 * k]
        dydt[2 * k + 1] = y[6 + 2 * k + 1]
        dydt[6 + 2 * k] = fx[k] / m[k] - sx + 2.0 * w * y[6 + 2 * k + 1] + 3.0 * w * w * y[2 * k]
        dydt[6 + 2 * k + 1] = fy[k] / m[k] - sy - 2.0 * w * y[6 + 2 * k]


def _make_rhs(case: Case):
    m = np.asarray(case.masses_kg, dtype=float)
    M = float(m.sum())
    w = case.omega_orb_radps
    p, wf, L_d, T_min = case.p_kgps2, case.w_kgps, case.L_d_m, case.T_min_N
    F = np.asarray(case.thrust_N, dtype=float)
    # libm's cos/sin/atan2 (glibc), not numpy's: numpy takes its own AVX-512 (SVML) code paths on such hosts,
    # whose last bits differ from an AVX2 host's (issue 29 A.2; on an AVX2 host the two are identical)
    cphi = np.array([math.cos(math.radians(x)) for x in np.atleast_1d(case.phi_deg)])
    sphi = np.array([math.sin(math.radians(x)) for x in np.atleast_1d(case.phi_deg)])

    def sides(Y):
        """Side lengths, rates, angles and tensions for states Y (n, 12)."""
        P = Y[:, :6].reshape(-1, 3, 2)
        V = Y[:, 6:].reshape(-1, 3, 2)
        d = np.roll(P, -1, axis=1) - P  # d_k = r_{k+1} - r_k
        dv = np.roll(V, -1, axis=1) - V
        l = np.sqrt((d * d).sum(2))
        e = d / l[..., None]
        ldot = (e * dv).sum(2)
        thdot = (d[..., 0] * dv[..., 1] - d[..., 1] * dv[..., 0]) / (l * l)
        theta = np.array([math.atan2(a, b) for a, b in zip(e[..., 1].ravel(), e[..., 0].ravel())]).reshape(l.shape)
        T = np.maximum(T_min, M * l * (thdot + w) ** 2 / 9.0 + p * (l - L_d) + wf * ldot)
        return l, ldot, theta, thdot, T

    law = np.array([p, wf, L_d, T_min], dtype=float)
    thrust = np.array([F, cphi, sphi], dtype=float)

    def rhs(t, y, thrust_on):
        out = np.empty(12)
        planar_rhs(t, y, m, w, law, thrust, thrust_on, out)
        return out

    return rhs, sides


@dataclass(frozen=True)
class NominalSummary:
    """Scalar results of the nominal program (SI units; rates in 1/s)."""

    tau_e: float
    t_e_s: float
    l_te_m: float
    thetadot_te: float
    omega_final: float
    omega_final_rel: float
    omega_final_analytic: float
    omega_final_analytic_literal: float
    t99_s: float
    tension_max_N: float
    propellant_kg: float
    aperiodic: bool
    aperiodicity_ratio: float
    aperiodicity_message: str
    ldot_min_after_te_mps: float
    l_final_m: tuple
    closed_form_max_rel_err_l: float
    closed_form_max_rel_err_omega: float


@dataclass(frozen=True)
class NominalProgram:
    """Tables of the nominal program on a uniform grid t_s (shape (n,)), per tether arrays (n, 3)."""

    case: Case
    t_s: np.ndarray
    l_m: np.ndarray
    ldot_mps: np.ndarray
    theta_rad: np.ndarray
    thetadot_radps: np.ndarray
    T_N: np.ndarray
    summary: NominalSummary

    def to_frame(self):
        import pandas as pd

        cols = {"t_s": self.t_s}
        for k in range(3):
            cols[f"l_{k + 1}_m"] = self.l_m[:, k]
            cols[f"ldot_{k + 1}_mps"] = self.ldot_mps[:, k]
            cols[f"theta_{k + 1}_rad"] = self.theta_rad[:, k]
            cols[f"thetadot_{k + 1}_radps"] = self.thetadot_radps[:, k]
            cols[f"T_{k + 1}_N"] = self.T_N[:, k]
        return pd.DataFrame(cols)

    def write_parquet(self, path) -> None:
        """Write the table with the case and the summary as JSON in the file metadata (atomic, through
        :mod:`mc.paths`: a path that exists and is not a regular file is refused)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(self.to_frame(), preserve_index=False)
        units = {"t_s": "s"}
        for k in range(1, 4):
            units.update(
                {
                    f"l_{k}_m": "m",
                    f"ldot_{k}_mps": "m/s",
                    f"theta_{k}_rad": "rad",
                    f"thetadot_{k}_radps": "1/s (relative to the orbital frame)",
                    f"T_{k}_N": "N",
                }
            )
        meta = dict(table.schema.metadata or {})
        meta[b"tether_mc.case"] = json.dumps(asdict(self.case)).encode()
        meta[b"tether_mc.summary"] = json.dumps(asdict(self.summary)).encode()
        meta[b"tether_mc.units"] = json.dumps(units).encode()
        table = table.replace_schema_metadata(meta)
        write_atomic_with(path, lambda tmp: pq.write_table(table, tmp))


MAX_PROGRAM_ROWS = 10_000_000
"""Bound of the nominal program's table (rows on its uniform grid, t_end_s / dt + 1): 1e7 rows, ~4 GB."""
PROGRAM_BYTES_PER_ROW = 400
"""Memory one program row costs while it is computed (grid, solver output, sides, angles, tensions; bytes)."""
MAX_GRID_POINTS = 5_000_000
"""Bound of a run's output grid (points kept in its history): 5e6 points, ~4 GB."""


def _grid_bytes_per_point() -> int:
    """Memory one output point of the geocentric run costs: its state, the interval extremes of the
    observer and the derived channels (float64)."""
    from mc.core import geocentric as geo  # noqa: PLC0415 - only the layout constants

    return 8 * (geo.N_STATE + 2 * geo.N_EXT_CH + 20)


def _size(nbytes: float) -> str:
    for unit, f in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if nbytes >= f:
            return f"{nbytes / f:.3g} {unit}"
    return f"{nbytes / 2**10:.3g} KiB"


def check_sizes(case: Case, *, dt_s: float = 0.1, t_end_s: float | None = None, what: str | None = None) -> None:
    """Bounds before allocation: the nominal program's table (t_end_s / dt_s + 1 rows) and a run's output
    grid (n_out points, or about t_end_s / min(dt_out_deploy_s, dt_out_settled_s) with n_out = 0) must stay
    within :data:`MAX_PROGRAM_ROWS` and :data:`MAX_GRID_POINTS`.  Raises :class:`NominalError` (one line
    with the memory the table would need; exit 2) before anything is allocated."""
    where = what or f"case {case.name!r}"
    t_end = float(case.t_end_s if t_end_s is None else t_end_s)
    rows = t_end / dt_s + 1
    if not rows <= MAX_PROGRAM_ROWS:
        raise NominalError(
            f"{where}: t_end_s = {t_end:g} s gives a nominal program of {rows:.3g} rows "
            f"(step {dt_s:g} s) needing ~{_size(rows * PROGRAM_BYTES_PER_ROW)}; the limit is "
            f"{MAX_PROGRAM_ROWS:.0e} rows (~{_size(MAX_PROGRAM_ROWS * PROGRAM_BYTES_PER_ROW)}); "
            f"shorten t_end_s"
        )
    if case.n_out >= 2:
        pts, how = float(case.n_out), f"n_out = {case.n_out}"
    else:
        step = min(case.dt_out_deploy_s, case.dt_out_settled_s)
        pts, how = math.ceil(t_end / step) + 2, f"t_end_s / {step:g} s (dt_out_*_s)"
    if not pts <= MAX_GRID_POINTS:
        raise NominalError(
            f"{where}: the output grid ({how}) has {pts:.3g} points needing "
            f"~{_size(pts * _grid_bytes_per_point())}; the limit is {MAX_GRID_POINTS:.0e} points "
            f"(~{_size(MAX_GRID_POINTS * _grid_bytes_per_point())}); lower n_out or t_end_s, "
            f"or raise dt_out_deploy_s / dt_out_settled_s"
        )


def compute_nominal(
    case: Case, *, dt_s: float = 0.1, t_end_s: float | None = None, rtol: float = 1e-10, atol: float = 1e-9
) -> NominalProgram:
    """Integrate the planar Lagrange model with the tension law (3.1) and relay thrust (3.2).

    SciPy's DOP853 integrates the two arcs [0, t_e] and [t_e, t_end] separately so that the thrust
    switch (3.2) is a segment boundary.  The tables are sampled on a uniform grid of step ``dt_s``
    (the geocentric reel controller (4.5) interpolates them).
    """
    check_sizes(case, dt_s=dt_s, t_end_s=t_end_s)  # before the grid is allocated
    t_end = case.t_end_s if t_end_s is None else t_end_s
    rhs_raw, sides = _make_rhs(case)
    budget = int(case.nominal_max_rhs_evals)
    count = [0, 0.0]

    def rhs(t, y, thrust_on):  # the budget is a count (deterministic), not seconds
        count[0] += 1
        count[1] = t
        if count[0] > budget:
            raise _BudgetExhausted
        return rhs_raw(t, y, thrust_on)

    if not t_end >= dt_s:  # issue 29 C.10: t_end_s = 1e-9 died of "internal: segment end not sampled"
        raise NominalError(
            f"case {case.name!r}: t_end_s = {t_end:g} s is shorter than the nominal program's grid step "
            f"({dt_s:g} s): nothing to deploy"
        )
    y0 = initial_state_planar(case)
    n = int(round(t_end / dt_s)) + 1
    t_grid = np.linspace(0.0, t_end, n)
    t_e = case.t_e_s
    segs = []
    for ta, tb, on in ((0.0, t_e, True), (t_e, t_end, False)):
        sel = t_grid[(t_grid >= ta) & (t_grid <= tb)]
        if not on:
            sel = sel[sel > ta]
        ends = sel if sel.size and sel[-1] == tb else np.append(sel, tb)  # the arc's end: the next one's start
        try:
            sol = solve_ivp(
                rhs,
                (ta, tb),
                y0,
                method="DOP853",
                rtol=rtol,
                atol=atol,
                t_eval=ends,
                args=(1 if on else 0,),
                dense_output=False,
            )
        except _BudgetExhausted:
            raise NominalError(
                f"case {case.name!r}: nominal program: budget of {budget} right-hand-side "
                f"evaluations (nominal_max_rhs_evals) exhausted at t = {count[1]:.4g} s of "
                f"{t_end:g} s; check the case (thrust_N, L_d_m, l0_m ...) or raise "
                f"nominal_max_rhs_evals"
            ) from None
        if sol.status != 0:
            raise NominalError(
                f"case {case.name!r}: nominal program: integration failed at t = {sol.t[-1]:.4g} s: {sol.message}"
            )
        segs.append(sol.y.T[: sel.size])  # the grid's samples only
        y0 = sol.y[:, -1]
    Y = np.vstack(segs)
    l, ld, th, thd, T = sides(Y)
    th = np.unwrap(th, axis=0)
    w = case.omega_orb_radps
    i_e = int(np.searchsorted(t_grid, t_e))
    l_e = float(l[i_e].mean())
    thd_e = float(thd[i_e].mean())
    Omega_e = thd_e + w
    ap = aperiodicity(case)
    if ap.w_positive and ap.ratio <= 1.0:
        lc, ldc, Oc = closed_form_after_cutoff(
            t_grid[i_e:], t_e, float(l[i_e].mean() - case.L_d_m), float(ld[i_e].mean()), Omega_e, case
        )
        err_l = float(np.max(np.abs(l[i_e:].mean(1) - lc) / lc))
        err_O = float(np.max(np.abs(thd[i_e:].mean(1) + w - Oc) / np.abs(Oc)))
    else:
        err_l = err_O = math.nan
    reached = np.all(l >= 0.99 * case.L_d_m, axis=1)
    t99 = float(t_grid[np.argmax(reached)]) if reached.any() else math.nan
    summary = NominalSummary(
        tau_e=w * t_e,
        t_e_s=t_e,
        l_te_m=l_e,
        thetadot_te=thd_e,
        omega_final=float(thd[-1].mean() + w),
        omega_final_rel=float(thd[-1].mean()),
        omega_final_analytic=limit_rate(l_e, Omega_e, case.L_d_m),
        omega_final_analytic_literal=limit_rate(l_e, thd_e, case.L_d_m),
        t99_s=t99,
        tension_max_N=float(T.max()),
        propellant_kg=float(sum(case.thrust_N) * t_e / case.isp_mps),
        aperiodic=ap.holds,
        aperiodicity_ratio=ap.ratio,
        aperiodicity_message=ap.message,
        ldot_min_after_te_mps=float(ld[i_e:].min()),
        l_final_m=tuple(float(x) for x in l[-1]),
        closed_form_max_rel_err_l=err_l,
        closed_form_max_rel_err_omega=err_O,
    )
    return NominalProgram(case, t_grid, l, ld, th, thd, T, summary)


def deployment_problem(summary: NominalSummary, L_d_m: float, tol_rel: float = FORMED_SIDE_TOL_REL) -> str | None:
    """Why a nominal program does not deploy the formation, in one phrase, or None when it does.

    A program deploys when every final side lies within ``tol_rel`` of ``L_d_m`` (the **formed** rule's
    tolerance), the sides agree within ``tol_rel * L_d_m`` of each other and all of them reached
    0.99 L_d at some time (t99 finite).  A side that reached L_d and collapsed later is caught by its
    final length, not by t99.
    """
    sides = [float(x) for x in summary.l_final_m]
    band = tol_rel * L_d_m
    why = []
    short = [k + 1 for k, x in enumerate(sides) if not abs(x - L_d_m) <= band]
    if short:
        which = ", ".join(str(k) for k in short)
        at = ", ".join(f"{sides[k - 1]:.1f}" for k in short)
        why.append(
            f"side{'s' if len(short) > 1 else ''} {which} end{'' if len(short) > 1 else 's'} at {at} m, "
            f"not within {100 * tol_rel:g} % of L_d = {L_d_m:g} m"
        )
    spread = max(sides) - min(sides)
    if not spread <= band:
        why.append(f"the sides disagree by {spread:.1f} m (> {band:g} m)")
    if not math.isfinite(summary.t99_s):
        why.append("t99 = nan (the sides never all reach 0.99 L_d)")
    return "; ".join(why) or None


def check_deploys(program: NominalProgram, what: str | None = None) -> None:
    """Refuse a nominal program that does not deploy (:func:`deployment_problem`): raises
    :class:`mc.errors.NotDeployed` (one line naming the case and the reason; exit 1) before any run."""
    why = deployment_problem(program.summary, program.case.L_d_m)
    if why:
        raise NotDeployed(
            f"{what or f'case {program.case.name!r}'}: the nominal program does not deploy: {why}; change the "
            f"program (thrust_N, t_e_s, T_min_N, v_sep_mps, p_kgps2, w_kgps) until `mc nominal` passes"
        )
