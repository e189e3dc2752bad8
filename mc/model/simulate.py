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
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, make_dataclass

import numpy as np

from .case import Case
from ..core import geo_chain_model as gc
from ..core import geo_chain_observer as gco
from ..core import geocentric as geo
from ..core import models
from ..core.rk import Record, controls, integrate
from ..status import OK, describe
from .geosetup import GeoSetup, build_setup
from .nominal import FORMED_SIDE_TOL_REL, NominalProgram, compute_nominal
from mc.outputs import HISTORY, SUMMARY
from mc.paths import write_atomic_with

__all__ = ["run_case", "SimResult", "nominal_program_for", "derived_channels", "write_history", "FORMED_RULE"]

SIDE_TOL_REL = FORMED_SIDE_TOL_REL
"""formed: every final side within 1 % of L_d (docs/MODEL.md, definition of **formed**)."""
WRAP_MAX_DEG = 90.0
"""formed: a tether never makes more than 90 deg with the outward normal at its attachment point
after deployment (beyond it the straight tether would pass through the sphere: the model is invalid)."""
FORMED_RULE = (
    "status ok; every final side |Delta r_k| within 1 % of L_d; no taut->slack switch after "
    "t_settle (the nominal program's t99); every tether within 90 deg of the outward normal at "
    "both attachment points after t_settle"
)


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


PROGRAM_FIELDS = (
    "masses_kg",
    "altitude_m",
    "L_d_m",
    "l0_m",
    "theta0_deg",
    "v_sep_mps",
    "dv_r1_mps",
    "dv_r3_mps",
    "omega0_radps",
    "thrust_N",
    "phi_deg",
    "t_e_s",
    "isp_mps",
    "p_kgps2",
    "w_kgps",
    "T_min_N",
    "t_end_s",
    "nominal_max_rhs_evals",
)
"""Case fields the nominal program (planar Lagrange model) depends on."""


def _program_key(case: Case) -> Case:
    """The case with every field the program does not use reset to its default (cache key)."""
    return Case(**{f: getattr(case, f) for f in PROGRAM_FIELDS})


_PY_TYPE = {"float64": float, "float32": float, "int64": int, "int32": int, "bool": bool, "string": str}


def _summary_doc() -> str:
    lines = [
        "The scalar outputs of one run, one field per column of the output contract (mc.outputs.SUMMARY).",
        "",
        "Read a field as an attribute (``s.omega_final``) or as a mapping key (``s['omega_final']``,",
        "``dict(s)``: the shape a campaign runner returns).  NaN where the run could not compute it.",
        "",
        "Fields (unit: description):",
    ]
    lines += [f"    {o.name} ({o.unit}): {o.description}" for o in SUMMARY]
    return "\n".join(lines)


class _MappingView(Mapping):
    """Read-only mapping over a dataclass's fields (kept so that ``summary[name]`` still works)."""

    __slots__ = ()

    def __getitem__(self, key):
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return iter(self.__dataclass_fields__)

    def __len__(self):
        return len(self.__dataclass_fields__)


RunSummary = make_dataclass(
    "RunSummary", [(o.name, _PY_TYPE[o.dtype]) for o in SUMMARY], bases=(_MappingView,), frozen=True
)
RunSummary.__module__, RunSummary.__doc__ = __name__, _summary_doc()


@dataclass(frozen=True)
class SimResult:
    """The result of one run (:func:`run_case`).

    summary: a :class:`RunSummary`, one field per column of the output contract
             (:data:`mc.outputs.SUMMARY` gives the unit and description of each; e.g. ``omega_final``
             in 1/s, ``side_final_k`` in m, ``alpha_max_deg`` in deg, ``tension_max_N`` in N);
             ``status`` 0 means the integration reached t_end, otherwise ``fail_reason`` says why
             (:mod:`mc.status`).
    history: channel name -> array on the output grid (:data:`mc.outputs.HISTORY`: ``t`` in s,
             ``L_k`` in m, ``omega`` in 1/s, ``T_k_min/max`` in N, ``alpha_k_min/max`` in deg; empty
             with ``history=False``).  :meth:`history_frame` gives it as a DataFrame.
    full:    with ``full=True``, every state and derived channel on the output grid (``mc simulate --out``).
    units:   channel name -> SI unit of ``full``.
    """

    summary: RunSummary
    history: dict
    full: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)

    @property
    def status(self) -> int:
        """The run's status code (0: reached t_end; :func:`mc.status.describe` names the others)."""
        return int(self.summary.status)

    @property
    def fail_reason(self) -> str:
        """One-line reason of a non-zero status ('' when ok)."""
        return self.summary.fail_reason

    @property
    def ok(self) -> bool:
        """True when the integration reached t_end (status 0)."""
        return self.status == OK

    def history_frame(self):
        """``history`` as a pandas DataFrame (one row per output time), units in ``.attrs["units"]``."""
        import pandas as pd
        from ..outputs import unit_of

        df = pd.DataFrame({k: np.asarray(v) for k, v in self.history.items()})
        df.attrs["units"] = {c: unit_of(c) for c in df.columns}
        return df


