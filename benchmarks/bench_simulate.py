"""Cost and accuracy of one geocentric run (mc.model.simulate.run_case) and of its integrator.

    .venv/bin/python benchmarks/bench_simulate.py            # full: ~10 min on one busy core
    .venv/bin/python benchmarks/bench_simulate.py --quick    # ~2-3 min
    .venv/bin/python benchmarks/bench_simulate.py --n 200 --skip-scipy

Sections (plain-text tables; nothing is asserted):

1. per case (nominal, paper_perturbed, paper_table): CPU time of run_case after JIT warm-up (median
   of --repeat runs, time.process_time; the program is designed once and passed in), accepted and
   rejected steps, RHS evaluations, located events, ns per RHS evaluation inside the integrator (its
   wall time / RHS evaluations, integrator overhead included) and of geo_rhs alone (a numba loop over
   the run's output states), and the error of the final outputs against a tight-tolerance run.
   "Tight" scales EVERY absolute tolerance with rtol (atol x rtol/case.rtol), because atol dominates the
   error weights of most components at small rtol (see the notes printed at the end);
2. scipy.integrate.solve_ivp driving the same model over an event-free window (events make a direct
   comparison impossible: solve_ivp would need the located mode switches): the window starts where
   our run, chained in windows from t = 200 s, first completes a window without a mode switch; the
   modes are those of our run at its start.  DOP853 and RK45 with the numba geo_rhs through a lambda,
   and DOP853 with the plain-NumPy RHS (tests/oracles/reference_rhs.py), at the case's rtol and atol;
   cost per simulated second, ratio to ours on the same window, error against a tight run;
3. tolerance sweep over --n runs of dispersions/default.toml (design 'random', seed 1): each statistic
   at the default tolerances and 100x tighter (rtol and atol), with the change next to the sampling
   (bootstrap) standard error, per-run changes, formed fraction, and the max/median cost ratio.

Timings are per process on a shared machine: compare rows of one invocation, not across runs.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    # PYTHONPATH=OTHER_CHECKOUT runs this script against another checkout (side-by-side figures)
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "oracles"))

import mc  # noqa: E402

if (Path(mc.__file__).parent / "model").is_dir():
    import mc.model.simulate as sim  # noqa: E402
    from mc.model.case import load_case  # noqa: E402
    from mc.model.geosetup import build_setup  # noqa: E402
else:  # a checkout from before the layering (mc/simulate.py), for side-by-side figures
    import mc.simulate as sim  # noqa: E402
    from mc.case import load_case  # noqa: E402
    from mc.geosetup import build_setup  # noqa: E402
from mc.core import geocentric as g  # noqa: E402
from mc.core import models  # noqa: E402
from checkout_compat import Record, controls, integrate  # noqa: E402
from reference_rhs import ReferenceModel  # noqa: E402

CASES = ("nominal", "paper_perturbed", "paper_table")
_BUDGET = sim.Case()
"""The per-run budgets of a run (its case fields max_rhs_evals, max_events) at their defaults."""
TIGHT_RTOL = 1e-11


# ---------------------------------------------------------------- helpers
@contextlib.contextmanager
def atol_scaled(factor: float):
    """Scale every component of the absolute tolerance of run_case (positions, velocities, DCMs, body
    rates, reels): mc.model.geosetup fixes the DCM and rate atol at 1e-9 and the Case has only atol_pos_m."""
    orig = sim.build_setup

    def scaled(case, program, **kw):
        s = orig(case, program, **kw)
        return dataclasses.replace(s, atol=s.atol * factor)

    sim.build_setup = scaled
    try:
        yield
    finally:
        sim.build_setup = orig


def run(case, program, rtol=None, atol_factor=1.0):
    """run_case at (rtol, atol x factor); returns (summary, process CPU s)."""
    c = case if rtol is None else case.replace(rtol=rtol)
    with atol_scaled(atol_factor):
        t0 = time.process_time()
        res = sim.run_case(c, program, history=False)
        cpu = time.process_time() - t0
    return res.summary, cpu


@njit(cache=False, nogil=True)
def _rhs_loop(ts, ys, modes, params, n_rep):
    d = np.empty(g.N_STATE)
    w = np.empty(g.N_WORK)
    acc = 0.0
    for _ in range(n_rep):
        for i in range(ys.shape[0]):
            g.geo_rhs(ts[i], ys[i], modes, params, d, w)
            acc += d[3]
    return acc


@njit(cache=False, nogil=True)
def _events_loop(ts, ys, modes, params, n_rep):
    gg = np.empty(g.N_EVENTS)
    w = np.empty(g.N_WORK)
    acc = 0.0
    for _ in range(n_rep):
        for i in range(ys.shape[0]):
            g.geo_events(ts[i], ys[i], modes, params, gg, w)
            acc += gg[0]
    return acc


def ns_per_call(loop, ts, ys, modes, params, target_s=0.25, repeat=5):
    """ns per call: the repetition count calibrated to target_s of CPU, then the best of ``repeat``
    timings at that count (a single timing on this shared machine varied by up to 1.7x between runs)."""
    loop(ts[:2], ys[:2], modes, params, 1)  # compile
    n_rep = 1
    while True:
        t0 = time.thread_time()
        loop(ts, ys, modes, params, n_rep)
        dt = time.thread_time() - t0
        if dt > target_s or n_rep > 1 << 20:
            break
        n_rep *= 4
    for _ in range(repeat - 1):
        t0 = time.thread_time()
        loop(ts, ys, modes, params, n_rep)
        dt = min(dt, time.thread_time() - t0)
    return dt / (n_rep * len(ts)) * 1e9


def grid_states(case, setup):
    """States on the output grid of a plain run (for the RHS loop)."""
    t_out = getattr(setup, "t_out", None)  # the run's own grid (before the layering: n_out uniform points)
    if t_out is None:
        t_out = np.linspace(0.0, case.t_end_s, case.n_out)
    y_out = np.empty((t_out.size, g.N_STATE))
    stats = np.zeros(g.N_STATS)
    g.init_stats(stats)
    integrate(
        models.MODEL_GEOCENTRIC,
        setup.y0,
        setup.modes0.copy(),
        setup.params,
        0.0,
        case.t_end_s,
        controls(case.rtol, setup.atol, max_rhs=_BUDGET.max_rhs_evals, max_events=_BUDGET.max_events),
        Record(np.array([case.t_e_s]), t_out, y_out, stats),
    )
    ok = np.all(np.isfinite(y_out), axis=1)
    return np.ascontiguousarray(t_out[ok]), np.ascontiguousarray(y_out[ok])


def segment(setup, y, modes, t0, t1, rtol, atol, t_stops=()):
    """Our integrator from (t0, y, modes) to t1; returns (y1, modes1, info, wall s, cpu s)."""
    modes = modes.copy()
    stats = np.zeros(g.N_STATS)
    g.init_stats(stats)
    y_out = np.empty((1, g.N_STATE))
    c0, w0 = time.process_time(), time.perf_counter()
    st, tr, na, nr, nf, ne = integrate(
        models.MODEL_GEOCENTRIC,
        y,
        modes,
        setup.params,
        t0,
        t1,
        controls(rtol, atol, max_rhs=_BUDGET.max_rhs_evals, max_events=_BUDGET.max_events),
        Record(np.asarray(t_stops, float), np.array([t1]), y_out, stats),
    )
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return y_out[0].copy(), modes, dict(status=st, steps=na, rejected=nr, nfev=nf, events=ne), wall, cpu


def side_vectors(y):
    return np.stack([y[18 * ((k + 1) % 3) : 18 * ((k + 1) % 3) + 3] - y[18 * k : 18 * k + 3] for k in range(3)])


def state_errors(y, yr, setup):
    S, Sr = side_vectors(y), side_vectors(yr)
    e_side = float(np.max(np.linalg.norm(S - Sr, axis=1) / np.linalg.norm(Sr, axis=1)))
    w, _ = g.formation_spin(y, setup.params, setup.n_hat_orbit)
    wr, _ = g.formation_spin(yr, setup.params, setup.n_hat_orbit)
    e_L = float(np.max(np.abs(y[54::2] - yr[54::2]) / yr[54::2]))
    return e_side, abs(w - wr) / abs(wr), e_L


def pct(x, q):
    x = np.asarray(x, float)
    return float(np.nanpercentile(x, q)) if np.isfinite(x).any() else math.nan


def boot_se(x, q, rng, n_boot=2000):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) < 3:
        return math.nan
    idx = rng.integers(0, len(x), size=(n_boot, len(x)))
    return float(np.std(np.percentile(x[idx], q, axis=1), ddof=1))


def fmt(v, w=11, p=4):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return f"{'nan':>{w}}"
    if isinstance(v, (int, np.integer)):
        return f"{v:>{w}d}"
    return f"{v:>{w}.{p}g}"


# ---------------------------------------------------------------- section 1
def section_cases(names, repeat, quick, notes):
    print("=" * 118)
    print("1. one run per case: cost after JIT warm-up, and error against a tight run")
    print("=" * 118)
    tight = 1e-10 if quick else TIGHT_RTOL
    rows = []
    for name in names:
        case = load_case(name)
        program = sim.nominal_program_for(case)  # designed once (program_case honoured)
        run(case, program)  # warm-up: JIT / cache load
        cpus, walls, summ = [], [], None
        for _ in range(repeat):
            s, cpu = run(case, program)
            cpus.append(cpu)
            walls.append(s["wall_s"])
            summ = s
        setup = build_setup(case, program)
        ts, ys = grid_states(case, setup)
        ns_all = ns_per_call(_rhs_loop, ts, ys, np.ones(g.N_MODES, np.int64), setup.params)
        ns_lock = ns_per_call(_rhs_loop, ts, ys, np.array([0, 1, 1, 1, 0, 0, 0], np.int64), setup.params)
        ns_ev = ns_per_call(_events_loop, ts, ys, np.array([0, 1, 1, 1, 0, 0, 0], np.int64), setup.params)
        ref, ref_cpu = run(case, program, rtol=tight, atol_factor=tight / case.rtol)
        ref_r, _ = run(case, program, rtol=tight, atol_factor=1.0)
        ref10, _ = run(case, program, rtol=10 * tight, atol_factor=10 * tight / case.rtol)
        rows.append(
            dict(
                name=name,
                case=case,
                s=summ,
                cpu=float(np.median(cpus)),
                wall=float(np.median(walls)),
                ns_all=ns_all,
                ns_lock=ns_lock,
                ns_ev=ns_ev,
                ref=ref,
                ref_cpu=ref_cpu,
                ref_r=ref_r,
                ref10=ref10,
            )
        )
    print(
        f"tolerances: case.rtol and the case's atol (atol_pos_m, 1e-2 of it per second for velocities and reel "
        f"rates, 1e-9 for DCM entries and body rates); tight: rtol {tight:g}, every atol x rtol/case.rtol"
    )
    print()
    hdr = (
        f"{'case':<16}{'rtol':>7}{'atol_pos':>9}{'CPU s/run':>10}{'integ s':>9}{'steps':>9}{'rejected':>9}"
        f"{'rhs evals':>11}{'events':>8}{'ns/rhs*':>8}{'ns rhs':>8}{'ns rhs':>8}{'ns ev':>7}"
    )
    print(hdr)
    print(
        f"{'':<16}{'':>7}{'m':>9}{'(median)':>10}{'(wall)':>9}{'':>9}{'':>9}{'':>11}{'':>8}{'in run':>8}"
        f"{'all on':>8}{'locked':>8}{'':>7}"
    )
    for r in rows:
        s, c = r["s"], r["case"]
        print(
            f"{r['name']:<16}{c.rtol:>7.0e}{c.atol_pos_m:>9.0e}{r['cpu']:>10.3f}{r['wall']:>9.3f}{s['steps']:>9d}"
            f"{s['rejected']:>9d}{s['rhs_evals']:>11d}{s['events']:>8d}{r['wall'] / s['rhs_evals'] * 1e9:>8.0f}"
            f"{r['ns_all']:>8.0f}{r['ns_lock']:>8.0f}{r['ns_ev']:>7.0f}"
        )
    print("  * ns/rhs in run = integration wall time / RHS evaluations (stages, error control, events, dense output,")
    print(
        "    observe and DCM projection included); 'ns rhs' = geo_rhs alone in a numba loop over the run's output states"
    )
    print(
        "    with all modes on (thrust, taut, reels free) or thrust off/taut/reels locked; 'ns ev' = geo_events alone."
    )
    print()
    print(
        f"error of the default-tolerance run against the tight run (rtol {tight:g}, all atol scaled) and, in brackets,"
    )
    print(f"the same tight rtol with the case's atol left unchanged (what '--set rtol={tight:g}' alone gives):")
    print(
        f"{'case':<16}{'omega_final 1/s':>17}{'d omega rel':>13}{'[rtol only]':>13}{'max d side m':>14}{'[rtol only]':>13}"
        f"{'alpha_max deg':>15}{'d alpha deg':>13}{'[rtol only]':>13}{'tight CPU s':>12}{'tight rhs':>11}"
        f"{'tight check':>13}"
    )
    for r in rows:
        s, ref, rr = r["s"], r["ref"], r["ref_r"]
        dom = (s["omega_final"] - ref["omega_final"]) / ref["omega_final"]
        dom_r = (rr["omega_final"] - ref["omega_final"]) / ref["omega_final"]
        dside = max(abs(s[f"side_final_{k}"] - ref[f"side_final_{k}"]) for k in (1, 2, 3))
        dside_r = max(abs(rr[f"side_final_{k}"] - ref[f"side_final_{k}"]) for k in (1, 2, 3))
        dal = s["alpha_max_deg"] - ref["alpha_max_deg"]
        dal_r = rr["alpha_max_deg"] - ref["alpha_max_deg"]
        print(
            f"{r['name']:<16}{ref['omega_final']:>17.10f}{dom:>13.2e}{dom_r:>13.2e}{dside:>14.2e}{dside_r:>13.2e}"
            f"{ref['alpha_max_deg']:>15.5f}{dal:>+13.2e}{dal_r:>+13.2e}{r['ref_cpu']:>12.2f}{ref['rhs_evals']:>11d}"
            f"{(r['ref10']['omega_final'] - ref['omega_final']) / ref['omega_final']:>13.1e}"
        )
        if abs(dom) > 1e-6 or abs(dal) > 1e-2:
            notes.append(
                f"{r['name']}: at the default tolerances omega_final is off by {dom:.1e} (relative) and "
                f"alpha_max by {dal:+.3f} deg against rtol {tight:g} ({s['events']} located mode switches: "
                f"the stick-slip phase is sensitive to the integration error)"
            )
    print(
        f"  'tight check': relative change of omega_final from rtol {10 * tight:g} to {tight:g} (all atol scaled), an"
    )
    print("  estimate of the tight run's own error.")
    print()
    return rows


# ---------------------------------------------------------------- section 0
def section_acceptance(n_runs, seed, repeat, base=None):
    """The figures issue 10 accepts on, measured in this one process: cost ratios of the median
    dispersed run and of paper_table to the nominal run, us per accepted step of the nominal run
    against 6 x one geo_rhs call, and steps / RHS evaluations / located events per run."""
    from mc.campaign import case_for_run, load_spec, sample
    import mc

    print("=" * 118)
    print(f"0. acceptance figures (issue 10), package {Path(mc.__file__).resolve().parent}")
    print("=" * 118)
    print("   integrator time of run_case(case, program, history=False) after JIT: CPU time of the calling thread")
    print(
        f"   (time.thread_time, robust to other processes on a shared machine) ; per run the best of {repeat} repeats"
    )
    real_integrate = sim.integrate
    clock = {}

    def timed_integrate(*args, **kw):
        c0 = time.thread_time()
        out = real_integrate(*args, **kw)
        clock["cpu"] = time.thread_time() - c0
        return out

    def best(case, program):
        runs = []
        for _ in range(repeat):
            s = dict(sim.run_case(case, program, history=False).summary)
            s["wall_s"] = clock["cpu"]
            runs.append(s)
        return min(runs, key=lambda s: s["wall_s"])

    sim.integrate = timed_integrate

    rows = {}
    for name in ("nominal", "paper_table"):
        case = load_case(name)
        program = sim.nominal_program_for(case)
        sim.run_case(case, program, history=False)  # warm-up: JIT / cache load
        rows[name] = (case, program, best(case, program))
    spec = load_spec(str(ROOT / "dispersions" / "default.toml"), base=base)
    df = sample(spec, seed, n_runs)
    program = sim.nominal_program_for(spec.base)
    disp = [best(case_for_run(spec, df.iloc[i]), program) for i in range(n_runs)]
    nom = rows["nominal"][2]
    col = lambda key: np.array([float(s[key]) for s in disp])
    sim.integrate = real_integrate
    print(
        f"   {'run':<34}{'CPU s':>9}{'steps':>10}{'rejected':>10}{'rhs evals':>11}{'events':>9}"
        f"{'us/step':>9}{'x nominal':>10}"
    )
    for name in ("nominal", "paper_table"):
        s = rows[name][2]
        print(
            f"   {name:<34}{s['wall_s']:>9.4f}{s['steps']:>10d}{s['rejected']:>10d}{s['rhs_evals']:>11d}"
            f"{s['events']:>9d}{s['wall_s'] / s['steps'] * 1e6:>9.3f}{s['wall_s'] / nom['wall_s']:>10.2f}"
        )
    med = {k: float(np.median(col(k))) for k in ("wall_s", "steps", "rejected", "rhs_evals", "events")}
    print(
        f"   {f'{n_runs} x default.toml seed {seed}, median':<34}{med['wall_s']:>9.4f}{med['steps']:>10.0f}"
        f"{med['rejected']:>10.0f}{med['rhs_evals']:>11.0f}{med['events']:>9.0f}"
        f"{med['wall_s'] / med['steps'] * 1e6:>9.3f}{med['wall_s'] / nom['wall_s']:>10.2f}"
    )
    print(
        f"   {'   (min / max CPU s)':<34}{col('wall_s').min():>9.4f} / {col('wall_s').max():.4f};  "
        f"failed runs {sum(s['status'] != 0 for s in disp)}"
    )
    case, program, _ = rows["nominal"]
    setup = build_setup(case, program)
    ts, ys = grid_states(case, setup)
    ns_all = ns_per_call(_rhs_loop, ts, ys, np.ones(g.N_MODES, np.int64), setup.params)
    ns_ev = ns_per_call(_events_loop, ts, ys, np.array([0, 1, 1, 1, 0, 0, 0], np.int64), setup.params)
    us_step = nom["wall_s"] / nom["steps"] * 1e6
    print()
    print(f"   one geo_rhs call (all modes on): {ns_all:.0f} ns; one geo_events call: {ns_ev:.0f} ns")
    print(f"   ACCEPT dispersed median / nominal      = {med['wall_s'] / nom['wall_s']:6.2f}   (target <= 3)")
    print(
        f"   ACCEPT paper_table / nominal           = {rows['paper_table'][2]['wall_s'] / nom['wall_s']:6.2f}"
        f"   (target <= 5)"
    )
    print(
        f"   ACCEPT nominal us/step / (6 x geo_rhs) = {us_step / (6 * ns_all * 1e-3):6.2f}   (target <= 1.3; "
        f"{us_step:.3f} us per step, 6 x rhs = {6 * ns_all * 1e-3:.3f} us)"
    )
    print(f"   nominal run {nom['wall_s']:.4f} s CPU (compare with the baseline checkout's, same session)")
    print()


# ---------------------------------------------------------------- section 2
def find_quiet_window(case, setup, length, t_first=200.0):
    """Chain our integration in windows [t_a, t_a + length] from t_first; return the first window in
    which no event fires, with the state and modes at its start (or None)."""
    y, modes, _, _, _ = segment(setup, setup.y0, setup.modes0, 0.0, t_first, case.rtol, setup.atol, [case.t_e_s])
    t_a = t_first
    while t_a + length <= case.t_end_s + 1e-9:
        y1, m1, info, _, _ = segment(setup, y, modes, t_a, t_a + length, case.rtol, setup.atol)
        if info["events"] == 0 and info["status"] == 0:
            return t_a, y, modes
        y, modes, t_a = y1, m1, t_a + length
    return None


def section_scipy(names, window, quick, notes):
    print("=" * 118)
    print("2. solve_ivp on the same model, same rtol/atol, over an event-free window with fixed modes")
    print("=" * 118)
    for name in names:
        case = load_case(name)
        program = sim.nominal_program_for(case)
        setup = build_setup(case, program)
        found, length = None, window
        for length in (window, window / 4):
            found = find_quiet_window(case, setup, length)
            if found:
                break
        if not found:
            print(f"{name}: no event-free window of {window / 4:g} s after 200 s; skipped")
            continue
        t_a, y_a, modes_a = found
        t_b = t_a + length
        full, _ = run(case, program)
        print(
            f"{name}: window {t_a:g}-{t_b:g} s (first window of {length:g} s from 200 s in which our run "
            f"locates no mode switch), modes {modes_a.tolist()} from our run at {t_a:g} s; "
            f"rtol {case.rtol:g}, the case's atol"
        )
        # our integrator on the window (median of 3) and a tight reference
        cpus = []
        for _ in range(3):
            y_b, _, info, wall, cpu = segment(setup, y_a, modes_a, t_a, t_b, case.rtol, setup.atol)
            cpus.append(cpu)
        ours_cpu = float(np.median(cpus))
        y_ref, _, info_ref, _, _ = segment(setup, y_a, modes_a, t_a, t_b, 1e-12, setup.atol * 1e-12 / case.rtol)
        work = np.zeros(g.N_WORK)
        refm = ReferenceModel(setup.params)

        def f_numba(t, y):
            d = np.empty(g.N_STATE)
            g.geo_rhs(t, y, modes_a, setup.params, d, work)
            return d

        def f_numpy(t, y):
            return refm.rhs(t, y, modes_a)

        rows = [
            (
                "ours (numba DOPRI5)",
                info["steps"],
                info["rejected"],
                info["nfev"],
                ours_cpu,
                state_errors(y_b, y_ref, setup),
            )
        ]
        solvers = [
            ("solve_ivp DOP853 numba rhs", "DOP853", f_numba),
            ("solve_ivp RK45 numba rhs", "RK45", f_numba),
            ("solve_ivp DOP853 numpy rhs", "DOP853", f_numpy),
        ]
        for label, method, fun in solvers:
            t_end = t_b
            if fun is f_numpy and quick:
                t_end = t_a + min(length, 20.0)  # the NumPy RHS costs ~0.1-0.2 ms per call
            c0 = time.process_time()
            sol = solve_ivp(fun, (t_a, t_end), y_a, method=method, rtol=case.rtol, atol=setup.atol)
            cpu = time.process_time() - c0
            err = state_errors(sol.y[:, -1], y_ref, setup) if t_end == t_b else (math.nan,) * 3
            scale = (t_b - t_a) / (t_end - t_a)
            rows.append(
                (
                    label + ("" if t_end == t_b else f" ({t_end - t_a:g} s)"),
                    len(sol.t) - 1,
                    None,
                    sol.nfev,
                    cpu * scale,
                    err,
                )
            )
        print(
            f"  {'integrator':<40}{'steps':>8}{'rejected':>9}{'rhs evals':>10}{'CPU s':>9}{'ms/sim s':>9}"
            f"{'x ours':>8}{'full run s*':>12}{'side err':>10}{'omega err':>10}{'L err':>9}"
        )
        for label, st, rj, nf, cpu, (es, eo, eL) in rows:
            per_s = cpu / (t_b - t_a)
            print(
                f"  {label:<40}{st:>8d}{'-' if rj is None else rj:>9}{nf:>10d}{cpu:>9.3f}{per_s * 1e3:>9.3f}"
                f"{cpu / ours_cpu:>8.1f}{per_s * case.t_end_s:>12.2f}{es:>10.1e}{eo:>10.1e}{eL:>9.1e}"
            )
        print(
            f"  our full run: {full['wall_s']:.3f} s wall for {case.t_end_s:g} s = "
            f"{full['wall_s'] / case.t_end_s * 1e3:.3f} ms/sim s ({full['events']} events), "
            f"window: {ours_cpu / (t_b - t_a) * 1e3:.3f} ms/sim s.  Errors: final state of the window against ours at "
            f"rtol 1e-12 with all atol scaled ({info_ref['steps']} steps)."
        )
        print("  * full run s = the window's cost per simulated second x t_end (an extrapolation: the window has no")
        print("    events and may be cheaper or dearer per second than the run's average; solve_ivp cannot locate the")
        print("    mode switches at all).  CPU of the numpy row scaled from its shorter window where marked.")
        print()


# ---------------------------------------------------------------- section 3
STAT_KEYS = [
    ("omega_final", "omega_final 1/s"),
    ("omega_final_rel", "omega_final_rel 1/s"),
    ("alpha_max_deg", "alpha_max deg"),
    ("side_final_1", "side_final_1 m"),
    ("side_final_2", "side_final_2 m"),
    ("side_final_3", "side_final_3 m"),
]


def section_sweep(n, rtol_only, notes):
    from mc.campaign import case_for_run, load_spec, sample

    print("=" * 118)
    spec = load_spec(str(ROOT / "dispersions" / "default.toml"))
    base = spec.base
    r0 = base.rtol
    settings = [("default", r0, 1.0), ("100x tighter", r0 / 100, 1 / 100)]
    if rtol_only:
        settings.insert(1, ("rtol/100 only", r0 / 100, 1.0))
    print(f"3. tolerance sweep: {n} runs of dispersions/default.toml (design random, seed 1), base '{base.name}'")
    print("   " + "; ".join(f"{lab}: rtol {r:g}, atol x{f:g}" for lab, r, f in settings))
    print("=" * 118)
    df = sample(spec, 1, n, "random")
    cases = [case_for_run(spec, df.iloc[i]) for i in range(n)]
    program = sim.nominal_program_for(base)
    run(cases[0], program)  # warm-up
    res = {}
    for lab, rtol, fac in settings:
        out = []
        t0 = time.perf_counter()
        for c in cases:
            s, cpu = run(c, program, rtol=rtol, atol_factor=fac)
            s = dict(s)
            s["cpu"] = cpu
            out.append(s)
        res[lab] = out
        print(f"   {lab}: {n} runs in {time.perf_counter() - t0:.1f} s", flush=True)
    print()
    rng = np.random.default_rng(0)
    A = res["default"]
    col = lambda rows, k: np.array([float(r[k]) if r[k] is not None else math.nan for r in rows])
    for lab in [l for l, _, _ in settings[1:]]:
        B = res[lab]
        print(
            f"change of the statistics, '{lab}' minus 'default' (SE: bootstrap standard error of the statistic at "
            f"'default', N = {n}):"
        )
        print(
            f"  {'statistic':<24}{'q':>4}{'default':>16}{lab:>16}{'change':>12}{'SE':>11}{'|chg|/SE':>9}"
            f"{'runs: med|d|':>14}{'max|d|':>11}"
        )
        for key, label in STAT_KEYS:
            a, b = col(A, key), col(B, key)
            d = np.abs(b - a)
            for q in (5, 50, 95):
                va, vb = pct(a, q), pct(b, q)
                se = boot_se(a, q, rng)
                ratio = abs(vb - va) / se if se > 0 else math.nan
                extra = f"{np.nanmedian(d):>14.2e}{np.nanmax(d):>11.2e}" if q == 50 else ""
                print(
                    f"  {label if q == 5 else '':<24}{q:>4}{va:>16.9g}{vb:>16.9g}{vb - va:>12.2e}{se:>11.2e}"
                    f"{ratio:>9.2f}{extra}"
                )
        fa = np.mean([bool(r["formed"]) for r in A])
        fb = np.mean([bool(r["formed"]) for r in B])
        flips = sum(bool(ra["formed"]) != bool(rb["formed"]) for ra, rb in zip(A, B))
        se_f = math.sqrt(max(fa * (1 - fa), 1.0 / n) / n)
        print(
            f"  {'fraction formed':<28}{fa:>16.3f}{fb:>16.3f}{fb - fa:>12.3f}{se_f:>11.3f}"
            f"{abs(fb - fa) / se_f:>9.2f}   runs whose verdict flips: {flips}"
        )
        for key in ("omega_final", "alpha_max_deg"):
            a, b = col(A, key), col(B, key)
            i = int(np.nanargmax(np.abs(b - a)))
            print(
                f"  largest per-run change of {key}: run {i}: {a[i]:.9g} -> {b[i]:.9g} "
                f"(events {A[i]['events']} -> {B[i]['events']}, slack switches {A[i]['slack_events_total']} -> "
                f"{B[i]['slack_events_total']}, reel stops {A[i]['reel_stops']} -> {B[i]['reel_stops']})"
            )
        a, b = col(A, "omega_final"), col(B, "omega_final")
        rel = np.abs(b - a) / np.abs(a)
        print(
            f"  runs with |d omega_final|/omega > 1e-6, 1e-4, 1e-3: {int(np.sum(rel > 1e-6))}, "
            f"{int(np.sum(rel > 1e-4))}, {int(np.sum(rel > 1e-3))} of {n}"
        )
        st_a = sum(r["status"] != 0 for r in A)
        st_b = sum(r["status"] != 0 for r in B)
        print(f"  failed runs (status != 0): default {st_a}, {lab} {st_b}")
        print()
    print("cost over the runs:")
    print(
        f"  {'setting':<16}{'rtol':>8}{'atol x':>8}{'median rhs':>12}{'max/med rhs':>12}{'median CPU s':>13}"
        f"{'max/med CPU':>12}{'total CPU s':>12}{'median events':>14}{'x default rhs':>14}"
    )
    med_a = np.median(col(A, "rhs_evals"))
    for lab, rtol, fac in settings:
        R = res[lab]
        rhs, cpu, ev = col(R, "rhs_evals"), col(R, "cpu"), col(R, "events")
        print(
            f"  {lab:<16}{rtol:>8.0e}{fac:>8.0e}{np.median(rhs):>12.0f}{rhs.max() / np.median(rhs):>12.2f}"
            f"{np.median(cpu):>13.3f}{cpu.max() / np.median(cpu):>12.2f}{cpu.sum():>12.1f}{np.median(ev):>14.0f}"
            f"{np.median(rhs) / med_a:>14.2f}"
        )
    om_a, om_b = col(A, "omega_final"), col(res[settings[-1][0]], "omega_final")
    rel = np.abs(om_b - om_a) / np.abs(om_a)
    notes.append(
        f"sweep: per-run |d omega_final|/omega between 'default' and '{settings[-1][0]}': median "
        f"{np.nanmedian(rel):.1e}, max {np.nanmax(rel):.1e} (N = {n})"
    )
    print()


# ---------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer runs, shorter windows, tight rtol 1e-10")
    ap.add_argument("--n", type=int, default=None, help="runs in the tolerance sweep (default 100; --quick 20)")
    ap.add_argument("--repeat", type=int, default=None, help="timed runs per case (default 5; --quick 3)")
    ap.add_argument("--window", type=float, default=None, help="solve_ivp window, s (default 200; --quick 50)")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--rtol-only", action="store_true", help="also sweep rtol/100 with the atol left unchanged")
    ap.add_argument(
        "--acceptance", action="store_true", help="only section 0, the acceptance figures of issue 10 (about 1 min)"
    )
    ap.add_argument("--acc-runs", type=int, default=24, help="dispersed runs in section 0 (default 24)")
    ap.add_argument("--acc-seed", type=int, default=99, help="their seed (default 99)")
    ap.add_argument(
        "--acc-base",
        default=None,
        help="fly section 0's dispersed runs around this base case instead of the spec's (e.g. nominal:"
        " the paper's reel, as the default spec did before the shipped design was deployable)",
    )
    ap.add_argument("--acc-repeat", type=int, default=3, help="repeats per run in section 0, best taken")
    ap.add_argument("--skip-acceptance", action="store_true")
    ap.add_argument("--skip-cases", action="store_true")
    ap.add_argument("--skip-scipy", action="store_true")
    ap.add_argument("--skip-sweep", action="store_true")
    a = ap.parse_args(argv)
    n = a.n if a.n is not None else (20 if a.quick else 100)
    repeat = a.repeat if a.repeat is not None else (3 if a.quick else 5)
    window = a.window if a.window is not None else (50.0 if a.quick else 200.0)
    names = [c for c in a.cases.split(",") if c]
    import numba
    import scipy

    print(
        f"bench_simulate: {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"numba {numba.__version__}, {os.cpu_count()} CPUs, {platform.processor() or platform.machine()}"
        f"{', --quick' if a.quick else ''}"
    )
    print()
    notes: list[str] = []
    t0 = time.perf_counter()
    if a.acceptance or not a.skip_acceptance:
        section_acceptance(a.acc_runs, a.acc_seed, a.acc_repeat, a.acc_base)
    if a.acceptance:
        print(f"total {time.perf_counter() - t0:.0f} s")
        return 0
    if not a.skip_cases:
        section_cases(names, repeat, a.quick, notes)
    if not a.skip_scipy:
        section_scipy(names, window, a.quick, notes)
    if not a.skip_sweep:
        section_sweep(n, a.rtol_only, notes)
    base = load_case("nominal")
    setup = build_setup(base, sim.nominal_program_for(base))
    dominated = [
        lab
        for lab, sl, scale in (
            ("positions (|rho| <= ~300 m)", slice(0, 3), 300.0),
            ("velocities (<= ~1 m/s)", slice(3, 6), 1.0),
            ("DCM entries (<= 1)", slice(6, 15), 1.0),
            ("body rates (~0.1 1/s)", slice(15, 18), 0.1),
        )
        if setup.atol[sl].max() > base.rtol / 100 * scale
    ]
    notes.append(
        "error weights are atol_i + rtol |y_i|: at rtol/100 the atol dominates for "
        + ", ".join(dominated)
        + " -- tightening rtol alone is not a tighter run; scale atol with it"
    )
    print("notes:")
    for s in notes:
        print(f"  - {s}")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
