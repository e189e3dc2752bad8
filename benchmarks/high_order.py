"""DOP853 against DOPRI5 on the geocentric runs (issue 19): does the higher-order pair pay once the events,
the observer and the dense output are counted?

    .venv/bin/python benchmarks/high_order.py                     # nominal, paper_table, 12 default-spec runs
    .venv/bin/python benchmarks/high_order.py --n 24 --base nominal --repeat 3

Each run is flown by mc.model.simulate.run_case twice in this process, with the case's high_order forced
off (DOPRI5 only) and on (DOP853 for the controller's steps, its 7th-order dense output where a step
needs one; the default since docs/MODEL.md D19), alternately, best of --repeat by
the calling thread's CPU time.  Printed per run: integrator CPU s, accepted steps, RHS evaluations and
located events of both, their ratios, and the relative difference of omega_final, tension_max_N and
alpha_max_deg between the two (each is within its own tolerance of the truth; a difference far above
rtol would mean a defect), and whether `formed` agrees.  Nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

import mc.model.simulate as sim  # noqa: E402
from mc.campaign import case_for_run, load_spec, sample  # noqa: E402
from checkout_compat import replace_controls  # noqa: E402
from mc.model.case import load_case  # noqa: E402

_real = sim.integrate
_state = {"high": False, "cpu": 0.0}


def _integrate(*args):
    args = replace_controls(args, high_order=_state["high"])
    c0 = time.thread_time()
    out = _real(*args)
    _state["cpu"] = time.thread_time() - c0
    return out


def fly(case, program, high, repeat):
    _state["high"] = high
    best = None
    for _ in range(repeat):
        s = dict(sim.run_case(case, program, history=False).summary)
        s["cpu_s"] = _state["cpu"]
        if best is None or s["cpu_s"] < best["cpu_s"]:
            best = s
    return best


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=12, help="dispersed runs of dispersions/default.toml (default 12)")
    ap.add_argument("--seed", type=int, default=99)
    ap.add_argument("--base", default=None, help="fly the dispersed runs around this base case (e.g. nominal)")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per configuration, best taken")
    a = ap.parse_args(argv)
    sim.integrate = _integrate
    runs = []
    for name in ("nominal", "paper_table"):
        c = load_case(name)
        runs.append((name, c, sim.nominal_program_for(c)))
    spec = load_spec(str(ROOT / "dispersions" / "default.toml"), base=a.base)
    df = sample(spec, a.seed, a.n)
    program = sim.nominal_program_for(spec.base)
    runs += [(f"default#{i}", case_for_run(spec, df.iloc[i]), program) for i in range(a.n)]
    fly(runs[0][1], runs[0][2], False, 1)  # JIT / cache load, both paths
    fly(runs[0][1], runs[0][2], True, 1)
    print(f"high_order: DOP853 vs DOPRI5, integrator CPU s (best of {a.repeat}); base {a.base or spec.base.name}")
    hdr = (
        f"{'run':<12}{'CPU 5':>8}{'CPU 8':>8}{'8/5':>6}{'steps 5':>9}{'steps 8':>9}{'RHS 5':>9}{'RHS 8':>9}"
        f"{'8/5':>6}{'ev 5':>7}{'ev 8':>7}{'d omega':>9}{'d Tmax':>9}{'d alpha':>9}{'formed':>7}"
    )
    print(hdr)
    ratios_cpu, ratios_rhs = [], []
    for name, case, prog in runs:
        s5 = fly(case, prog, False, a.repeat)
        s8 = fly(case, prog, True, a.repeat)
        rc = s8["cpu_s"] / s5["cpu_s"]
        rr = s8["rhs_evals"] / s5["rhs_evals"]
        if name.startswith("default"):
            ratios_cpu.append(rc)
            ratios_rhs.append(rr)
        same = "yes" if s5["formed"] == s8["formed"] else "NO"
        print(
            f"{name:<12}{s5['cpu_s']:>8.4f}{s8['cpu_s']:>8.4f}{rc:>6.2f}{s5['steps']:>9.0f}{s8['steps']:>9.0f}"
            f"{s5['rhs_evals']:>9.0f}{s8['rhs_evals']:>9.0f}{rr:>6.2f}{s5['events']:>7.0f}{s8['events']:>7.0f}"
            f"{rel(s8['omega_final'], s5['omega_final']):>9.1e}{rel(s8['tension_max_N'], s5['tension_max_N']):>9.1e}"
            f"{rel(s8['alpha_max_deg'], s5['alpha_max_deg']):>9.1e}{same:>7}",
            flush=True,
        )
    if ratios_cpu:
        print(
            f"dispersed runs: CPU DOP853/DOPRI5 median {np.median(ratios_cpu):.2f} (min {min(ratios_cpu):.2f}, "
            f"max {max(ratios_cpu):.2f}); RHS median {np.median(ratios_rhs):.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