def derived_channels(y_out: np.ndarray, t: np.ndarray, setup: GeoSetup) -> dict:
    """Derived channels on the grid: alpha, alpha_prev (deg), tensions (N), sides (m), spins (1/s)."""
    n = len(t)
    work = np.zeros(geo.N_WORK)
    ang = np.full((n, 9), np.nan)
    side = np.full((n, 3), np.nan)
    T = np.full((n, 3), np.nan)
    om = np.full(n, np.nan)
    om_rel = np.full(n, np.nan)
    geo.grid_channels(
        np.ascontiguousarray(y_out[:, : geo.N_STATE], dtype=np.float64),
        setup.params,
        np.ascontiguousarray(setup.n_hat_orbit, dtype=np.float64),
        work,
        ang,
        side,
        T,
        om,
        om_rel,
    )
    if setup.model == gc.MODEL_GEOCENTRIC_CHAIN:  # tensions and angles of the lumped-mass tethers (D20)
        y_c = np.ascontiguousarray(y_out, dtype=np.float64)
        modes = np.zeros(setup.modes0.size, dtype=np.int64)
        gco.chain_grid_channels(
            y_c, np.asarray(t, dtype=np.float64), setup.params, modes, np.zeros(gc.GC_N_WORK), ang, T
        )
    return dict(
        alpha=np.degrees(ang[:, 0:3]),
        alpha_prev=np.degrees(ang[:, 3:6]),
        wrap_back=np.degrees(ang[:, 6:9]),
        side=side,
        T=T,
        omega=om,
        omega_rel=om_rel,
    )


_fresh_core_cache = functools.lru_cache(maxsize=1)(models.drop_stale_caches)
"""Once per process, before the first integration (numba loads its disk cache on the first call)."""


def _simulate(case: Case, program: NominalProgram, *, t_settle_s=None):
    _fresh_core_cache()
    setup = build_setup(case, program, t_settle_s=t_settle_s)
    t_out = setup.t_out
    y_out = np.empty((t_out.size, setup.y0.size))
    stats = np.zeros(geo.ext_stats_size(t_out.size))
    geo.init_stats(stats)
    modes = setup.modes0.copy()
    t_stops = np.array([case.t_e_s])
    ctl = controls(
        case.rtol, setup.atol, max_rhs=case.max_rhs_evals, max_events=case.max_events, high_order=case.high_order
    )
    t0 = time.perf_counter()
    status, t_reached, n_acc, n_rej, n_rhs, n_ev = integrate(
        setup.model, setup.y0, modes, setup.params, 0.0, case.t_end_s, ctl, Record(t_stops, t_out, y_out, stats)
    )
    wall = time.perf_counter() - t0
    return (
        setup,
        t_out,
        y_out,
        stats,
        dict(
            status=int(status),
            t_reached=float(t_reached),
            n_accepted=int(n_acc),
            n_rejected=int(n_rej),
            n_rhs=int(n_rhs),
            n_events=int(n_ev),
            wall=wall,
        ),
    )


def _stat_index(src: str) -> int:
    """``S_NAME`` or ``S_NAME+k`` (mc.outputs sources) -> index into the stats array."""
    name, _, k = src.partition("+")
    return getattr(geo, name) + (int(k) if k else 0)


def _interval_extremes(stats, t, ch, setup) -> dict:
    """History channels of the interval extremes (mc.outputs ``ext:`` sources), each merged with the grid
    sample at its right end, so that an interval no step ended in still holds the sampled value.
    Tensions in N, angles in deg.  NaN beyond the time the integration reached."""
    n = t.size
    ext = geo.ext_extremes(stats, n)
    samples = {geo.EXT_T: ch["T"], geo.EXT_ALPHA: np.radians(ch["alpha"]), geo.EXT_APREV: np.radians(ch["alpha_prev"])}
    out = {}
    for o in HISTORY:
        if not o.source.startswith("ext:"):
            continue
        _, chan, side = o.source.split(":")
        c = _stat_index(chan)
        base, k = (
            (geo.EXT_T, c - geo.EXT_T)
            if c < geo.EXT_ALPHA
            else ((geo.EXT_ALPHA, c - geo.EXT_ALPHA) if c < geo.EXT_APREV else (geo.EXT_APREV, c - geo.EXT_APREV))
        )
        smp = samples[base][:, k]
        ok = np.isfinite(smp)
        if side == "min":
            v = np.where(ok, np.fmin(ext[:, c, 0], smp), np.nan)
        else:
            v = np.where(ok, np.fmax(ext[:, c, 1], smp), np.nan)
        out[o.name] = np.degrees(v) if o.conv == "deg" else v
    return out


