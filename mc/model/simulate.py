"""One geocentric deployment: set-up -> numba integrator -> per-run outputs (the solver layer).

``run_case(case, program=None)`` flies one case.  The nominal program the reels track is, by default,
computed from ``case`` itself; a campaign passes the program designed once from its undispersed base
case (``mc.campaign.SimulatorRunner``), because the controller does not know the dispersed truth.
"""
from __future__ import annotations

import functools
import json
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .case import Case
from ..core import geocentric as g
from ..core import models
from ..core.dopri5 import integrate
from ..core.status import OK, describe
from .geosetup import GeoSetup, build_setup
from .nominal import NominalProgram, compute_nominal
from mc.paths import check_output_file, write_atomic_with

__all__ = ["run_case", "SimResult", "nominal_program_for", "derived_channels", "write_history",
           "FORMED_RULE"]

MAX_RHS_EVALS = 100_000_000
"""Per-run budget of right-hand-side evaluations (~100x the nominal run's cost)."""
MAX_EVENTS = 2_000_000
"""Per-run budget of located mode switches (a Zeno-like chatter ends the run as a failure)."""
SIDE_TOL_REL = 0.01
"""formed: every final side within 1 % of L_d (issue 3)."""
WRAP_MAX_DEG = 90.0
"""formed: a tether never makes more than 90 deg with the outward normal at its attachment point
after deployment (beyond it the straight tether would pass through the sphere: the model is invalid)."""
FORMED_RULE = ("status ok; every final side |Delta r_k| within 1 % of L_d; no taut->slack switch after "
               "t_settle (the nominal program's t99); every tether within 90 deg of the outward normal at "
               "both attachment points after t_settle")


@functools.lru_cache(maxsize=8)
def _nominal_cached(case: Case) -> NominalProgram:
    return compute_nominal(case)


def nominal_program_for(case: Case) -> NominalProgram:
    """The nominal program the reels of ``case`` track: that of ``case.program_case`` when set (the
    controller does not know the perturbed truth), else of ``case`` itself (cached in-process)."""
    if case.program_case:
        from .case import load_case
        return nominal_program_for(load_case(case.program_case))
    return _nominal_cached(_program_key(case))


PROGRAM_FIELDS = ("masses_kg", "altitude_m", "L_d_m", "l0_m", "theta0_deg", "v_sep_mps", "dv_r1_mps", "dv_r3_mps",
                  "omega0_radps", "thrust_N", "phi_deg", "t_e_s", "isp_mps", "p_kgps2", "w_kgps", "T_min_N",
                  "t_end_s")
"""Case fields the nominal program (planar Lagrange model) depends on."""


def _program_key(case: Case) -> Case:
    """The case with every field the program does not use reset to its default (cache key)."""
    return Case(**{f: getattr(case, f) for f in PROGRAM_FIELDS})


@dataclass
class SimResult:
    """Output of one run: ``summary`` scalars, ``history`` on the output grid (campaign channels),
    ``full`` every channel on the output grid (for ``mc simulate --out``)."""
    summary: dict
    history: dict
    full: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)


def derived_channels(y_out: np.ndarray, t: np.ndarray, setup: GeoSetup) -> dict:
    """Derived channels on the grid: alpha, alpha_prev (deg), tensions (N), sides (m), spins (1/s)."""
    n = len(t)
    work = np.zeros(64)
    ang = np.full((n, 9), np.nan)
    side = np.full((n, 3), np.nan)
    T = np.full((n, 3), np.nan)
    om = np.full(n, np.nan)
    om_rel = np.full(n, np.nan)
    Cs = setup.params[g.P_CS]
    ok = np.all(np.isfinite(y_out), axis=1)
    for i in np.flatnonzero(ok):
        y = y_out[i]
        g.tether_geometry(y, setup.params, work)
        g.alpha_angles(y, setup.params, work, work[48:57])
        ang[i] = work[48:57]
        side[i] = work[27:30]
        L = y[g.OFF_REEL:g.OFF_REEL + 6:2]
        T[i] = Cs * np.maximum(work[27:30] - L, 0.0) / L
        om[i], om_rel[i] = g.formation_spin(y, setup.params, setup.n_hat_orbit)
    return dict(alpha=np.degrees(ang[:, 0:3]), alpha_prev=np.degrees(ang[:, 3:6]),
                wrap_back=np.degrees(ang[:, 6:9]), side=side, T=T, omega=om, omega_rel=om_rel)


