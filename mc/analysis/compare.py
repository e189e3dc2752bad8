"""Two campaigns side by side (``mc compare A B``): did the failure rate, the margins or the outputs move?

A is the reference (a baseline, the old design or code), B the candidate.  Each campaign is judged by
the same requirements file, each against its own case (limits that name ``case.X`` / ``nominal.X``
follow each campaign, :func:`mc.analysis.requirements.for_campaign`).

* **Failure rates**: k_A/n_A and k_B/n_B, their difference p_B - p_A with Newcombe's hybrid score
  interval (method 10 of Newcombe 1998, from two Wilson intervals) at the stated confidence, and
  Boschloo's exact unconditional test (:func:`scipy.stats.boschloo_exact`, one-sided, H1: p_B > p_A).
  Paired campaigns (common random numbers: same spec identity, seed and design, so run i of A and of B
  drew the same sample) also get the exact McNemar test on the discordant runs (binomial on b + c).
* **Margins**: per criterion the worst and the median signed margin in A and in B (the margins of
  ``mc check``).
* **Outputs**: per summary output the two-sample Kolmogorov-Smirnov test (:func:`scipy.stats.ks_2samp`)
  with Holm-adjusted p-values over the outputs, and effect sizes: the shift of the medians, Cliff's
  delta (P(B > A) - P(B < A)) and the standardised mean difference; paired campaigns also the per-run
  differences B_i - A_i (median and the Wilcoxon signed-rank test).
* **Envelopes**: the median and 90 % band of the tether lengths over time, A and B overlaid.

**The CI gate** (the exit status): "B is no worse than A at the stated confidence".  Without a margin
(``--margin 0``) B fails when it is *significantly worse*: Boschloo's one-sided p-value (McNemar's when
paired) is below 1 - confidence.  With a non-inferiority margin d > 0, B passes only when the upper
one-sided confidence bound of p_B - p_A lies below d (it must *show* it is no worse than A by more
than d).  Exit 0: no worse; 1: worse (or not shown to be within d); 2: broken input.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from mc.errors import EXIT_NOT_PASS, EXIT_OK, InputError

from .dataset_reader import Campaign, derived_columns, open_campaign
from .fmt import pct
from .requirements import Requirements, for_campaign, load_requirements

__all__ = [
    "compare",
    "CompareResult",
    "newcombe_interval",
    "cliffs_delta",
    "paired",
    "format_compare",
    "mcnemar_exact",
]


def _wilson(k: int, n: int, z: float) -> tuple[float, float]:
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def newcombe_interval(k_a: int, n_a: int, k_b: int, n_b: int, confidence: float = 0.95, sided: int = 2):
    """Newcombe's hybrid score interval for p_B - p_A (Newcombe 1998, method 10).

    Parameters
    ----------
    k_a, n_a : int
        Failures and runs of A.
    k_b, n_b : int
        Failures and runs of B.
    confidence : float
        Level (0..1).
    sided : {1, 2}
        2: the two-sided interval at ``confidence``; 1: each end is a one-sided bound at ``confidence``
        (the interval then has two-sided level 2 confidence - 1).

    Returns
    -------
    tuple of (float, float)
        (lower, upper), clipped to [-1, 1].
    """
    alpha = 1 - confidence
    z = stats.norm.ppf(1 - alpha / (2 if sided == 2 else 1))
    pa, pb = k_a / n_a, k_b / n_b
    la, ua = _wilson(k_a, n_a, z)
    lb, ub = _wilson(k_b, n_b, z)
    d = pb - pa
    lo = d - math.sqrt((pb - lb) ** 2 + (ua - pa) ** 2)
    hi = d + math.sqrt((ub - pb) ** 2 + (pa - la) ** 2)
    return max(-1.0, lo), min(1.0, hi)


def mcnemar_exact(fail_b_only: int, fail_a_only: int) -> dict:
    """McNemar's exact test on the discordant pairs of two paired verdicts (binomial on b + c, p = 1/2).

    Parameters
    ----------
    fail_b_only : int
        Pairs failing in B (the candidate: the other design, code or model) only.
    fail_a_only : int
        Pairs failing in A (the reference) only.

    Returns
    -------
    dict
        ``fail_b_only``, ``fail_a_only``, ``p_b_worse`` (one-sided, H1: B fails more often; exact binomial,
        :func:`scipy.stats.binomtest`), ``p_b_better`` (one-sided, H1: B fails less often) and
        ``p_two_sided``; all 1 without discordant pairs.
    """
    b, c = int(fail_b_only), int(fail_a_only)
    n = b + c
    out = {"fail_b_only": b, "fail_a_only": c, "p_b_worse": 1.0, "p_b_better": 1.0, "p_two_sided": 1.0}
    if n:
        for key, alt in (("p_b_worse", "greater"), ("p_b_better", "less"), ("p_two_sided", "two-sided")):
            out[key] = float(stats.binomtest(b, n, 0.5, alternative=alt).pvalue)
    return out


def cliffs_delta(a: np.ndarray, b: np.ndarray) -> float:
    """Cliff's delta P(B > A) - P(B < A) over all pairs (ties count half to neither), from ranks: O(n log n).

    Parameters
    ----------
    a : ndarray
        The values of A.
    b : ndarray
        The values of B.

    Returns
    -------
    float
        Delta in [-1, 1]; NaN when either is empty.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if not len(a) or not len(b):
        return math.nan
    u = stats.mannwhitneyu(b, a, alternative="two-sided").statistic  # pairs with b > a, ties halved
    return float(2.0 * u / (len(a) * len(b)) - 1.0)


