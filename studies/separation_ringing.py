"""The onset of `deployable`'s stall (issue 31, docs/MODEL.md D22): the reel-tether mode rings at separation.

For the runs ``--runs`` of a campaign's sample (regenerated from the spec, seed, n and design: no dataset
needed), flies each run around every case of ``--cases`` twice:

1. the first ``--t-window`` seconds after separation on a fine output grid, and prints the smallest
   tension of each tether after its first 5 ms (the interval minima the simulator keeps, N), when it is reached, and
   whether and when a tether first went slack;
2. the whole run (to t_end), and prints formed, the slack count, the final sides and the final spin.

Each run flies on the program of its case's undispersed base, as a campaign does.  Default: the 18 runs
that fail in `make dispersion N=5000` (lhs, seed 20230501) around `deployable`, and 4 of its clean runs.

Run: .venv/bin/python studies/separation_ringing.py [--cases deployable,damped_tether] [--runs 0,1,832]
     [--set reel_stop_on_slack=false]  (an override of every case, applied before the sample is drawn)
"""

import argparse
import math

import numpy as np

from mc.campaign.sampling import case_for_run, sample
from mc.campaign.spec import load_spec
from mc.model.case import case_from_dict, load_case, parse_override
from mc.model.simulate import nominal_program_for, run_case

# the 18 failing runs of the 5000-run lhs campaign around `deployable` (seed 20230501), then 4 clean ones
FAILING_5000 = "832,981,1372,1676,1726,2255,2369,2498,2524,3112,3157,3808,3994,4015,4425,4917,4934,4989"
CLEAN = "0,1,2,3"
T_SKIP_S = 0.005  # s: the output intervals that hold separation (T = 0); the mode's period is ~17 ms


def window_minima(case, program, t_window: float):
    """Smallest tension per tether (N), its time (s), and the first slack time (s, NaN if none) in [0, t_window]."""
    c = case.replace(t_end_s=t_window, t_e_s=min(case.t_e_s, 0.99 * t_window), dt_out_deploy_s=t_window / 400)
    r = run_case(c, program, t_settle_s=t_window)
    h = r.history_frame()
    h = h[h["t"] > T_SKIP_S]  # T = 0 at separation itself: the minima after it
    tmin = [float(h[f"T_{k}_min"].min()) for k in (1, 2, 3)]
    tat = [float(h["t"].values[int(np.argmin(h[f"T_{k}_min"].values))]) for k in (1, 2, 3)]
    first = r.summary["first_slack_s"]
    return tmin, tat, (math.nan if first is None else float(first))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="dispersions/default.toml")
    ap.add_argument("--cases", default="deployable,damped_tether", help="base cases, comma-separated")
    ap.add_argument("--n", type=int, default=5000, help="campaign size the sample is drawn for")
    ap.add_argument("--seed", type=int, default=20230501)
    ap.add_argument("--design", default="lhs")
    ap.add_argument("--runs", default=f"{FAILING_5000},{CLEAN}")
    ap.add_argument("--t-window", type=float, default=0.5, help="s after separation for the tension minima")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="case override (TOML value)")
    a = ap.parse_args(argv)
    over = dict(parse_override(x) for x in a.set)
    runs = [int(x) for x in a.runs.split(",")]
    for name in a.cases.split(","):
        base = load_case(name)
        base = case_from_dict(over, "--set", base) if over else base
        spec = load_spec(a.spec, base=base)
        rows = sample(spec, seed=a.seed, n=a.n, design=a.design)
        program = nominal_program_for(spec.base)
        print(
            f"case {name} {over or ''}: {a.spec} {a.design} seed {a.seed} n {a.n}; first {a.t_window} s, then to t_end"
        )
        print(
            f"{'run':>5} {'min T_1..3 in window (N)':>30} {'at (s)':>20} {'1st slack':>9} | "
            f"{'formed':>6} {'slack':>6} {'sides (m)':>20} {'spin':>8}"
        )
        n_formed = n_slack = 0
        for i in runs:
            case = case_for_run(spec, rows.iloc[i])
            tmin, tat, first = window_minima(case, program, a.t_window)
            s = run_case(case, program, history=False).summary
            n_formed += bool(s["formed"])
            n_slack += s["slack_events_total"] > 0
            sides = "/".join(f"{s[f'side_final_{k}']:.0f}" for k in (1, 2, 3))
            print(
                f"{i:>5} {' '.join(f'{x:9.5f}' for x in tmin):>30} {' '.join(f'{x:6.3f}' for x in tat):>20} "
                f"{first:9.3f} | {str(bool(s['formed'])):>6} {s['slack_events_total']:>6d} {sides:>20} "
                f"{s['omega_final']:8.5f}"
            )
        print(f"case {name}: {n_formed} of {len(runs)} formed, {n_slack} went slack\n")


if __name__ == "__main__":
    main()