def _fold_samples(stats, t, ch, t_settle):
    """Fold the grid samples (dense output between steps) into the running extremes, so that the summary's
    peaks are the maxima over exactly the states the histories hold (step ends, events, grid points)."""
    T = ch["T"]
    a = np.radians(ch["alpha"])
    dev = np.abs(np.radians(ch["alpha_prev"]) - math.pi / 3)
    ok = np.all(np.isfinite(T), axis=1) & np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(dev), axis=1)
    if not ok.any():
        return
    after = ok & (t > t_settle)
    stats[geo.S_TMAX] = max(stats[geo.S_TMAX], T[ok].max())
    stats[geo.S_ALPHA_MAX_ALL] = max(stats[geo.S_ALPHA_MAX_ALL], a[ok].max())
    stats[geo.S_APREV_DEV_MAX_ALL] = max(stats[geo.S_APREV_DEV_MAX_ALL], dev[ok].max())
    for k in range(3):
        i = int(np.flatnonzero(ok)[np.argmax(T[ok, k])])
        if T[i, k] > stats[geo.S_TMAX_K + k]:
            stats[geo.S_TMAX_K + k] = T[i, k]
            stats[geo.S_TMAX_T_K + k] = t[i]
    if after.any():
        stats[geo.S_ALPHA_MAX_AFTER] = max(stats[geo.S_ALPHA_MAX_AFTER], a[after].max())
        stats[geo.S_APREV_DEV_MAX_AFTER] = max(stats[geo.S_APREV_DEV_MAX_AFTER], dev[after].max())
        stats[geo.S_TMIN_AFTER] = min(stats[geo.S_TMIN_AFTER], T[after].min())


def run_case(
    case: Case,
    program: NominalProgram | None = None,
    *,
    history: bool = True,
    full: bool = False,
    t_settle_s: float | None = None,
) -> SimResult:
    """Simulate one deployment (eqs 4.1-4.10, 5.1-5.4) and extract its outputs.

    The summary and the histories are built from the output contract (mc.outputs): every column it
    lists, nothing else.  Never raises for a numerical failure: the integrator's status code becomes
    ``status`` and ``fail_reason`` and the outputs that could not be computed are NaN.

    Parameters
    ----------
    case : Case
        The deployment to fly (SI units).
    program : NominalProgram, optional
        The nominal program the reels track (default: the program designed from ``case`` itself,
        :func:`nominal_program_for`).
    history : bool
        Keep the time histories on the output grid.
    full : bool
        Also every state and derived channel (``mc rerun --out``).
    t_settle_s : float, optional
        Time in s from which the settled-phase statistics count (default: the program's t99_s).

    Returns
    -------
    SimResult
        ``.ok`` / ``.status`` / ``.fail_reason``, ``.summary`` (a :class:`RunSummary`: one typed field per
        output with its unit in the class docstring), ``.history`` and ``.history_frame()``.
    """
    if program is None:
        program = nominal_program_for(case)
    setup, t, y_out, stats, info = _simulate(case, program, t_settle_s=t_settle_s)
    ch = derived_channels(y_out, t, setup)
    _fold_samples(stats, t, ch, setup.t_settle_s)
    status = info["status"]
    ok = status == OK
    L_d = case.L_d_m
    side_end = ch["side"][-1]
    restarts = stats[geo.S_UNLOCKS]
    derived = dict(
        omega_final=float(ch["omega"][-1]) if ok else math.nan,
        omega_final_rel=float(ch["omega_rel"][-1]) if ok else math.nan,
        stickslip_duration_s=float(stats[geo.S_LAST_SLACK_T] - stats[geo.S_FIRST_SLACK_T])
        if stats[geo.S_SLACK_ALL] > 0
        else 0.0,
        reel_cycling_span_s=float(stats[geo.S_LAST_RESTART_T] - stats[geo.S_FIRST_STOP_T]) if restarts > 0 else 0.0,
        budget_used_frac=max(info["n_rhs"] / max(case.max_rhs_evals, 1), info["n_events"] / max(case.max_events, 1)),
    )
    for k in range(3):
        derived[f"side_final_{k + 1}"] = float(side_end[k]) if ok else math.nan
    sides_ok = bool(np.all(np.abs(side_end - L_d) <= SIDE_TOL_REL * L_d)) if ok else False
    derived["formed"] = bool(
        ok and sides_ok and stats[geo.S_SLACK_AFTER] == 0 and math.degrees(stats[geo.S_WRAP_MAX_AFTER]) < WRAP_MAX_DEG
    )
    s = _summary_values(status, stats, derived, info, setup)
    hist = _history_values(stats, t, ch, setup, y_out) if history else {}
    full_d, units = _full_channels(t, y_out, ch, program) if full else ({}, {})
    return SimResult(RunSummary(**s), hist, full_d, units)


