"""Does a verdict survive a higher-fidelity model?  The paired analysis of ``mc fidelity``'s re-flights.

``mc fidelity CAMPAIGN --set tether_nodes=8`` (the campaign layer, :func:`mc.campaign.reflight.refly_fidelity`)
flies every failing run of a campaign and a simple random sample of its passing runs again with the same
inputs and program (common random numbers) and some case fields replaced: tethers with mass (issue 27).
This module judges those rows against the same requirements (it never runs the simulator):

* **per run**: the verdict before (the campaign's row) and after (the re-flight), the failed criteria after,
  and the change of the final spin, the final sides and the peak tension;
* **the 2x2 table** of the re-flown pairs (fail/pass before x fail/pass after);
* **McNemar's exact test** on the discordant pairs (:func:`mc.analysis.compare.mcnemar_exact`): with every
  passing run re-flown (``--passing all``: a paired campaign) it tests p_after = p_before for the design;
* **the paired difference of failure rates** p_after - p_before over the campaign's runs.  The failing runs
  are a census, the passing ones a sample, so the difference is the stratified estimate
  ``(N_P b/m - c) / N`` (c failing runs that pass after, b of the m sampled passing runs that fail after,
  N_P passing runs in all, N runs) with an exact interval: Clopper-Pearson on b of m, the only sampled part
  (the interval holds for this campaign's runs).  With every passing run re-flown it is the exact
  conditional interval of the paired difference given the b + c discordant runs (Clopper-Pearson on b of
  b + c, mapped to ((b + c) / N) (2 pi - 1)).  The sampled design also gets the exact test of "no change"
  for this campaign (under it the passing runs hold c flips: b is hypergeometric);
* **the changes** of each output in :data:`CHANGE_COLUMNS`: median, min and max of the paired differences
  after - before, over the runs that completed both times.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd
from scipy import stats

from mc.campaign.dataset_store import FIDELITY_VARIANT

from .compare import mcnemar_exact
from .requirements import Requirements

__all__ = ["CHANGE_COLUMNS", "FidelityResult", "paired_difference", "judge_fidelity", "load_fidelity"]

CHANGE_COLUMNS = ("omega_final", "side_final_1", "side_final_2", "side_final_3", "tension_max_N")
"""The outputs whose paired change the analysis reports (names of the output contract, mc/outputs.py)."""

FAIL, PASS = "FAIL", "PASS"


@dataclass(frozen=True)
class FidelityResult:
    """The paired verdicts of a campaign's runs without and with the replaced case fields."""

    sets: dict
    n_campaign: int
    n_failing: int  # failing runs of the campaign: all re-flown (a census)
    n_passing: int  # passing runs of the campaign, of which ``len(passing_ids)`` were re-flown
    failing_ids: tuple
    passing_ids: tuple
    table: dict  # fail_fail, fail_pass, pass_fail, pass_pass: before_after among the re-flown runs
    mcnemar: dict
    difference: dict
    changes: list = field(default_factory=list)
    per_run: list = field(default_factory=list)
    not_reflown: tuple = ()  # failing runs (by these requirements) without a re-flight
    not_reproduced: tuple = ()  # re-flown runs whose stored verdict this code's reference re-flight does not repeat
    seed: object = None
    wall_s: float | None = None

    @property
    def label(self) -> str:
        """The replaced fields, e.g. ``tether_nodes=8``."""
        return ", ".join(f"{k}={v}" for k, v in self.sets.items())

    def text(self) -> str:
        """One line for the verdict and the report's first screen."""
        t, d = self.table, self.difference
        lo, hi = d["interval"]
        s = (
            f"fidelity ({self.label}): {t['fail_fail']} of {self.n_failing} failing runs still fail, "
            f"{t['fail_pass']} pass; {t['pass_fail']} of {len(self.passing_ids)} sampled passing runs fail; "
            f"paired difference of failure rates {_pp(d['estimate'])} ({d['confidence']:.0%} exact interval "
            f"{_pp(lo)} .. {_pp(hi)}); McNemar exact p = {self.mcnemar['p_two_sided']:.3g}"
        )
        if self.not_reflown:
            s += f"; {len(self.not_reflown)} failing runs not re-flown (mc fidelity again)"
        if self.not_reproduced:
            s += f"; {len(self.not_reproduced)} stored verdicts not reproduced by this code's reference re-flight"
        return s

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(label=self.label, text=self.text())
        return _finite(d)


