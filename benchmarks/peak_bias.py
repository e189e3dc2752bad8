"""Peaks against a tight-tolerance reference, run by run (issue 19): the bias that reading the peaks at step
ends only gives, and what locating them on the dense output leaves.

    .venv/bin/python benchmarks/peak_bias.py                        # 60 runs of dispersions/default.toml
    .venv/bin/python benchmarks/peak_bias.py --n 20 --other ../base
    .venv/bin/python benchmarks/peak_bias.py --spec dispersions/paper_perturbed.toml --base nominal

The same N dispersed runs (the spec's design, --seed) are simulated, each configuration in its own subprocess
(PYTHONPATH=<tree>, this script as the worker; the sample tables are checked identical):

- ``ref``:   this tree at --tight-rtol (default 1e-9) and atol_pos x --tight-atol (default 1e-2): the reference;
- ``new``:   this tree at the case's tolerances;
- ``nopk``:  this tree at the case's tolerances with the peak location off (``integrate(..., peaks=False)``);
- ``other``: the --other checkout (a git worktree of the baseline) at the case's tolerances (default: skipped).

Printed per configuration and output (omega_final, tension_max_N, alpha_max_deg): the per-run relative
difference from the reference, its median (signed: the bias), the median of its magnitude, the fraction of runs
below the reference and Wilcoxon's signed-rank p (scipy.stats.wilcoxon: is the median difference 0?); the
`formed` verdicts that differ between ``new`` and ``other``; two-sample tests (Kolmogorov-Smirnov and
Mann-Whitney, scipy.stats) of ``new`` against ``other`` and against ``ref``.  Nothing is asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
KEYS = (
    "omega_final",
    "tension_max_N",
    "alpha_max_deg",
    "alpha_max_all_deg",
    "formed",
    "status",
    "events",
    "steps",
    "rhs_evals",
    "wall_s",
)
CMP_KEYS = ("omega_final", "tension_max_N", "alpha_max_deg")
MORE_KEYS = ("alpha_max_all_deg",)


def worker(a) -> None:
    """Simulate in the tree on sys.path; print one JSON document."""
    import mc
    import mc.model.simulate as sim
    from mc.campaign import case_for_run, load_spec, sample

    if a.no_peaks:
        from checkout_compat import replace_controls
        from mc.core.dopri5 import integrate

        def _no_peaks(*args):
            return integrate(*replace_controls(args, peaks=False))

        sim.integrate = _no_peaks
    spec = load_spec(a.spec, base=a.base or None)
    df = sample(spec, a.seed, a.n)
    program = sim.nominal_program_for(spec.base)
    pick = lambda s: {k: (bool(s[k]) if k == "formed" else float(s[k])) for k in KEYS}
    runs = []
    for i in range(a.n):
        case = case_for_run(spec, df.iloc[i])
        if a.rtol > 0:
            case = dataclasses.replace(case, rtol=a.rtol, atol_pos_m=case.atol_pos_m * a.atol_factor)
        runs.append(pick(sim.run_case(case, program, history=False).summary))
    cols = [c for c in df.columns if c != "run_id"]
    print(
        json.dumps(dict(tree=str(Path(mc.__file__).resolve().parent), sample=df[cols].to_numpy().tolist(), runs=runs))
    )


def run_cfg(tree: Path, a, rtol: float, no_peaks: bool = False) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--worker",
        "--n",
        str(a.n),
        "--seed",
        str(a.seed),
        "--spec",
        str(Path(a.spec).resolve()),
        "--rtol-run",
        repr(rtol),
        "--tight-atol",
        repr(a.tight_atol),
    ]
    if a.base:
        cmd += ["--base", a.base]
    if no_peaks:
        cmd.append("--no-peaks")
    t0 = time.perf_counter()
    out = subprocess.run(cmd, env=env, cwd=str(tree), capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"worker for {tree} failed:\n{out.stderr[-3000:]}")
    d = json.loads(out.stdout.strip().splitlines()[-1])
    d["elapsed"] = time.perf_counter() - t0
    return d


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--spec", default=str(ROOT / "dispersions" / "default.toml"))
    ap.add_argument("--base", default="", help="override the spec's base case (a built-in name or a case file)")
    ap.add_argument("--other", default="", help="another checkout at its defaults (default: none)")
    ap.add_argument("--tight-rtol", type=float, default=1e-9)
    ap.add_argument("--tight-atol", type=float, default=1e-2, help="factor on atol_pos_m of the reference")
    ap.add_argument("--more", action="store_true", help="also compare " + ", ".join(MORE_KEYS))
    ap.add_argument("--no-nopk", action="store_true", help="skip the configuration nopk")
    ap.add_argument("--save", default="", help="write the runs of every configuration to this JSON file")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--no-peaks", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--rtol-run", type=float, default=0.0, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        a.rtol = a.rtol_run
        a.atol_factor = a.tight_atol
        worker(a)
        return 0
    from scipy import stats as st

    t0 = time.perf_counter()
    cfg = {"ref": run_cfg(ROOT, a, a.tight_rtol), "new": run_cfg(ROOT, a, 0.0)}
    if not a.no_nopk:
        cfg["nopk"] = run_cfg(ROOT, a, 0.0, no_peaks=True)
    if a.other:
        cfg["other"] = run_cfg(Path(a.other).resolve(), a, 0.0)
    if a.save:
        Path(a.save).write_text(json.dumps(cfg))
    cmp_keys = CMP_KEYS + (MORE_KEYS if a.more else ())
    print(
        f"peak_bias: {a.n} runs of {a.spec} (base {a.base or 'the spec'}, seed {a.seed}), reference rtol "
        f"{a.tight_rtol:g}, atol_pos x {a.tight_atol:g}; {time.perf_counter() - t0:.0f} s, load average "
        f"{os.getloadavg()[0]:.2f}"
    )
    for name, d in cfg.items():
        print(f"  {name:<6}{d['tree']}  ({d['elapsed']:.0f} s)")
    s0 = np.asarray(cfg["ref"]["sample"])
    for name, d in cfg.items():
        if not np.array_equal(s0, np.asarray(d["sample"])):
            print(f"  {name}: A DIFFERENT SAMPLE: the comparison below is not run by run")
    col = lambda name, k: np.array([r[k] for r in cfg[name]["runs"]], float)
    ok = np.ones(a.n, bool)
    for name in cfg:
        ok &= col(name, "status") == 0
    print(f"  runs ok in every configuration: {ok.sum()} of {a.n}")
    print(
        f"  {'vs ref':<8}{'output':<16}{'median rel':>12}{'median |rel|':>14}{'90% |rel|':>11}{'below':>7}"
        f"{'Wilcoxon p':>12}"
    )
    for name in cfg:
        if name == "ref":
            continue
        for k in cmp_keys:
            r, x = col("ref", k)[ok], col(name, k)[ok]
            rel = (x - r) / np.abs(r)
            nz = rel[rel != 0.0]
            p = st.wilcoxon(nz).pvalue if nz.size >= 10 else float("nan")
            print(
                f"  {name:<8}{k:<16}{np.median(rel):>12.2e}{np.median(np.abs(rel)):>14.2e}"
                f"{np.percentile(np.abs(rel), 90):>11.2e}{np.mean(rel < 0):>7.2f}{p:>12.2g}"
            )
    if "other" in cfg:
        fa, fb = col("new", "formed"), col("other", "formed")
        flips = np.flatnonzero(fa != fb).tolist()
        print(
            f"  formed: new {int(fa.sum())}, other {int(fb.sum())}, ref {int(col('ref', 'formed').sum())} of "
            f"{a.n}; new vs other verdicts differ in {len(flips)} runs {flips[:10]}"
        )
    print(f"  two-sample tests (p values) of new against:{'':>4}" + "".join(f"{n:>22}" for n in cfg if n != "new"))
    for k in CMP_KEYS:
        row = ""
        for name in cfg:
            if name == "new":
                continue
            x, y = col("new", k)[ok], col(name, k)[ok]
            row += f"   KS {st.ks_2samp(x, y).pvalue:5.3f} MW {st.mannwhitneyu(x, y).pvalue:5.3f}"
        print(f"  {k:<46}{row}")
    for key in ("rhs_evals", "events", "steps", "wall_s"):
        print(f"  median {key:<10}" + "".join(f"  {n} {np.median(col(n, key)[ok]):.4g}" for n in cfg))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