def _summary_values(status, stats, derived, info, setup) -> dict:
    """The summary row by the output contract (mc.outputs SUMMARY): each column from its source."""
    ok = status == OK
    s = {}
    for o in SUMMARY:
        kind, _, src = o.source.partition(":")
        if o.name == "fail_reason":
            v = "" if ok else describe(status)
        elif kind == "stats":
            x = float(stats[_stat_index(src)])
            if o.conv == "deg":
                v = float(np.degrees(x))
            elif o.conv == "count":
                v = int(x)
            elif o.conv == "time":
                v = x if x >= 0.0 else math.nan
            else:
                v = x if math.isfinite(x) else math.nan
        elif kind == "derived":
            v = derived[src]
        elif kind == "integrator":
            v = info[src]
        elif kind == "setup":
            v = float(getattr(setup, src))
        else:  # pragma: no cover - the contract test lists the kinds
            raise AssertionError(o.source)
        s[o.name] = v
    return s


def _history_values(stats, t, ch, setup, y_out) -> dict:
    """The histories by the output contract (mc.outputs HISTORY) on the output grid t."""
    hist = {}
    ext = _interval_extremes(stats, t, ch, setup)
    for o in HISTORY:
        kind, _, src = o.source.partition(":")
        if kind == "ext":
            hist[o.name] = ext[o.name]
        elif src == "t_out":
            hist[o.name] = t
        elif src == "omega":
            hist[o.name] = ch["omega"]
        elif src.startswith("L_"):
            hist[o.name] = y_out[:, geo.OFF_REEL + 2 * (int(src[2:]) - 1)]
        else:  # pragma: no cover
            raise AssertionError(o.source)
    return hist


def _full_channels(t, y_out, ch, program) -> tuple[dict, dict]:
    """Every state and derived channel with its unit (``mc rerun --out``): (values, units)."""
    full_d, units = {}, {}

    def put(name, values, unit):
        full_d[name] = values
        units[name] = unit

    put("t_s", t, "s")
    for k in range(3):
        o, n = geo.SAT_STRIDE * k, k + 1
        for c, ax in enumerate("xyz"):
            put(f"rho_{n}_{ax}_m", y_out[:, o + geo.OFF_RHO + c], "m")
            put(f"v_{n}_{ax}_mps", y_out[:, o + geo.OFF_V + c], "m/s")
            put(f"w_{n}_{ax}_radps", y_out[:, o + geo.OFF_W + c], "1/s")
        for i in range(9):
            put(f"E_{n}_{i // 3}{i % 3}", y_out[:, o + geo.OFF_E + i], "-")
        put(f"L_{n}_m", y_out[:, geo.OFF_REEL + 2 * k], "m")
        put(f"Ldot_{n}_mps", y_out[:, geo.OFF_REEL + 2 * k + 1], "m/s")
        put(f"side_{n}_m", ch["side"][:, k], "m")
        put(f"T_{n}_N", ch["T"][:, k], "N")
        put(f"alpha_{n}_deg", ch["alpha"][:, k], "deg")
        put(f"alpha_prev_{n}_deg", ch["alpha_prev"][:, k], "deg")
        put(f"l_nom_{n}_m", np.interp(t, program.t_s, program.l_m[:, k]), "m")
        put(f"ldot_nom_{n}_mps", np.interp(t, program.t_s, program.ldot_mps[:, k]), "m/s")
    put("omega_radps", ch["omega"], "1/s (absolute)")
    put("omega_rel_radps", ch["omega_rel"], "1/s (relative to the orbital frame)")
    return full_d, units


def write_history(res: SimResult, case: Case, path) -> None:
    """Write the full time history (atomic, through :mod:`mc.paths`)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({k: np.asarray(v) for k, v in res.full.items()})
    meta = {
        b"tether_mc.units": json.dumps(res.units).encode(),
        b"tether_mc.case": json.dumps(asdict(case)).encode(),
        b"tether_mc.summary": json.dumps(_clean(res.summary)).encode(),
    }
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