def paired(a: Campaign, b: Campaign) -> bool:
    """Whether two campaigns used common random numbers.

    The same spec text, seed, design and run count, so run i drew the same unit sample in both, whatever
    base case each flew (``mc run SPEC --base X`` vs ``--base Y``: mc sweep's CRN).

    Parameters
    ----------
    a : Campaign
        The reference.
    b : Campaign
        The candidate.

    Returns
    -------
    bool
        True when run i of A and of B are paired.
    """
    ia, ib = a.manifest.get("identity") or {}, b.manifest.get("identity") or {}
    keys = ("seed", "design", "n", "n_runs")
    same = all(ia.get(k) == ib.get(k) for k in keys) and ia.get("seed") is not None
    ta, tb = ((m.manifest.get("spec") or {}).get("text") for m in (a, b))
    return bool(same and ta is not None and ta == tb)


@dataclass
class CompareResult:
    a: str
    b: str
    requirements: str
    confidence: float
    margin: float
    paired: bool
    rates: dict
    criteria: list = field(default_factory=list)
    outputs: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    verdict: str = ""
    exit_code: int = EXIT_OK

    def to_json(self) -> str:
        def clean(x):
            if isinstance(x, float) and not math.isfinite(x):
                return None
            if isinstance(x, dict):
                return {k: clean(v) for k, v in x.items()}
            if isinstance(x, list):
                return [clean(v) for v in x]
            if isinstance(x, (np.floating, np.integer, np.bool_)):
                return clean(x.item())
            return x

        return json.dumps(clean(asdict(self)), indent=1)


def _fails(camp: Campaign, reqs: Requirements) -> tuple[pd.DataFrame, np.ndarray, dict]:
    df = derived_columns(camp.summary)
    any_fail = np.zeros(len(df), bool)
    margins = {}
    for c in reqs.criteria:
        any_fail |= ~c.passes(df)
        margins[c.name] = c.margin(df)
    return df, any_fail, margins


