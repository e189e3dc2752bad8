"""Worst case of the limit state over the spec's support: a bounded compass search on the unit hypercube.

Every input of ``dispersions/default.toml`` is bounded (normals truncated at 3 sigma, uniforms, the
sphere), so the spec's support is the image of the closed unit cube [0, 1]^d of its unit columns
(:meth:`mc.campaign.rare_space.StandardSpace.rows_from_unit`).  If g stays > 0 on the whole cube,
P(failure) is exactly 0 under the spec and no estimator has a CV; this script looks for the smallest g
there.  It starts from the lowest-g calls of an earlier ``mc rare`` run (``--from DIR/calls.parquet``,
distinct starts at least ``--min-dist`` apart in u) and from the corner a linear regression of g on u
over those calls points to, then walks each start with a compass (pattern) search: every iteration
polls x +- h e_j for all d coordinates (clipped to the cube) plus the sum of the last poll's improving
moves, as ONE batch of calls; it moves to the best point if g drops, else halves h, down to
``--step-min``.  Every call is a campaign run (``OUT/start-K/calls/NNNN``, resumable: the search is
deterministic, so the same command replays the same batches; ``mc rerun`` flies any call again).  The
limit state is ``mc rare``'s (the requirements' margins, g their minimum).

    python benchmarks/worst_case_search.py dispersions/default.toml --base damped_tether \\
        --from runs/rare/damped/calls.parquet --starts 2 --corner --max-calls 2000 --jobs 1 --out runs/worst
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

SHOW = ("alpha_max_deg", "alpha_prev_dev_max_deg", "omega_final_rel", "tension_min_N")
"""Summary columns printed beside g for the worst point (those the summary has)."""


def compass_search(f, x0, step0=0.2, step_min=1 / 128, max_calls=2000, log=print, stop_below=-np.inf) -> dict:
    """Minimise ``f`` (a batch function U (n, d) -> g (n)) over [0, 1]^d from ``x0`` by compass search.

    Returns the best point, its g and the history (calls, step, best g per iteration).  Deterministic.
    It stops as soon as the best g is <= ``stop_below`` (0: the first failing point is enough).
    """
    log = log or (lambda s: None)
    x = np.clip(np.asarray(x0, dtype=float), 0.0, 1.0)
    d = len(x)
    gx = float(f(x[None, :])[0])
    calls, h, hist, push = 1, float(step0), [], None
    while h >= step_min and gx > stop_below:
        cand = []
        for j in range(d):
            for s in (-1.0, 1.0):
                y = x.copy()
                y[j] = np.clip(y[j] + s * h, 0.0, 1.0)
                if y[j] != x[j]:
                    cand.append(y)
        if push is not None:
            cand.append(np.clip(x + push, 0.0, 1.0))
        C = np.unique(np.vstack(cand), axis=0)
        if calls + len(C) > max_calls:
            log(f"  budget: {calls} calls flown, the next poll ({len(C)}) would exceed --max-calls {max_calls}")
            break
        G = np.asarray(f(C), dtype=float)
        calls += len(C)
        better = G < gx - 1e-9
        i = int(np.argmin(G))
        if better.any():
            push = (C[better] - x).sum(axis=0)
            x, gx = C[i].copy(), float(G[i])
        else:
            push, h = None, h / 2
        hist.append({"calls": calls, "step": h, "g": gx, "improved": int(better.sum())})
        log(f"  {calls:>5} calls  step {h:.4f}  best g {gx:+.5f}  ({int(better.sum())} of {len(C)} polled improve)")
    return {"x": x, "g": gx, "calls": calls, "history": hist}


def relax_failure(f, z0, max_calls=1000, log=print) -> dict:
    """From a failing point z0 of the standard normal space (g(z0) <= 0), move coordinates toward the
    median while g stays <= 0: each round halves each coordinate alone (one batch), then all those that
    still fail together (one call); if the joint point passes, the half of them whose single halving
    fails deepest, a quarter, ... (one call each), else the deepest-failing single halving.  Stops when no single halving fails.  Returns the failing point of
    smallest |z| found (an upper bound on the reliability index beta of the failure region it lies in)."""
    log = log or (lambda s: None)
    z = np.asarray(z0, dtype=float).copy()
    gz = float(f(z[None, :])[0])
    calls, hist = 1, []
    if gz > 0:
        return {"z": z, "g": gz, "calls": calls, "history": hist}
    while True:
        idx = [j for j in range(len(z)) if abs(z[j]) > 0.05]
        if not idx or calls + len(idx) + 1 > max_calls:
            break
        C = np.repeat(z[None, :], len(idx), axis=0)
        C[np.arange(len(idx)), idx] *= 0.5
        G = np.asarray(f(C), dtype=float)
        calls += len(idx)
        ok = G <= 0
        if not ok.any():
            break
        # the still-failing halvings together, then the half of them that fail deepest, a quarter, ...
        order = np.asarray(idx)[ok][np.argsort(G[ok], kind="stable")]
        m, moved = len(order), False
        while m >= 2 and calls < max_calls:
            joint = z.copy()
            joint[order[:m]] *= 0.5
            gj = float(f(joint[None, :])[0])
            calls += 1
            if gj <= 0:
                z, gz, moved = joint, gj, True
                break
            m //= 2
        if not moved:  # the deepest single halving (it was flown: it fails)
            i = int(np.argmin(np.where(ok, G, np.inf)))
            z, gz = C[i].copy(), float(G[i])
        hist.append({"calls": calls, "beta": float(np.linalg.norm(z)), "g": gz, "kept": int(ok.sum())})
        log(f"  {calls:>5} calls  |z| {np.linalg.norm(z):.3f}  g {gz:+.4f}  ({int(ok.sum())} halvings still fail)")
    return {"z": z, "g": gz, "calls": calls, "history": hist}


def importance_sampling(space, spec, out: Path, options, margins, centre, n_calls: int, block: int, seed: int):
    """P(g <= 0) by importance sampling around ``centre`` (a failing point of the standard normal space):
    OpenTURNS's ProbabilitySimulationAlgorithm with an ImportanceSamplingExperiment of N(centre, I), every
    block a campaign batch (as mc rare's calls).  Its CV is the weighted sample's; it says nothing of
    failure regions the instrumental density does not reach."""
    import openturns as ot

    from mc.campaign.rare import _event
    from mc.campaign.rare_space import EngineBatches, _Model

    model = _Model(space, EngineBatches(spec, out, options), margins, n_calls, seed)
    ot.RandomGenerator.SetSeed(int(seed))
    d = space.dim
    aux = ot.Normal(ot.Point(list(map(float, centre))), ot.Point([1.0] * d), ot.IdentityMatrix(d))
    algo = ot.ProbabilitySimulationAlgorithm(_event(model, d), ot.ImportanceSamplingExperiment(aux))
    algo.setBlockSize(block)
    algo.setMaximumOuterSampling(max(1, n_calls // block))
    algo.setMaximumCoefficientOfVariation(0.0)  # the whole budget: no early stop on a noisy CV
    algo.run()
    r = algo.getResult()
    p, cov = float(r.getProbabilityEstimate()), float(r.getCoefficientOfVariation())
    _, G, _ = model.stacked()
    return {"p_f": p, "cov": cov, "n_calls": model.n_calls, "n_failing": int((G <= 0).sum())}


def starts_from_calls(U: np.ndarray, g: np.ndarray, n: int, min_dist: float) -> list[int]:
    """Indices of the ``n`` lowest-g calls, each at least ``min_dist`` (Euclidean, in u) from the others."""
    chosen: list[int] = []
    if n <= 0:
        return chosen
    for i in np.argsort(g):
        if all(np.linalg.norm(U[i] - U[k]) >= min_dist for k in chosen):
            chosen.append(int(i))
        if len(chosen) == n:
            break
    return chosen


def regression_corner(U: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, float]:
    """The corner of the cube where the least-squares plane of g on u is lowest, and the plane's R^2."""
    X = np.c_[np.ones(len(U)), U]
    b, *_ = np.linalg.lstsq(X, g, rcond=None)
    r2 = 1.0 - float(((g - X @ b) ** 2).sum() / ((g - g.mean()) ** 2).sum())
    return (b[1:] < 0).astype(float), r2


class _Calls:
    """U -> g through the campaign engine (one campaign per batch), every call kept for the table."""

    def __init__(self, space, spec, out: Path, options, margins, runner=None):
        from mc.campaign.rare_space import EngineBatches

        self.space, self.margins = space, margins
        self.batches = EngineBatches(spec, out, options, runner)
        self.U, self.G, self.rows = [], [], []

    def __call__(self, U: np.ndarray) -> np.ndarray:
        summ = self.batches(self.space.rows_from_unit(U), 0)
        m = self.margins(summ)
        g = m["g"].to_numpy(float)
        self.U.append(U)
        self.G.append(g)
        self.rows.append(summ.assign(g=g, governing=m.drop(columns=["g"]).idxmin(axis=1)))
        return g


def _z_of(space, u: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """The standard normal point of u (a coordinate on the cube's face is taken eps inside it)."""
    from scipy import stats

    y = stats.norm.ppf(np.clip(u, eps, 1.0 - eps))
    return np.linalg.solve(space.L, y)


def _worst_row(calls: _Calls, u: np.ndarray | None = None) -> dict:
    """The summary of the call of smallest g (or of the call nearest to u)."""
    import pandas as pd

    df = pd.concat(calls.rows, ignore_index=True)
    if u is None:
        r = df.loc[df["g"].idxmin()]
    else:
        r = df.iloc[int(np.argmin(np.abs(np.vstack(calls.U) - u).sum(axis=1)))]
    out = {"g": float(r["g"]), "governing": str(r["governing"]).removeprefix("margin_")}
    for c in SHOW:
        if c in df.columns:
            out[c] = float(r[c])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("--base", default=None)
    ap.add_argument("--requirements", default=None)
    ap.add_argument("--from", dest="from_calls", default=None, help="calls.parquet of an earlier mc rare run")
    ap.add_argument("--starts", type=int, default=2, help="lowest-g calls of --from to start from")
    ap.add_argument("--min-dist", type=float, default=0.5, help="least distance between starts (in u)")
    ap.add_argument("--corner", action="store_true", help="also start at the regression-guided corner")
    ap.add_argument("--step", type=float, default=0.2)
    ap.add_argument("--step-min", type=float, default=1 / 128)
    ap.add_argument("--max-calls", type=int, default=2000, help="per start")
    ap.add_argument("--stop-at-failure", action="store_true", help="end a start's search at its first g <= 0")
    ap.add_argument("--relax", type=int, default=0, help="calls for relaxing the worst failing point (0: none)")
    ap.add_argument("--is-calls", type=int, default=0, help="importance sampling around the relaxed point")
    ap.add_argument("--is-block", type=int, default=50)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    import pandas as pd

    from mc.campaign import dataset_store as ds
    from mc.campaign.api import CampaignOptions
    from mc.campaign.rare_space import StandardSpace
    from mc.campaign.spec import load_spec
    from mc.cli.rare_command import margins_for

    spec = load_spec(a.spec, base=a.base)
    space = StandardSpace(spec)
    margins = margins_for(a.requirements, a.spec, a.base)
    starts: list[tuple[str, np.ndarray]] = []
    if a.from_calls:
        df = pd.read_parquet(a.from_calls)
        U = space.unit(df[[f"z_{j + 1}" for j in range(space.dim)]].to_numpy(float))
        g = df["g"].to_numpy(float)
        for i in starts_from_calls(U, g, a.starts, a.min_dist):
            starts.append((f"call {i} of {Path(a.from_calls).parent.name} (g {g[i]:+.4f})", U[i]))
        if a.corner:  # first: the search's widest step
            c, r2 = regression_corner(U, g)
            starts.insert(0, (f"regression corner (linear R^2 {r2:.2f} over {len(g)} calls)", c))
    elif a.corner:
        raise SystemExit("--corner needs --from (the calls the regression is fitted to)")
    starts = starts or [("centre of the cube", np.full(space.dim, 0.5))]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    opts = CampaignOptions(jobs=a.jobs, history="none")
    results = []
    with ds.campaign_lock(out, "worst_case_search"):
        for k, (label, x0) in enumerate(starts):
            t0 = time.perf_counter()
            print(f"start {k}: {label}", flush=True)
            calls = _Calls(space, spec, out / f"start-{k}", opts, margins)
            stop = 0.0 if a.stop_at_failure else -np.inf
            r = compass_search(calls, x0, a.step, a.step_min, a.max_calls, lambda s: print(s, flush=True), stop)
            worst = _worst_row(calls)
            at_bound = int(((r["x"] <= 0.0) | (r["x"] >= 1.0)).sum())
            row = {"start": label, "g0": float(calls.G[0][0]), **worst, "calls": r["calls"]}
            row |= {"coords_at_bound": at_bound, "wall_s": time.perf_counter() - t0}
            row["u"] = dict(zip(space.columns, map(float, r["x"])))
            row["inputs"] = {c: float(v) for c, v in space.rows_from_unit(r["x"][None, :]).iloc[0].items()}
            row["history"] = r["history"]
            if a.relax and worst["g"] <= 0:
                z0 = _z_of(space, np.vstack(calls.U)[np.argmin(np.concatenate(calls.G))])
                print(f"start {k}: relaxing the failing point toward the median (|z| {np.linalg.norm(z0):.2f})")
                rl = relax_failure(lambda Z: calls(space.unit(Z)), z0, a.relax, lambda s: print(s, flush=True))
                row["relaxed"] = {
                    "beta": float(np.linalg.norm(rl["z"])),
                    "g": rl["g"],
                    "calls": rl["calls"],
                    "z": dict(zip(space.columns, map(float, rl["z"]))),
                    "inputs": {c: float(v) for c, v in space.rows(rl["z"][None, :]).iloc[0].items()},
                    "worst": _worst_row(calls, space.unit(rl["z"][None, :])[0]),
                    "history": rl["history"],
                }
                print(
                    f"start {k}: failing point with |z| = {row['relaxed']['beta']:.3f} (g {rl['g']:+.4f}) "
                    f"after {rl['calls']} calls",
                    flush=True,
                )
                if a.is_calls:
                    t1 = time.perf_counter()
                    est = importance_sampling(
                        space, spec, out / f"start-{k}-is", opts, margins, rl["z"], a.is_calls, a.is_block, 1
                    )
                    row["importance_sampling"] = est | {"wall_s": time.perf_counter() - t1}
                    print(
                        f"start {k}: importance sampling N(z*, I): p_f = {est['p_f']:.3e}, CV {est['cov']:.3f}, "
                        f"{est['n_failing']} of {est['n_calls']} calls failing",
                        flush=True,
                    )
            results.append(row)
            shown = ", ".join(f"{c} {worst[c]:.4g}" for c in SHOW if c in worst)
            print(
                f"start {k}: g {row['g0']:+.4f} -> {worst['g']:+.4f} ({worst['governing']}; {shown}) in "
                f"{r['calls']} calls, {at_bound} of {space.dim} coordinates on the support's bound "
                f"({row['wall_s']:.0f} s)",
                flush=True,
            )
    (out / "worst_case.json").write_text(json.dumps({"spec": a.spec, "base": a.base, "starts": results}, indent=1))
    n = sum(r["calls"] for r in results)
    best = min(results, key=lambda r: r["g"])
    print(f"smallest g over {len(results)} starts and {n} calls: {best['g']:+.4f} ({best['governing']})")


if __name__ == "__main__":
    main()
