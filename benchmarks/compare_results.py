"""Results of this tree against another checkout (--other, a git worktree of the baseline), run by run.

    .venv/bin/python benchmarks/compare_results.py --other ../base           # 100 runs of dispersions/default.toml
    .venv/bin/python benchmarks/compare_results.py --other ../base --n 20 --jobs 1 --seed 1

The same N runs of dispersions/default.toml (its design, the given seed), plus the built-in cases nominal and
paper_table, are simulated twice, each tree in its own subprocess (PYTHONPATH=<tree>, this script as the
worker; the two sample tables are checked identical first).  Printed (the acceptance of the fast switching
path, issue 10; nothing is asserted):

The targets are mc.campaign.numeric_stack.CROSS_STACK_TOLERANCE (one source of truth: mc rerun and --resume on
another numeric stack compare with it):

- omega_final: per-run relative change, the fraction of runs within 1e-3 (target >= 90 %), quantiles;
- medians of tension_max_N, alpha_max_deg, side_final_1..3: change against the bootstrap standard error of
  the median of the reference runs (target |change| <= 0.5 SE);
- `formed` verdicts that change (target none); failed runs;
- nominal and paper_table: final spin to 1e-4 relative, located event counts within 2 %.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
KEYS = (
    "omega_final",
    "tension_max_N",
    "alpha_max_deg",
    "side_final_1",
    "side_final_2",
    "side_final_3",
    "formed",
    "status",
    "events",
    "steps",
    "rhs_evals",
    "wall_s",
)
MEDIAN_KEYS = ("tension_max_N", "alpha_max_deg", "side_final_1", "side_final_2", "side_final_3")


def worker(n: int, seed: int, spec_path: str) -> None:
    """Simulate in the tree on sys.path; print one JSON document."""
    import mc

    if (Path(mc.__file__).parent / "model").is_dir():
        import mc.model.simulate as sim
        from mc.model.case import load_case
    else:  # a checkout from before the layering (mc/simulate.py)
        import mc.simulate as sim
        from mc.case import load_case
    from mc.campaign import case_for_run, load_spec, sample

    spec = load_spec(spec_path)
    df = sample(spec, seed, n)
    program = sim.nominal_program_for(spec.base)
    pick = lambda s: {k: (bool(s[k]) if k == "formed" else float(s[k])) for k in KEYS}
    runs = [pick(sim.run_case(case_for_run(spec, df.iloc[i]), program, history=False).summary) for i in range(n)]
    cases = {}
    for name in ("nominal", "paper_table"):
        c = load_case(name)
        cases[name] = pick(sim.run_case(c, sim.nominal_program_for(c), history=False).summary)
    cols = [c for c in df.columns if c != "run_id"]
    print(
        json.dumps(
            dict(
                tree=str(Path(mc.__file__).resolve().parent),
                sample=df[cols].to_numpy().tolist(),
                runs=runs,
                cases=cases,
            )
        )
    )


def run_tree(tree: Path, n: int, seed: int, spec: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--worker", "--n", str(n), "--seed", str(seed), "--spec", spec],
        env=env,
        cwd=str(tree),
        capture_output=True,
        text=True,
    )
    if out.returncode != 0:
        raise SystemExit(f"worker for {tree} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def boot_se_median(x: np.ndarray, rng, n_boot: int = 4000) -> float:
    x = x[np.isfinite(x)]
    idx = rng.integers(0, len(x), size=(n_boot, len(x)))
    return float(np.std(np.median(x[idx], axis=1), ddof=1))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--spec", default=str(ROOT / "dispersions" / "default.toml"))
    ap.add_argument("--other", required=True, help="reference checkout (a git worktree of the baseline)")
    ap.add_argument("--jobs", type=int, default=2, help="1: the two trees one after the other")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(a.n, a.seed, a.spec)
        return 0
    t0 = time.perf_counter()
    trees = (Path(a.other).resolve(), ROOT)
    with ThreadPoolExecutor(max_workers=max(1, a.jobs)) as ex:
        ref, new = ex.map(lambda tr: run_tree(tr, a.n, a.seed, a.spec), trees)
    print(
        f"compare_results: {a.n} runs of {a.spec} (seed {a.seed}) + nominal + paper_table, "
        f"{time.perf_counter() - t0:.0f} s; load average {os.getloadavg()[0]:.2f}"
    )
    print(f"  reference: {ref['tree']}")
    print(f"  this tree: {new['tree']}")
    if not np.array_equal(np.asarray(ref["sample"]), np.asarray(new["sample"])):
        print("  THE TWO TREES SAMPLED DIFFERENT RUNS: the comparison below is not run by run")
    A, B = ref["runs"], new["runs"]
    col = lambda R, k: np.array([r[k] for r in R], float)
    ok = (col(A, "status") == 0) & (col(B, "status") == 0)
    print(
        f"  failed runs: reference {int(np.sum(col(A, 'status') != 0))}, this tree {int(np.sum(col(B, 'status') != 0))}"
    )
    from mc.campaign.numeric_stack import CROSS_STACK_TOLERANCE as TOL  # one source of truth with mc rerun / resume

    oa, ob = col(A, "omega_final")[ok], col(B, "omega_final")[ok]
    rel = np.abs(ob - oa) / np.abs(oa)
    frac = float(np.mean(rel <= TOL["omega_final_rel"]))
    want = TOL["omega_final_within_frac"]
    print(
        f"  omega_final |change|/omega: median {np.median(rel):.2e}, 90th pct {np.percentile(rel, 90):.2e}, "
        f"max {rel.max():.2e}; within {TOL['omega_final_rel']:g}: {100 * frac:.1f} % of {ok.sum()} runs "
        f"(target >= {100 * want:g} %) {'OK' if frac >= want else 'MISSED'}"
    )
    rng = np.random.default_rng(0)
    print(f"  {'median of':<16}{'reference':>14}{'this tree':>14}{'change':>12}{'boot SE':>11}{'|chg|/SE':>9}")
    worst = 0.0
    for k in MEDIAN_KEYS:
        xa, xb = col(A, k), col(B, k)
        ma, mb = float(np.nanmedian(xa)), float(np.nanmedian(xb))
        se = boot_se_median(xa, rng)
        r = abs(mb - ma) / se if se > 0 else (0.0 if mb == ma else math.inf)
        worst = max(worst, r)
        print(f"  {k:<16}{ma:>14.7g}{mb:>14.7g}{mb - ma:>12.2e}{se:>11.2e}{r:>9.3f}")
    se_max = TOL["median_change_se"]
    print(f"  largest |change|/SE {worst:.3f} (target <= {se_max:g}) {'OK' if worst <= se_max else 'MISSED'}")
    flips = [i for i, (ra, rb) in enumerate(zip(A, B)) if ra["formed"] != rb["formed"]]
    print(
        f"  formed: reference {sum(r['formed'] for r in A)}, this tree {sum(r['formed'] for r in B)} of {len(A)}; "
        f"verdicts changed: {len(flips)} {flips[:10]} {'OK' if not flips else 'MISSED'}"
    )
    for key in ("rhs_evals", "events", "steps"):
        print(f"  median {key}: reference {np.median(col(A, key)):.0f}, this tree {np.median(col(B, key)):.0f}")
    for name in ("nominal", "paper_table"):
        ca, cb = ref["cases"][name], new["cases"][name]
        dw = abs(cb["omega_final"] - ca["omega_final"]) / abs(ca["omega_final"])
        de = abs(cb["events"] - ca["events"]) / max(ca["events"], 1.0)
        print(
            f"  {name:<12} omega_final {ca['omega_final']:.10f} -> {cb['omega_final']:.10f} (rel {dw:.2e}, target "
            f"<= {TOL['nominal_spin_rel']:g} {'OK' if dw <= TOL['nominal_spin_rel'] else 'MISSED'}); events "
            f"{ca['events']:.0f} -> {cb['events']:.0f} ({100 * de:.2f} %, target <= {100 * TOL['event_count_rel']:g} % "
            f"{'OK' if de <= TOL['event_count_rel'] else 'MISSED'}); tension_max_N "
            f"{ca['tension_max_N']:.4f} -> {cb['tension_max_N']:.4f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
