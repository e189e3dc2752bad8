"""What each deployer option changes on the default engineering scatter (docs/MODEL.md D16-D17, issue 22).

Flies the same N dispersed runs of ``dispersions/default.toml`` (design random, one seed: run i draws the
same scatter under every option, common random numbers) around each variant of a base case, and prints per
variant: failures of the requirements (pipelines/requirements.toml, the mechanism ratings on) with the
criteria that failed, the stick-slip share (a tether went slack), the peak tension's p50/p95/max, the final
spin's p5/p50/p95, the peak reel push and brake force, the peak reel power, and the RHS evaluations per run
(the cost).  Variants (``--variants``, comma-separated, default all):

  paper        (4.5) as printed: unclamped reel force (the `nominal` case)
  brake_only   0 <= U <= 10 N: a rated brake-only reel (the `brake_only` case)
  damped       the paper's reel with Kelvin-Voigt tether damping c_d = 343 N s (zeta 0.05 at L = 500 m)
  brake_damped the rated brake-only reel with the same damping
  deployable   the shipped design (the `deployable` case), if it exists
  deployable_damped  the shipped design with the damping
  brake_drag   the rated brake with a residual drag: 0.1 <= U <= 10 N (a brake that never fully releases)

Run: .venv/bin/python studies/option_study.py --n 100 --seed 5 --jobs 2
(the damped variants of stick-slipping designs chatter, docs/MODEL.md D16: bound them with --max-rhs)
"""

import argparse
import time

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from mc.analysis.dataset_reader import derived_columns
from mc.analysis.requirements import load_requirements
from mc.campaign.execute import SimulatorRunner, run_one
from mc.campaign.sampling import case_for_run, sample
from mc.campaign.spec import load_spec
from mc.model.case import builtin_case_names, load_case

C_D = 343.0  # N s: damping ratio 0.05 of the breathing mode at L = 500 m, m_k = 10 kg (D16)

VARIANTS = {
    "paper": ("nominal", {}),
    "brake_only": ("brake_only", {}),
    "damped": ("nominal", {"tether_damping_Ns": C_D}),
    "brake_damped": ("brake_only", {"tether_damping_Ns": C_D}),
    "deployable": ("deployable", {}),
    "deployable_damped": ("deployable", {"tether_damping_Ns": C_D}),
    "brake_drag": ("brake_only", {"U_min_N": 0.1}),
}


def fly(base, spec_path: str, n: int, seed: int, jobs: int) -> pd.DataFrame:
    spec = load_spec(spec_path, base=base)
    rows = sample(spec, seed=seed, n=n, design="random")
    runner = SimulatorRunner(base, history=False)

    def one(row):
        return run_one(runner, case_for_run(spec, row), int(row["run_id"]), want_history=False)[0]

    return pd.DataFrame(Parallel(n_jobs=jobs)(delayed(one)(r) for _, r in rows.iterrows()))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--spec", default="dispersions/default.toml")
    ap.add_argument("--requirements", default="pipelines/requirements.toml")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument(
        "--max-rhs",
        type=int,
        default=None,
        help="per-run budget of RHS evaluations (default: the case's); an exhausted run is a failed row",
    )
    args = ap.parse_args(argv)
    reqs = load_requirements(args.requirements)
    print(f"{args.n} runs of {args.spec} (random, seed {args.seed}) per variant; requirements {args.requirements}")
    print(
        f"{'variant':<18} {'fail':>9} {'stick-slip':>10} {'T_max p50/p95/max N':>22} {'spin p5/p50/p95 1/s':>27} "
        f"{'push max N':>10} {'brake max N':>11} {'power max W':>11} {'RHS/run p50':>11} {'wall s':>7}  failed criteria"
    )
    for name in args.variants.split(","):
        case_name, over = VARIANTS[name]
        if case_name not in builtin_case_names():
            print(f"{name:<18} (no case {case_name!r})")
            continue
        base = load_case(case_name).replace(**over)
        if args.max_rhs:
            base = base.replace(max_rhs_evals=args.max_rhs)
        t0 = time.perf_counter()
        df = derived_columns(fly(base, args.spec, args.n, args.seed, args.jobs))
        wall = time.perf_counter() - t0
        fail = np.zeros(len(df), bool)
        per = {}
        for c in reqs.criteria:
            f = ~c.passes(df)
            fail |= f
            if f.any():
                per[c.name] = int(f.sum())
        ok = df["status"] == 0
        T = df.loc[ok, "tension_max_N"]
        om = df.loc[ok, "omega_final"]
        push = df[[f"reel_push_max_{k}_N" for k in (1, 2, 3)]].max(axis=1)
        brake = df[[f"reel_brake_max_{k}_N" for k in (1, 2, 3)]].max(axis=1)
        power = df[[f"reel_power_max_{k}_W" for k in (1, 2, 3)]].max(axis=1)
        ss = (df["slack_events_total"] > 0).mean()
        print(
            f"{name:<18} {int(fail.sum()):>4}/{len(df):<4} {ss:>10.2f} "
            f"{T.median():>7.2f}/{T.quantile(0.95):>6.2f}/{T.max():>6.1f} "
            f"{om.quantile(0.05):>8.5f}/{om.median():>8.5f}/{om.quantile(0.95):>8.5f} "
            f"{push.max():>10.1f} {brake.max():>11.2f} {power.max():>11.1f} {df['rhs_evals'].median():>11.0f} "
            f"{wall:>7.1f}  {per}",
            flush=True,
        )


if __name__ == "__main__":
    main()
