"""Integrator CPU time of a few runs in several checkouts, alternated round by round in one session.

    $PY benchmarks/bench_alternate.py --trees ../base,. --rounds 4
    $PY benchmarks/bench_alternate.py --trees A,B,C --cases nominal,paper_table --disp 6 --repeat 5

For each round and each checkout in turn, a fresh interpreter (PYTHONPATH = that checkout) flies the
runs: ``nominal`` (and the other ``--cases``) and ``--disp`` dispersed runs of
``dispersions/default.toml`` (seed 99), each ``--repeat`` times after a warm-up; the best CPU time of the
calling thread (``time.thread_time``) spent in ``integrate`` is kept, and the us per accepted step.
Alternating the checkouts round by round lets both see the same drift of a shared machine; the table
gives each checkout's per-round figures, its median and the ratio of medians to the first checkout.
Steps, RHS evaluations and events are printed once per checkout, so that a bisection also shows
whether the step sequence moved.  Run each checkout once beforehand (numba compiles its kernels on
first use into that checkout's ``__pycache__``); the first round here is a warm-up and is dropped
unless ``--keep-first``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


def child(cases: list[str], n_disp: int, repeat: int) -> None:
    """Fly the runs in this interpreter (mc from PYTHONPATH) and print one JSON line."""
    import mc.model.simulate as sim
    from mc.campaign import case_for_run, load_spec, sample
    from mc.model.case import load_case

    real = sim.integrate
    clock = {}

    def timed(*args, **kw):
        c0 = time.thread_time()
        out = real(*args, **kw)
        clock["cpu"] = time.thread_time() - c0
        return out

    sim.integrate = timed
    runs = [(name, load_case(name)) for name in cases]
    if n_disp:
        root = Path(sim.__file__).resolve().parents[2]
        spec = load_spec(str(root / "dispersions" / "default.toml"))
        df = sample(spec, 99, n_disp)
        runs += [(f"disp{i}", case_for_run(spec, df.iloc[i])) for i in range(n_disp)]
    out = {}
    for name, case in runs:
        program = sim.nominal_program_for(case if not name.startswith("disp") else spec.base)
        sim.run_case(case, program, history=False)
        best = None
        for _ in range(repeat):
            s = sim.run_case(case, program, history=False).summary
            if best is None or clock["cpu"] < best[0]:
                best = (clock["cpu"], int(s["steps"]), int(s["rhs_evals"]), int(s["events"]))
        out[name] = best
    print("RESULT " + json.dumps(out))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trees", required=True, help="comma-separated checkouts; ratios are to the first")
    ap.add_argument("--cases", default="nominal")
    ap.add_argument("--disp", type=int, default=0, help="dispersed runs of dispersions/default.toml")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--keep-first", action="store_true")
    ap.add_argument(
        "--together",
        action="store_true",
        help="run the checkouts of a round at the same time (a heavily loaded machine)",
    )
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    cases = [c for c in a.cases.split(",") if c]
    if a.child:
        child(cases, a.disp, a.repeat)
        return 0
    trees = [str(Path(t).resolve()) for t in a.trees.split(",")]
    print(f"load average before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    results: dict[str, list[dict]] = {t: [] for t in trees}
    for r in range(a.rounds):
        procs = []
        for t in trees:
            cmd = [sys.executable, __file__, "--child", "--cases", a.cases, "--disp", str(a.disp)]
            cmd += ["--repeat", str(a.repeat), "--trees", t]
            env = dict(os.environ, PYTHONPATH=t)
            p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            procs.append((p, None if a.together else p.communicate()))
        for t, (p, done) in zip(trees, procs):
            stdout, stderr = done or p.communicate()
            line = [s for s in stdout.splitlines() if s.startswith("RESULT ")]
            if not line:
                print(stdout[-2000:], stderr[-4000:])
                return 1
            if r > 0 or a.keep_first or a.rounds == 1:
                results[t].append(json.loads(line[0][7:]))
        print(f"  round {r + 1} done, load {os.getloadavg()[0]:.2f}", flush=True)
    names = list(results[trees[0]][0])
    import numpy as np

    def med(t, name):
        return float(np.median([x[name][0] for x in results[t]]))

    for name in names + (["disp median"] if a.disp else []):
        print(f"\n{name}: integrator CPU s per round (best of {a.repeat}), median, ratio to {Path(trees[0]).name}")
        for t in trees:
            if name == "disp median":
                per = [float(np.median([v[0] for k, v in x.items() if k.startswith("disp")])) for x in results[t]]
                m0 = float(
                    np.median(
                        [
                            float(np.median([v[0] for k, v in x.items() if k.startswith("disp")]))
                            for x in results[trees[0]]
                        ]
                    )
                )
                info = ""
            else:
                per = [x[name][0] for x in results[t]]
                m0 = med(trees[0], name)
                cpu, steps, rhs, ev = results[t][0][name]
                info = f"  steps {steps} rhs {rhs} events {ev}  us/step {float(np.median(per)) / steps * 1e6:.3f}"
            print(
                f"  {Path(t).name:<14}"
                + " ".join(f"{v:.4f}" for v in per)
                + f"  median {float(np.median(per)):.4f}  x{float(np.median(per)) / m0:.3f}{info}"
            )
    print(f"\nload average after: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
