"""The limit state g along a straight path in input space from a passing run to a stalling one.

Flies the inputs x(lam) = (1 - lam) x_a + lam x_b of two runs of a campaign design (default: runs 0 and 832
of the default spec's 5000-run Latin hypercube, seed 20230501; run 832 is one of its 18 stick-slip stalls,
issue 31) and prints, per lam, g (mc.analysis.limit_state with pipelines/requirements.toml), the criterion
giving it, the margins of no_slack, formed and tether_length and the raw tension_min_N.  It shows whether the
stall's onset is visible in g before the stall happens (docs/STATISTICS.md, "Limit state").

    PYTHONPATH=. python studies/limit_state_onset.py [--a 0 --b 832] [--lam 0,0.5,0.9,0.99,0.994,0.995,1]
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from mc.analysis.limit_state import limit_state
from mc.analysis.requirements import load_requirements
from mc.campaign import case_for_run, load_spec, sample
from mc.campaign.execute import SimulatorRunner


def fly_path(spec_path, seed, n, design, a, b, lams):
    spec = load_spec(spec_path)
    S = sample(spec, seed, n, design)
    cols = [c for c in S.columns if c != "run_id"]
    xa, xb = S.iloc[a][cols].to_numpy(float), S.iloc[b][cols].to_numpy(float)
    run = SimulatorRunner(spec.base, history=False)
    rows = []
    for i, lam in enumerate(lams):
        r = S.iloc[a].copy()
        r[cols] = (1.0 - lam) * xa + lam * xb
        r["run_id"] = i
        s = dict(run(case_for_run(spec, r)).summary.__dict__)
        s["run_id"], s["lam"] = i, lam
        rows.append(s)
    return pd.DataFrame(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="dispersions/default.toml")
    ap.add_argument("--seed", type=int, default=20230501)
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--design", default="lhs")
    ap.add_argument("--a", type=int, default=0)
    ap.add_argument("--b", type=int, default=832)
    ap.add_argument("--lam", default="0,0.5,0.9,0.98,0.99,0.993,0.994,0.9945,0.995,1")
    ap.add_argument("--requirements", default="pipelines/requirements.toml")
    args = ap.parse_args(argv)
    lams = [float(x) for x in args.lam.split(",")]
    df = fly_path(args.spec, args.seed, args.n, args.design, args.a, args.b, lams)
    reqs = load_requirements(args.requirements)
    if reqs.refs:  # case.X / nominal.X limits: the spec's base case and the nominal program its runs fly
        from mc.cli.campaign import _context

        reqs = reqs.resolve(_context(load_spec(args.spec)), f"spec {args.spec}")
    ls = limit_state(df, reqs)
    out = pd.DataFrame(
        {
            "lam": df["lam"],
            "g": ls.g,
            "governing": ls.governing,
            "no_slack": ls.margins["no_slack"],
            "formed": ls.margins["formed"],
            "tether_length": ls.margins["tether_length"],
            "tension_min_N": df["tension_min_N"],
            "slack_events": df["slack_events_total"],
            "side_min_m": df[[f"side_final_{k}" for k in (1, 2, 3)]].min(axis=1),
        }
    )
    with pd.option_context("display.float_format", lambda v: f"{v:.4g}", "display.width", 160):
        print(f"path run {args.a} -> run {args.b} ({args.spec}, {args.design}, n={args.n}, seed {args.seed})")
        print(out.to_string(index=False))
    print(f"sign of g vs the verdict: {ls.n_disagree} disagreements; failing: {int(np.sum(ls.g < 0))} of {len(ls.g)}")


if __name__ == "__main__":
    main()
