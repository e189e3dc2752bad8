"""The lumped-mass tether in the geocentric model (MODEL_GEOCENTRIC_CHAIN, issue 27, docs/MODEL.md D20) on
dispersed runs: its cost against the massless model, its convergence in n, its limit rho -> 0.

    # cost of one run, massless vs n = 4, 8, interleaved in one process (docs/PERFORMANCE.md)
    .venv/bin/python benchmarks/tether_chain_runs.py cost --run 0 --repeat 3
    # convergence in n of the final spin, the peak tension and the outcome (docs/MODEL.md D20)
    .venv/bin/python benchmarks/tether_chain_runs.py converge --runs 0 1 --nodes 2 4 8 16
    .venv/bin/python benchmarks/tether_chain_runs.py converge --base deployable --seed 20230501 --n 5000 \
        --runs 832 2255 --nodes 2 4 8
    # rho -> 0: the final spin against the massless one on the spec's first runs
    .venv/bin/python benchmarks/tether_chain_runs.py small-rho --first 20 --rho 1e-6

Runs are drawn from dispersions/default.toml (seed 99, as benchmarks/fingerprint.py; --base, --seed, --n
choose another base case, seed and design size, e.g. the 5000-run LHS of the `deployable` base, whose
stalling runs are those of the fidelity study).  Wall times are the integrator's alone (numba warm: each
configuration is flown once before the timing).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

import mc.model.simulate as sim  # noqa: E402
from mc.campaign import case_for_run, load_spec, sample  # noqa: E402
from mc.model.case import load_case  # noqa: E402


def _runs(a):
    spec = load_spec(str(ROOT / "dispersions" / "default.toml"))
    if a.base:
        spec = dataclasses.replace(spec, base=load_case(a.base))
    df = sample(spec, a.seed, a.n)
    return spec, df, sim.nominal_program_for(spec.base)


def _fly(case, program):
    t0 = time.perf_counter()
    _, _, _, _, info = sim._simulate(case, program)
    wall = time.perf_counter() - t0
    return info, wall


def cost(a) -> None:
    spec, df, program = _runs(a)
    base = case_for_run(spec, df.iloc[a.run])
    configs = [("massless", base)] + [(f"n = {n}", base.replace(tether_nodes=n)) for n in (4, 8)]
    for _, c in configs:  # warm-up (numba cache load)
        _fly(c.replace(t_end_s=1.0), program)
    walls = {label: [] for label, _ in configs}
    infos = {}
    for _ in range(a.repeat):  # interleaved: the machine's load hits every configuration alike
        for label, c in configs:
            info, wall = _fly(c, program)
            walls[label].append(info["wall"])
            infos[label] = info
    w0 = statistics.median(walls["massless"])
    print(
        f"run {a.run} of dispersions/default.toml (seed {a.seed}), t_end {base.t_end_s:g} s, {a.repeat} interleaved repeats"
    )
    print(
        f"{'model':<10} {'steps':>8} {'rejected':>8} {'rhs':>9} {'events':>7} {'wall s (median)':>16} {'x massless':>10}"
    )
    for label, _ in configs:
        i = infos[label]
        w = statistics.median(walls[label])
        print(
            f"{label:<10} {i['n_accepted']:>8} {i['n_rejected']:>8} {i['n_rhs']:>9} {i['n_events']:>7} "
            f"{w:>16.3f} {w / w0:>10.1f}"
        )


def converge(a) -> None:
    spec, df, program = _runs(a)
    print(f"base {spec.base.name}, seed {a.seed}, n {a.n}; rho = {spec.base.tether_density_kg_m:g} kg/m")
    print(f"{'run':>5} {'nodes':>5} {'status':>6} {'omega_final 1/s':>16} {'rel. to massless':>16} "
          f"{'T_max N':>8} {'formed':>6} {'sides m':>24} {'steps':>8} {'wall s':>7}")  # fmt: skip
    for r in a.runs:
        c0 = case_for_run(spec, df.iloc[r])
        w_ref = None
        for n in [0] + list(a.nodes):
            c = c0.replace(tether_nodes=n)
            t0 = time.perf_counter()
            res = sim.run_case(c, program, history=False)
            wall = time.perf_counter() - t0
            s = res.summary
            w = s.omega_final
            if n == 0:
                w_ref = w
            sides = f"{s.side_final_1:.1f} {s.side_final_2:.1f} {s.side_final_3:.1f}"
            print(
                f"{r:>5} {n:>5} {s.status:>6} {w:>16.9f} {w / w_ref - 1.0:>+16.2e} {s.tension_max_N:>8.3f} "
                f"{str(bool(s.formed)):>6} {sides:>24} {s.steps:>8} {wall:>7.1f}",
                flush=True,
            )


def small_rho(a) -> None:
    spec, df, program = _runs(a)
    worst = 0.0
    for r in range(a.first):
        c = case_for_run(spec, df.iloc[r])
        w0 = sim.run_case(c, program, history=False).summary.omega_final
        w4 = sim.run_case(c.replace(tether_nodes=4, tether_density_kg_m=a.rho), program, history=False).summary
        d = w4.omega_final / w0 - 1.0
        worst = max(worst, abs(d))
        print(
            f"run {r:>3}: omega massless {w0:.9f}  n = 4, rho {a.rho:g}: {w4.omega_final:.9f}  rel {d:+.2e}", flush=True
        )
    print(f"largest |relative difference| over {a.first} runs: {worst:.2e} (bound 1e-4)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=("cost", "converge", "small-rho"))
    ap.add_argument("--base", default="", help="base case replacing the spec's (e.g. deployable)")
    ap.add_argument("--seed", type=int, default=99)
    ap.add_argument("--n", type=int, default=20, help="design size drawn (the runs are its rows)")
    ap.add_argument("--run", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--runs", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--nodes", type=int, nargs="+", default=[2, 4, 8])
    ap.add_argument("--first", type=int, default=20)
    ap.add_argument("--rho", type=float, default=1e-6)
    a = ap.parse_args(argv)
    {"cost": cost, "converge": converge, "small-rho": small_rho}[a.what](a)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
