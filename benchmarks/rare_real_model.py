"""mc rare on the real model against brute force: the default spec with every sigma and bound scaled by k.

Brute force (a random-design campaign of ``--brute`` runs, flown first; ``--brute 0`` skips it) is the
truth with its exact 95 % interval;
subset simulation and CE-IS (``--calls`` at most, ``--per-level`` per level/stage) run over ``--seeds``
seeds through the campaign engine; the table says, per method, how many estimates fall inside the
brute-force interval.  The limit state is the one ``mc rare`` uses (the requirements' margins, g their
minimum).  Everything goes under ``--out`` (resumable: the same command keeps what is flown).

    python benchmarks/rare_real_model.py --k 1.5 --brute 3000 --seeds 3 --calls 2000 --jobs 2 --out runs/rare_real
"""

from __future__ import annotations

import argparse
import math
import re
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]


def scaled_spec_text(k: float, path: Path = ROOT / "dispersions" / "default.toml") -> str:
    """The spec's text with every sigma / sigma_rel and every uniform bound or half-width scaled by k
    (truncations in sigmas stay, so the truncation bounds scale with the sigma; a uniform's low of 0 stays)."""
    text = path.read_text()

    def scale(m):
        return f"{m.group(1)} = {float(m.group(2)) * k:.10g}"

    out = []
    for line in text.splitlines():
        if line.lstrip().startswith("#"):
            out.append(line)
            continue
        line = re.sub(r"\b(sigma_rel|sigma|half_width|high)\s*=\s*([0-9.eE+-]+)", scale, line)
        line = re.sub(
            r"(sigma\s*=\s*)\[([^\]]*)\]",
            lambda m: m.group(1) + "[" + ", ".join(f"{float(v) * k:.10g}" for v in m.group(2).split(",")) + "]",
            line,
        )
        out.append(line)
    return "\n".join(out) + "\n"


def write_spec(k: float, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    p = out / f"default_k{k:g}.toml"
    p.write_text(scaled_spec_text(k))
    return p


def brute_force(spec: Path, n: int, out: Path, jobs: int, margins) -> dict:
    from mc.campaign.api import run_campaign
    from mc.campaign.rare import _clopper_pearson

    t0 = time.perf_counter()
    res = run_campaign(
        spec, n, out, seed=1, design="random", jobs=jobs, history="none", progress="none", resume=True, nominal=False
    )
    df = res.summary()
    g = margins(df)["g"].to_numpy(float)
    k = int((g <= 0).sum())
    return {
        "n": len(g),
        "k": k,
        "p": k / len(g),
        "ci95": _clopper_pearson(k, len(g)),
        "wall_s": time.perf_counter() - t0,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=float, default=1.5)
    ap.add_argument("--brute", type=int, default=3000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--seed-list", default="", help="comma-separated seeds (instead of 1..--seeds)")
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--per-level", type=int, default=500)
    ap.add_argument("--methods", default="subset,ce-is")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--requirements", default=None)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    from mc.campaign.api import CampaignOptions
    from mc.campaign.rare import RareSettings, run_rare
    from mc.cli.rare_command import format_rare, margins_for

    out = Path(a.out)
    spec = write_spec(a.k, out)
    margins = margins_for(a.requirements, spec)  # case.X / nominal.X limits resolved for the spec's base case
    print(f"spec: {spec.name} (dispersions/default.toml, every sigma and bound x {a.k:g})", flush=True)
    bf = None
    if a.brute > 0:  # the truth first: a run cut short by the machine's time still has it
        bf = brute_force(spec, a.brute, out / "brute", a.jobs, margins)
        lo, hi = bf["ci95"]
        print(
            f"brute force: {bf['k']} of {bf['n']} runs fail: p_f = {bf['p']:.3e}, 95 % [{lo:.3e}, {hi:.3e}] "
            f"({bf['wall_s']:.0f} s)",
            flush=True,
        )
    else:
        lo, hi = math.nan, math.nan
        print("brute force: not flown (--brute 0): the methods are compared with each other only", flush=True)
    seeds = [int(s) for s in a.seed_list.split(",")] if a.seed_list else list(range(1, a.seeds + 1))
    results = []
    for method in a.methods.split(","):
        for s in seeds:
            t0 = time.perf_counter()
            st = RareSettings(method, a.calls, seed=s, per_level=a.per_level)
            opts = CampaignOptions(jobs=a.jobs, history="none")
            r = run_rare(spec, out / f"{method}-{s}", margins, st, opts, resume=True)
            results.append((method, s, r, time.perf_counter() - t0))
            print(format_rare(r.to_dict()), f"({results[-1][3]:.0f} s)", flush=True)
    print(
        f"{'method':<7} {'seed':>4} {'status':<16} {'p_f':>10} {'CV':>6} {'95 % interval':>24} {'calls':>6} {'in BF':>6}"
    )
    for method in a.methods.split(","):
        inside = 0
        for m, s, r, _wall in results:
            if m != method:
                continue
            ok = bf is not None and r.status == "converged" and lo <= r.p_f <= hi
            inside += ok
            ci = f"[{r.ci95[0]:.2e}, {r.ci95[1]:.2e}]" if r.status == "converged" else "-"
            cov = f"{r.cov:.3f}" if math.isfinite(r.cov) else "-"
            pf = f"{r.p_f:.3e}" if math.isfinite(r.p_f) else "-"
            print(f"{method:<7} {s:>4} {r.status:<16} {pf:>10} {cov:>6} {ci:>24} {r.n_calls:>6} {str(ok):>6}")
        n = sum(1 for m, *_ in results if m == method)
        if bf is not None:
            print(f"{method}: {inside} of {n} estimates inside the brute-force 95 % interval")


if __name__ == "__main__":
    main()