def _rates(fa, fb, ids_a, ids_b, pair: bool, confidence: float, margin: float) -> dict:
    ka, na, kb, nb = int(fa.sum()), len(fa), int(fb.sum()), len(fb)
    if na == 0 or nb == 0:
        raise InputError(f"mc compare: a campaign without runs (n_A = {na}, n_B = {nb})")
    lo2, hi2 = newcombe_interval(ka, na, kb, nb, confidence, sided=2)
    hi1 = newcombe_interval(ka, na, kb, nb, confidence, sided=1)[1]
    # Boschloo (one-sided, H1: p_B > p_A); table rows: B, A; columns: fail, pass
    table = [[kb, nb - kb], [ka, na - ka]]
    p_worse = float(stats.boschloo_exact(table, alternative="greater").pvalue) if ka + kb else 1.0  # 0 vs 0: nan
    r = {
        "k_a": ka,
        "n_a": na,
        "rate_a": ka / na,
        "k_b": kb,
        "n_b": nb,
        "rate_b": kb / nb,
        "difference": kb / nb - ka / na,
        "interval": [lo2, hi2],
        "interval_method": "Newcombe hybrid score (method 10), two-sided",
        "upper_one_sided": hi1,
        "p_b_worse_boschloo": p_worse,
        "p_two_sided_fisher": float(stats.fisher_exact([[kb, nb - kb], [ka, na - ka]]).pvalue),
    }
    if pair:
        common = np.intersect1d(ids_a, ids_b)
        sa = pd.Series(fa, index=ids_a).loc[common].to_numpy()
        sb = pd.Series(fb, index=ids_b).loc[common].to_numpy()
        m = mcnemar_exact(int((sb & ~sa).sum()), int((sa & ~sb).sum()))
        r["mcnemar"] = {"pairs": int(len(common)), **{k: m[k] for k in ("fail_b_only", "fail_a_only", "p_b_worse")}}
    return r


def _gate(r: dict, pair: bool, confidence: float, margin: float) -> tuple[str, int]:
    alpha = 1 - confidence
    if margin > 0:
        ok = r["upper_one_sided"] < margin
        how = (
            f"upper {confidence:.0%} bound of p_B - p_A = {100 * r['upper_one_sided']:.3g} % "
            f"{'<' if ok else '>='} margin {100 * margin:.3g} %"
        )
        return (("NO WORSE: " if ok else "WORSE (not shown within the margin): ") + how), (
            EXIT_OK if ok else EXIT_NOT_PASS
        )
    p = r["mcnemar"]["p_b_worse"] if pair else r["p_b_worse_boschloo"]
    test = "exact McNemar (paired runs)" if pair else "Boschloo exact"
    worse = p < alpha
    return (
        f"{'WORSE' if worse else 'NO WORSE'}: {test} one-sided p = {p:.3g} "
        f"{'<' if worse else '>='} {alpha:.3g} for p_B > p_A"
    ), (EXIT_NOT_PASS if worse else EXIT_OK)


def _criteria(reqs_a, ma: dict, mb: dict) -> list[dict]:
    rows = []
    for c in reqs_a.criteria:
        xa, xb = ma[c.name], mb[c.name]
        rows.append(
            {
                "name": c.name,
                "graded": c.graded,
                "worst_a": float(np.nanmin(np.where(np.isnan(xa), -np.inf, xa))) if len(xa) else math.nan,
                "worst_b": float(np.nanmin(np.where(np.isnan(xb), -np.inf, xb))) if len(xb) else math.nan,
                "median_a": float(np.nanmedian(xa)) if np.isfinite(xa).any() else math.nan,
                "median_b": float(np.nanmedian(xb)) if np.isfinite(xb).any() else math.nan,
            }
        )
    return rows


def _numeric(df: pd.DataFrame, col: str) -> np.ndarray:
    return pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)