def _pp(x: float) -> str:
    return f"{100 * x:+.3g} %" if math.isfinite(x) else "n/a (no passing run re-flown)"


def _finite(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return _finite(x.item())
    return x


def _cp(k: int, n: int, confidence: float) -> tuple[float, float]:
    if n == 0:
        return 0.0, 1.0
    ci = stats.binomtest(k, n).proportion_ci(confidence, method="exact")
    return float(ci.low), float(ci.high)


def paired_difference(
    failing: tuple[int, int], passing: tuple[int, int], m: int, n_passing: int, n_runs: int, confidence: float = 0.95
) -> dict:
    """The paired difference of failure rates p_after - p_before of a campaign, with its exact interval.

    Parameters
    ----------
    failing : (int, int)
        Among the campaign's failing runs (all re-flown, a census): how many fail after but not before, and how
        many fail before but not after (the usual change: ``(0, c)``).
    passing : (int, int)
        The same two counts among the ``m`` re-flown passing runs (the usual change: ``(b, 0)``).
    m : int
        Passing runs re-flown (a simple random sample of the ``n_passing``; ``m = n_passing``: all).
    n_passing : int
        Passing runs of the campaign.
    n_runs : int
        Runs of the campaign.
    confidence : float
        Two-sided level of the interval.

    Returns
    -------
    dict
        ``estimate``, ``interval`` [lo, hi], ``confidence``, ``method``, and for a sampled passing stratum whose
        runs only flip to failing, ``p_no_change`` (exact, hypergeometric: this campaign's difference is 0).
    """
    (f_up, f_down), (p_up, p_down) = failing, passing
    if n_runs <= 0 or not 0 <= m <= n_passing or not 0 <= p_up + p_down <= m:
        raise ValueError(f"paired_difference: inconsistent counts {failing} {passing} m={m} N_P={n_passing} N={n_runs}")
    out = {"confidence": confidence}
    if m == n_passing:  # every run re-flown: the paired campaign
        b, c = f_up + p_up, f_down + p_down
        nd = b + c
        lo, hi = _cp(b, nd, confidence) if nd else (0.5, 0.5)
        out.update(
            estimate=(b - c) / n_runs,
            interval=[nd * (2 * lo - 1) / n_runs, nd * (2 * hi - 1) / n_runs],
            method="exact conditional on the b + c discordant runs (Clopper-Pearson on b of b + c)",
        )
        return out
    s_f = f_up - f_down  # the census stratum's part: known exactly
    est = (s_f + n_passing * (p_up - p_down) / m) / n_runs if m else math.nan
    how = f"stratified: failing runs a census, {m} of {n_passing} passing runs a random sample; "
    if p_down == 0:
        lo, hi = _cp(p_up, m, confidence)
        out.update(
            interval=[(s_f + n_passing * lo) / n_runs, (s_f + n_passing * hi) / n_runs],
            method=how + "Clopper-Pearson on the sample's flips (for this campaign's runs)",
        )
        if m and f_up == 0:  # H0: the passing runs hold exactly f_down flips (difference 0): hypergeometric
            dist = stats.hypergeom(n_passing, min(f_down, n_passing), m)
            pmf = dist.pmf(np.arange(0, m + 1))
            out["p_no_change"] = float(min(1.0, pmf[pmf <= pmf[p_up] * (1 + 1e-7)].sum()))
    else:  # flips both ways in the sample: a Clopper-Pearson interval for each share, Bonferroni
        half = 1 - (1 - confidence) / 2
        (lu, hu), (ld, hd) = _cp(p_up, m, half), _cp(p_down, m, half)
        out.update(
            interval=[(s_f + n_passing * (lu - hd)) / n_runs, (s_f + n_passing * (hu - ld)) / n_runs],
            method=how + "Clopper-Pearson on each way's flips, Bonferroni (for this campaign's runs)",
        )
    out["estimate"] = est
    return out


def _fails(df: pd.DataFrame, reqs: Requirements) -> tuple[np.ndarray, list[list[str]]]:
    from .dataset_reader import derived_columns

    d = derived_columns(df.reset_index(drop=True))
    fail = np.zeros(len(d), bool)
    names: list[list[str]] = [[] for _ in range(len(d))]
    for c in reqs.criteria:
        f = ~c.passes(d)
        fail |= f
        for i in np.flatnonzero(f):
            names[i].append(c.name)
    return fail, names


def _with_outputs(stored: pd.DataFrame, rows: pd.DataFrame, flown: list) -> pd.DataFrame:
    """The stored rows of ``flown`` with the outputs of re-flight ``rows`` (the inputs, and limits on them, kept)."""
    out = stored.copy()
    if not len(rows):  # a re-flight of an older mc fidelity without its reference rows: the stored rows
        return out
    outs = rows.drop_duplicates("run_id", keep="last").set_index("run_id").loc[flown]
    for col in outs.columns:
        if col != FIDELITY_VARIANT:
            out[col] = outs[col].to_numpy()
    return out


def _changes(before: pd.DataFrame, after: pd.DataFrame) -> list[dict]:
    from mc.outputs import label_of, unit_of

    ok = (before["status"].to_numpy() == 0) & (after["status"].to_numpy() == 0)
    rows = []
    for col in CHANGE_COLUMNS:
        if col not in before or col not in after:
            continue
        a = pd.to_numeric(before[col], errors="coerce").to_numpy(float)
        b = pd.to_numeric(after[col], errors="coerce").to_numpy(float)
        d = (b - a)[ok & np.isfinite(a) & np.isfinite(b)]
        rows.append(
            {
                "output": col,
                "label": label_of(col),
                "unit": unit_of(col, ""),
                "n": int(len(d)),
                "median_before": float(np.median(a[ok])) if ok.any() else math.nan,
                "median_after": float(np.median(b[ok])) if ok.any() else math.nan,
                "median_diff": float(np.median(d)) if len(d) else math.nan,
                "min_diff": float(d.min()) if len(d) else math.nan,
                "max_diff": float(d.max()) if len(d) else math.nan,
            }
        )
    return rows


def judge_fidelity(summary, before_fail, rows, meta: dict, reqs: Requirements, confidence: float = 0.95):
    """The paired analysis of a campaign's fidelity re-flights.

    Parameters
    ----------
    summary : pandas.DataFrame
        The campaign's summary (run_id, inputs, outputs).
    before_fail : array of bool
        Per summary row: the run fails overall (the campaign's verdict, every criterion).
    rows : pandas.DataFrame
        ``fidelity.parquet``: run_id and the summary outputs flown with ``meta["sets"]``.
    meta : dict
        ``fidelity.json`` (sets, strata, n_passing, seed, wall_s).
    reqs : Requirements
        The criteria the verdict used (resolved for the campaign).
    confidence : float
        Level of the interval on the paired difference.

    Returns
    -------
    FidelityResult
        Per run, the 2x2 table, McNemar's exact test, the paired difference and the output changes.
    """
    ids = summary["run_id"].to_numpy()
    bf = pd.Series(np.asarray(before_fail, bool), index=ids)
    strata = meta.get("strata") or {}
    fail_ids = [int(i) for i in strata.get("failing", [])]
    pass_ids = [int(i) for i in strata.get("passing", [])]
    flown = sorted(set(int(i) for i in rows["run_id"]) & set(fail_ids + pass_ids) & set(int(i) for i in ids))
    stored = summary.set_index("run_id").loc[flown].reset_index()
    var = rows[FIDELITY_VARIANT] if FIDELITY_VARIANT in rows else pd.Series(["changed"] * len(rows), index=rows.index)
    before = _with_outputs(stored, rows[var == "reference"], flown)
    after = _with_outputs(stored, rows[var == "changed"], flown)
    bf_flown = bf.loc[flown].to_numpy() if flown else np.zeros(0, bool)
    b4 = _fails(before, reqs)[0] if flown else np.zeros(0, bool)
    af, af_names = _fails(after, reqs) if flown else (np.zeros(0, bool), [])
    table = {
        "fail_fail": int((b4 & af).sum()),
        "fail_pass": int((b4 & ~af).sum()),
        "pass_fail": int((~b4 & af).sum()),
        "pass_pass": int((~b4 & ~af).sum()),
    }
    n_runs, n_fail = len(ids), int(bf.sum())
    n_pass_total = int(meta.get("n_passing", n_runs - n_fail))
    up, down = ~b4 & af, b4 & ~af
    m = int((~bf_flown).sum())
    diff = paired_difference(
        (int((up & bf_flown).sum()), int((down & bf_flown).sum())),
        (int((up & ~bf_flown).sum()), int((down & ~bf_flown).sum())),
        m,
        n_pass_total,
        n_runs,
        confidence,
    )
    per_run = []
    for i, rid in enumerate(flown):
        rec = {
            "run_id": rid,
            "stratum": "failing" if bf_flown[i] else "passing",
            "stored": FAIL if bf_flown[i] else PASS,
            "before": FAIL if b4[i] else PASS,
            "after": FAIL if af[i] else PASS,
            "status_after": int(after["status"].iloc[i]),
            "failed_after": af_names[i],
        }
        for col in ("omega_final", "tension_max_N"):
            if col in before and col in after:
                rec[f"{col}_before"], rec[f"{col}_after"] = float(before[col].iloc[i]), float(after[col].iloc[i])
        per_run.append(rec)
    return FidelityResult(
        sets=dict(meta.get("sets") or {}),
        n_campaign=n_runs,
        n_failing=n_fail,
        n_passing=n_pass_total,
        failing_ids=tuple(i for i in flown if bf.loc[i]),
        passing_ids=tuple(i for i in flown if not bf.loc[i]),
        not_reproduced=tuple(int(r) for r, x, y in zip(flown, bf_flown, b4) if x != y),
        table=table,
        mcnemar=mcnemar_exact(table["pass_fail"], table["fail_pass"]),
        difference=diff,
        changes=_changes(before, after) if flown else [],
        per_run=per_run,
        not_reflown=tuple(int(i) for i in ids[np.asarray(before_fail, bool)] if int(i) not in set(flown)),
        seed=meta.get("seed"),
        wall_s=meta.get("wall_s"),
    )


def load_fidelity(campaign, before_fail, reqs: Requirements, confidence: float = 0.95):
    """The fidelity analysis of a campaign from its re-flights (``mc fidelity``), or None without them.

    Parameters
    ----------
    campaign : Campaign
        The loaded campaign (:func:`mc.analysis.dataset_reader.open_campaign`).
    before_fail : array of bool
        Per summary row: the run fails overall.
    reqs : Requirements
        The criteria the verdict used (resolved for the campaign).
    confidence : float
        Level of the interval on the paired difference.

    Returns
    -------
    FidelityResult or None
        None when the campaign has no fidelity re-flights.
    """
    from mc.campaign.dataset_store import read_fidelity

    rows, meta = read_fidelity(campaign.path)
    if rows is None:
        return None
    return judge_fidelity(campaign.summary, before_fail, rows, meta, reqs, confidence)