def _simulate(case: Case, program: NominalProgram, *, t_settle_s=None):
    setup = build_setup(case, program, t_settle_s=t_settle_s)
    t_out = np.linspace(0.0, case.t_end_s, case.n_out)
    y_out = np.empty((case.n_out, g.N_STATE))
    stats = np.zeros(g.N_STATS)
    g.init_stats(stats)
    modes = setup.modes0.copy()
    t_stops = np.array([case.t_e_s])
    t0 = time.perf_counter()
    status, t_reached, n_acc, n_rej, n_rhs, n_ev = integrate(
        models.MODEL_GEOCENTRIC, setup.y0, modes, setup.params, 0.0, case.t_end_s, t_stops, t_out,
        case.rtol, setup.atol, -1.0, -1.0, MAX_RHS_EVALS, MAX_EVENTS, stats, y_out)
    wall = time.perf_counter() - t0
    return setup, t_out, y_out, stats, dict(status=int(status), t_reached=float(t_reached), steps=int(n_acc),
                                             rejected=int(n_rej), rhs_evals=int(n_rhs), events=int(n_ev),
                                             wall_s=wall)


def run_case(case: Case, program: NominalProgram | None = None, *, history: bool = True,
             full: bool = False, t_settle_s: float | None = None) -> SimResult:
    """Simulate one deployment (eqs 4.1-4.10, 5.1-5.4) and extract its outputs.

    Never raises for a numerical failure: the integrator's status code becomes ``status`` and
    ``fail_reason`` and the outputs that could not be computed are NaN.
    """
    if program is None:
        program = nominal_program_for(case)
    setup, t, y_out, stats, info = _simulate(case, program, t_settle_s=t_settle_s)
    ch = derived_channels(y_out, t, setup)
    status = info["status"]
    L_d = case.L_d_m
    side_end = ch["side"][-1]
    deg = math.degrees
    s = dict(status=status, fail_reason="" if status == OK else describe(status))
    s["omega_final"] = float(ch["omega"][-1])
    s["omega_final_rel"] = float(ch["omega_rel"][-1])
    for k in range(3):
        s[f"side_final_{k + 1}"] = float(side_end[k])
    s["alpha_max_deg"] = deg(stats[g.S_ALPHA_MAX_AFTER])
    s["alpha_prev_dev_max_deg"] = deg(stats[g.S_APREV_DEV_MAX_AFTER])
    s["alpha_max_all_deg"] = deg(stats[g.S_ALPHA_MAX_ALL])
    s["alpha_prev_dev_max_all_deg"] = deg(stats[g.S_APREV_DEV_MAX_ALL])
    s["wrap_max_after_deg"] = deg(stats[g.S_WRAP_MAX_AFTER])
    s["tension_max_N"] = float(stats[g.S_TMAX])
    s["tension_min_after_deploy_N"] = float(stats[g.S_TMIN_AFTER]) if math.isfinite(stats[g.S_TMIN_AFTER]) else math.nan
    s["slack_events_after_deploy"] = int(stats[g.S_SLACK_AFTER])
    s["slack_events_total"] = int(stats[g.S_SLACK_ALL])
    s["first_slack_s"] = float(stats[g.S_FIRST_SLACK_T])
    s["last_slack_s"] = float(stats[g.S_LAST_SLACK_T])
    s["reel_stops"] = int(stats[g.S_LOCKS])
    s["reel_restarts"] = int(stats[g.S_UNLOCKS])
    s["body_rate_max_radps"] = float(stats[g.S_WMAX])
    s["dist_min_m"] = float(stats[g.S_DMIN])
    s["t_settle_s"] = setup.t_settle_s
    if status != OK:
        for key in ("omega_final", "omega_final_rel", "side_final_1", "side_final_2", "side_final_3"):
            s[key] = math.nan
    sides_ok = bool(np.all(np.abs(side_end - L_d) <= SIDE_TOL_REL * L_d)) if status == OK else False
    s["formed"] = bool(status == OK and sides_ok and s["slack_events_after_deploy"] == 0
                       and s["wrap_max_after_deg"] < WRAP_MAX_DEG)
    s.update(steps=info["steps"], rejected=info["rejected"], rhs_evals=info["rhs_evals"],
             events=info["events"], t_reached_s=info["t_reached"], wall_s=info["wall_s"])
    hist = {}
    if history:
        hist["t"] = t
        for k in range(3):
            hist[f"alpha_{k + 1}"] = ch["alpha"][:, k]
            hist[f"alpha_prev_{k + 1}"] = ch["alpha_prev"][:, k]
            hist[f"T_{k + 1}"] = ch["T"][:, k]
            hist[f"L_{k + 1}"] = y_out[:, g.OFF_REEL + 2 * k]
        hist["omega"] = ch["omega"]
    full_d, units = {}, {}

    def put(name, values, unit):
        full_d[name] = values
        units[name] = unit

    if full:
        put("t_s", t, "s")
        for k in range(3):
            o, n = g.SAT_STRIDE * k, k + 1
            for c, ax in enumerate("xyz"):
                put(f"rho_{n}_{ax}_m", y_out[:, o + c], "m")
                put(f"v_{n}_{ax}_mps", y_out[:, o + 3 + c], "m/s")
                put(f"w_{n}_{ax}_radps", y_out[:, o + 15 + c], "1/s")
            for i in range(9):
                put(f"E_{n}_{i // 3}{i % 3}", y_out[:, o + 6 + i], "-")
            put(f"L_{n}_m", y_out[:, g.OFF_REEL + 2 * k], "m")
            put(f"Ldot_{n}_mps", y_out[:, g.OFF_REEL + 2 * k + 1], "m/s")
            put(f"side_{n}_m", ch["side"][:, k], "m")
            put(f"T_{n}_N", ch["T"][:, k], "N")
            put(f"alpha_{n}_deg", ch["alpha"][:, k], "deg")
            put(f"alpha_prev_{n}_deg", ch["alpha_prev"][:, k], "deg")
            put(f"l_nom_{n}_m", np.interp(t, program.t_s, program.l_m[:, k]), "m")
            put(f"ldot_nom_{n}_mps", np.interp(t, program.t_s, program.ldot_mps[:, k]), "m/s")
        put("omega_radps", ch["omega"], "1/s (absolute)")
        put("omega_rel_radps", ch["omega_rel"], "1/s (relative to the orbital frame)")
    return SimResult(s, hist, full_d, units)


def write_history(res: SimResult, case: Case, path) -> None:
    """Write the full time history (atomic, through :mod:`mc.paths`)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    table = pa.table({k: np.asarray(v) for k, v in res.full.items()})
    meta = {b"tether_mc.units": json.dumps(res.units).encode(),
            b"tether_mc.case": json.dumps(asdict(case)).encode(),
            b"tether_mc.summary": json.dumps(_clean(res.summary)).encode()}
    table = table.replace_schema_metadata(meta)
    write_atomic_with(path, lambda tmp: pq.write_table(table, tmp))


def _clean(d):
    out = {}
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        elif hasattr(v, "item"):
            v = v.item()
        out[k] = v
    return out