def _outputs(da, db, pair: bool) -> list[dict]:
    from mc.outputs import SUMMARY

    rows = []
    for o in SUMMARY:
        if o.name not in da or o.name not in db or not o.dtype.startswith(("float", "int")):
            continue
        xa, xb = _numeric(da, o.name), _numeric(db, o.name)
        xa, xb = xa[np.isfinite(xa)], xb[np.isfinite(xb)]
        if len(xa) < 2 or len(xb) < 2 or (np.ptp(xa) == 0 and np.ptp(xb) == 0 and xa[0] == xb[0]):
            continue
        sd = math.sqrt((np.var(xa, ddof=1) + np.var(xb, ddof=1)) / 2)
        row = {
            "output": o.name,
            "unit": o.unit,
            "median_a": float(np.median(xa)),
            "median_b": float(np.median(xb)),
            "ks": float(stats.ks_2samp(xa, xb).statistic),
            "p_ks": float(stats.ks_2samp(xa, xb).pvalue),
            "cliffs_delta": cliffs_delta(xa, xb),
            "smd": float((xb.mean() - xa.mean()) / sd) if sd > 0 else math.nan,
        }
        if pair:
            s = pd.Series(_numeric(db, o.name), index=db["run_id"]) - pd.Series(
                _numeric(da, o.name), index=da["run_id"]
            )
            d = s.dropna().to_numpy()
            d = d[np.isfinite(d)]
            row["paired_median_diff"] = float(np.median(d)) if len(d) else math.nan
            row["p_paired_wilcoxon"] = float(stats.wilcoxon(d).pvalue) if len(d) > 1 and np.any(d != 0) else 1.0
        rows.append(row)
    p = np.array([r["p_ks"] for r in rows])
    order = np.argsort(p)
    m = len(p)
    running = 0.0
    for rank, i in enumerate(order):  # Holm step-down
        running = max(running, min(1.0, (m - rank) * p[i]))
        rows[i]["p_ks_holm"] = running
    return sorted(rows, key=lambda r: (r["p_ks"], -abs(r["smd"]) if math.isfinite(r["smd"]) else 0.0))


def _envelope_figure(a: Campaign, b: Campaign, out: Path, labels) -> list[str]:
    from .envelopes import compute_envelopes

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chans = ["L_1", "L_2", "L_3"]
    ea, eb = (compute_envelopes(c, chans, max_failed_traces=0) for c in (a, b))
    have = [c for c in chans if c in ea and c in eb]
    if not have:
        return []
    fig, axes = plt.subplots(1, len(have), figsize=(4.2 * len(have), 3.4), squeeze=False)
    for ax, ch in zip(axes[0], have):
        for env, color, lab in ((ea[ch], "tab:blue", labels[0]), (eb[ch], "tab:orange", labels[1])):
            lo, hi = env.band(0.90)
            ax.fill_between(env.t, lo, hi, color=color, alpha=0.25, lw=0)
            ax.plot(env.t, env.median, color=color, lw=1.4, label=f"{lab}: median, 90 % band")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"{ch} ({ea[ch].unit or 'm'})")
        ax.set_title(f"tether length {ch}")
    axes[0][0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "compare_envelope_length.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return [str(path)]


def compare(
    a_dir, b_dir, requirements=None, *, confidence: float = 0.95, margin: float = 0.0, out_dir=None
) -> CompareResult:
    """Compare campaign B with the reference A (``mc compare A B``; the tests are in the module docstring).

    Parameters
    ----------
    a_dir : str or Path
        The reference campaign (a baseline, the old design or code).
    b_dir : str or Path
        The candidate campaign.
    requirements : str or Path, optional
        Requirements TOML judging both (default ``pipelines/requirements.toml``); ``case.X`` / ``nominal.X``
        limits follow each campaign.
    confidence : float
        Level of the intervals and of the gate (0..1).
    margin : float
        Non-inferiority margin d of the gate on p_B - p_A (0: B fails only when significantly worse).
    out_dir : str or Path, optional
        Also draw the overlaid envelopes there.

    Returns
    -------
    CompareResult
        Rates with their difference and tests, margins per criterion, outputs with tests and effect sizes,
        the figures, the verdict and its exit code.

    Raises
    ------
    mc.errors.InputError
        Broken input (one line, exit 2).
    """
    if not 0 < confidence < 1:
        raise InputError(f"--confidence: must be in (0, 1), got {confidence}")
    if not 0 <= margin < 1:
        raise InputError(f"--margin: must be in [0, 1), got {margin}")
    a, b = open_campaign(a_dir), open_campaign(b_dir)
    raw = load_requirements(requirements)
    ra, rb = for_campaign(raw, a), for_campaign(raw, b)
    da, fa, ma = _fails(a, ra)
    db, fb, mb = _fails(b, rb)
    pair = paired(a, b)
    rates = _rates(fa, fb, da["run_id"].to_numpy(), db["run_id"].to_numpy(), pair, confidence, margin)
    verdict, code = _gate(rates, pair, confidence, margin)
    res = CompareResult(
        a=str(a_dir),
        b=str(b_dir),
        requirements=str(raw.path),
        confidence=confidence,
        margin=margin,
        paired=pair,
        rates=rates,
        criteria=_criteria(ra, ma, mb),
        outputs=_outputs(da, db, pair),
        verdict=verdict,
        exit_code=code,
    )
    if out_dir is not None:
        res.figures = _envelope_figure(a, b, Path(out_dir), (f"A {a.name}", f"B {b.name}"))
    return res


def format_compare(r: CompareResult, top: int = 12) -> str:
    """The text of ``mc compare``: rates and the gate, margins per criterion, the outputs that moved most.

    Parameters
    ----------
    r : CompareResult
        What :func:`compare` returned.
    top : int
        Outputs listed.

    Returns
    -------
    str
        The text.
    """
    q = r.rates
    lo, hi = q["interval"]
    out = [
        f"A = {r.a}   B = {r.b}   requirements {r.requirements}   "
        f"({'paired: common random numbers, same spec and seed' if r.paired else 'independent samples'})",
        f"failure rate  A {q['k_a']}/{q['n_a']} = {pct(q['rate_a'])}   B {q['k_b']}/{q['n_b']} = {pct(q['rate_b'])}   "
        f"B - A = {pct(q['difference'])}, {r.confidence:.0%} interval [{pct(lo)}, {pct(hi)}] (Newcombe score)",
        f"  Boschloo exact, H1 p_B > p_A: p = {q['p_b_worse_boschloo']:.3g}; Fisher two-sided p = {q['p_two_sided_fisher']:.3g}",
    ]
    if "mcnemar" in q:
        m = q["mcnemar"]
        out.append(
            f"  paired: {m['pairs']} runs, failing in B only {m['fail_b_only']}, in A only {m['fail_a_only']}: "
            f"exact McNemar p = {m['p_b_worse']:.3g} (H1: B worse)"
        )
    w = max([len("criterion")] + [len(c["name"]) for c in r.criteria])
    out.append(
        f"{'criterion':<{w}}  {'worst A':>9}  {'worst B':>9}  {'median A':>9}  {'median B':>9}   (margins, % of band)"
    )
    for c in r.criteria:
        f = lambda x: "-" if not math.isfinite(x) else f"{100 * x:+.1f}"  # noqa: E731
        out.append(
            f"{c['name']:<{w}}  {f(c['worst_a']):>9}  {f(c['worst_b']):>9}  {f(c['median_a']):>9}  {f(c['median_b']):>9}"
        )
    if r.outputs:
        w = max(len("output"), *(len(o["output"]) for o in r.outputs[:top]))
        pair = r.paired
        head = f"{'output':<{w}}  {'median A':>11}  {'median B':>11}  {'KS D':>5}  {'p (Holm)':>9}  {'Cliff d':>7}  {'SMD':>6}"
        out.append(head + ("  paired median B-A" if pair else ""))
        for o in r.outputs[:top]:
            line = (
                f"{o['output']:<{w}}  {o['median_a']:>11.5g}  {o['median_b']:>11.5g}  {o['ks']:>5.2f}  "
                f"{o['p_ks_holm']:>9.3g}  {o['cliffs_delta']:>+7.2f}  {o['smd']:>+6.2f}"
            )
            if pair:
                line += f"  {o['paired_median_diff']:+.4g} (Wilcoxon p {o['p_paired_wilcoxon']:.3g})"
            out.append(line)
        if len(r.outputs) > top:
            out.append(f"... {len(r.outputs) - top} more outputs in --json")
    for f in r.figures:
        out.append(f"figure: {f}")
    out.append(f"verdict: {r.verdict} (exit {r.exit_code})")
    return "\n".join(out)
