"""Verdict of a campaign against its requirements (``mc check``).

For each criterion and overall (a run fails overall when it fails any criterion): failures
k of n, the point rate k/n, the one-sided Clopper-Pearson bounds at the confidence and,
when k = 0, the number of runs needed to claim the allowed rate.  The verdict has three states
(mc.analysis.stats.verdict): PASS when the overall upper bound is strictly below the allowed
failure rate, FAIL when the lower bound is above it, INCONCLUSIVE otherwise (with the number
of further clean runs that would make it a PASS).  Exit code 0 only for PASS.
"""

from __future__ import annotations

import logging
import math
import sys

import numpy as np

from mc.errors import InputError

from .check_result import (
    FAILING_NAMED,
    CheckResult,
    CriterionResult,
    Exposure,
    MarginRow,
    ToleranceResult,
    format_table,
    incomplete_banner,
)
from .criteria import value_text
from .dataset_reader import Campaign, open_campaign
from .fmt import pct
from .limit_state import limit_state
from .requirements import (
    Criterion,
    Requirements,
    campaign_context,
    fixed_limit_disagreements,
    for_campaign,
    load_requirements,
)
from .stats import (
    cp_lower,
    cp_upper,
    runs_needed,
    runs_needed_tolerance,
    tolerance_bound,
    verdict,
)

__all__ = [
    "CriterionResult",
    "ToleranceResult",
    "CheckResult",
    "MarginRow",
    "Exposure",
    "check",
    "evaluate",
    "format_table",
    "margin_frame",
    "margin_rows",
    "exposures",
    "WHOLE_RUN_OF",
    "PARAMETER_LIMITS",
    "MARGIN_PERCENTILES",
    "FAILING_NAMED",
    "incomplete_banner",
]

MARGIN_PERCENTILES = (0.1, 99.9)
"""Percentiles (%) of each criterion's value shown beside its worst value."""


WHOLE_RUN_OF = {
    "alpha_max_deg": ("alpha_max_all_deg", "before t_settle (deployment phase)"),
    "alpha_prev_dev_max_deg": ("alpha_prev_dev_max_all_deg", "before t_settle (deployment phase)"),
    "slack_events_after_deploy": ("slack_events_total", "before t_settle (stick-slip while paying out)"),
}
"""A criterion's column that covers only part of the run -> (the same quantity over the whole run, the phase
left uncovered).  Any criterion on such a column gets its limit applied to the whole-run column as an
exposure: runs that exceed the limit where no requirement applies are counted, not failed."""

PARAMETER_LIMITS = {
    "reel_force_limit_N": (
        "peak reel force max(push, brake)",
        tuple(f"reel_{w}_max_{k}_N" for w in ("push", "brake") for k in (1, 2, 3)),
        "N",
    ),
    "reel_power_limit_W": ("peak reel power", tuple(f"reel_power_max_{k}_W" for k in (1, 2, 3)), "W"),
}
"""Mechanism ratings a requirements file may give in [parameters] (name -> (what, columns, unit)): an
exposure, not a pass/fail criterion, unless a [[check]] bounds those columns (then it is a criterion and
is not repeated here)."""


def _result(name, label, reason, fail_mask, run_ids, confidence, max_rate) -> CriterionResult:
    n = int(fail_mask.size)
    k = int(fail_mask.sum())
    return CriterionResult(
        name=name,
        label=label,
        reason=reason,
        k=k,
        n=n,
        rate=(k / n if n else math.nan),
        upper=cp_upper(k, n, confidence),
        runs_needed=runs_needed(max_rate, confidence) if k == 0 else None,
        failed_run_ids=tuple(int(r) for r in run_ids[fail_mask]),
        lower=cp_lower(k, n, confidence),
        verdict=verdict(k, n, max_rate, confidence),
    )


DEFAULT_LEVEL = (0.01, 0.95)
"""(allowed failure rate, confidence) of a verdict when neither the caller nor the requirements'
[acceptance] give one."""


def verdict_level(reqs: Requirements, max_failure_rate=None, confidence=None, success=None) -> tuple[float, float]:
    """The (allowed failure rate, confidence) a verdict uses.

    The caller's (success or max_failure_rate, and confidence), else the requirements' [acceptance], else
    :data:`DEFAULT_LEVEL`.

    Parameters
    ----------
    reqs : Requirements
        The requirements (their [acceptance]).
    max_failure_rate : float, optional
        The caller's allowed failure rate.
    confidence : float, optional
        The caller's confidence.
    success : float, optional
        The caller's level as a success probability.

    Returns
    -------
    tuple of (float, float)
        (allowed failure rate, confidence).

    Raises
    ------
    mc.errors.InputError
        Success and rate that disagree, or a value outside (0, 1).
    """
    from .stats import acceptance_level

    base = reqs.acceptance or DEFAULT_LEVEL
    return acceptance_level(success, max_failure_rate, confidence, where="verdict level", default=base)


def evaluate(
    campaign: Campaign,
    reqs: Requirements,
    max_failure_rate: float | None = None,
    confidence: float | None = None,
    *,
    success: float | None = None,
    allow_incomplete: bool = False,
) -> CheckResult:
    """The verdict of a loaded campaign against its requirements (what :func:`check` prints).

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    reqs : Requirements
        The criteria; ``case.X`` / ``nominal.X`` limits are resolved against this campaign.
    max_failure_rate : float, optional
        Allowed failure rate (0..1); default the requirements' [acceptance], else :data:`DEFAULT_LEVEL`.
    confidence : float, optional
        Confidence of the bounds (0..1); the same defaults.
    success : float, optional
        The level as a success probability (1 - max_failure_rate; both given must agree).
    allow_incomplete : bool
        Judge an incomplete campaign on the runs done (without it such a verdict is never PASS).

    Returns
    -------
    CheckResult
        Per criterion and overall: k of n, the Clopper-Pearson bounds and verdicts; the margins per run and
        their table, the limit state, the tolerance bounds, the exceeded limits outside the criteria.

    Raises
    ------
    mc.errors.InputError
        A level outside (0, 1) or success and rate that disagree, or a criterion on a column the campaign
        lacks (one line).
    """
    if max_failure_rate is not None and not 0 < max_failure_rate < 1:
        raise InputError(f"--max-failure-rate: must be in (0, 1), got {max_failure_rate}")
    if confidence is not None and not 0 < confidence < 1:
        raise InputError(f"--confidence: must be in (0, 1), got {confidence}")
    max_failure_rate, confidence = verdict_level(reqs, max_failure_rate, confidence, success)
    reqs = for_campaign(reqs, campaign)  # case.X / nominal.X limits: this campaign's own
    df = campaign.summary
    run_ids = df["run_id"].to_numpy()
    any_fail = np.zeros(len(df), bool)
    results = []
    for c in reqs.criteria:
        fail = ~c.passes(df)
        any_fail |= fail
        results.append(_result(c.name, c.label, c.reason, fail, run_ids, confidence, max_failure_rate))
    overall = _result(
        "overall",
        "all criteria",
        "a run passes only if it meets every criterion",
        any_fail,
        run_ids,
        confidence,
        max_failure_rate,
    )
    tols = []
    for t in reqs.tolerances:
        if t.column not in df:
            raise InputError(f"{reqs.path}: tolerance.{t.column}: column not in the campaign summary")
        vals = np.asarray(df[t.column], dtype=float).copy()
        vals[~campaign.ok] = np.nan  # failed runs count as worst
        b, r, n = tolerance_bound(vals, t.coverage, t.confidence, t.side)
        tols.append(
            ToleranceResult(
                column=t.column,
                side=t.side,
                coverage=t.coverage,
                confidence=t.confidence,
                n=n,
                bound=b,
                order=r,
                runs_needed=runs_needed_tolerance(t.coverage, t.confidence),
                unit=_unit_of(t.column),
            )
        )
    ls = limit_state(df, reqs)
    from .tolerance import load_classification

    cls = load_classification(campaign.path, overall.failed_run_ids, reqs) if overall.k else None
    from .fidelity import load_fidelity

    fid = load_fidelity(campaign, any_fail, reqs, confidence)
    mdf = ls.margins
    mtab = margin_rows(mdf, df, reqs, results)
    return CheckResult(
        campaign=str(campaign.path),
        requirements=reqs.path,
        n=len(df),
        max_failure_rate=max_failure_rate,
        confidence=confidence,
        criteria=results,
        overall=overall,
        tolerances=tols,
        manifest=campaign.manifest,
        incomplete=campaign.incomplete,
        allow_incomplete=allow_incomplete,
        sequential=campaign.sequential,
        margins=mdf,
        margin_table=mtab,
        exposures=exposures(campaign, reqs),
        design=str(campaign.manifest.get("design", "")),
        seed=campaign.manifest.get("seed"),
        limit_state=ls,
        classification=cls,
        fidelity=fid,
    )


def margin_frame(df, reqs: Requirements):
    """Each criterion's signed normalised margin per run.

    Parameters
    ----------
    df : pandas.DataFrame
        A campaign's summary.
    reqs : Requirements
        The criteria.

    Returns
    -------
    pandas.DataFrame
        ``run_id`` and one column per criterion (NaN: no margin, e.g. a failed run).
    """
    import pandas as pd

    cols = {"run_id": df["run_id"].to_numpy()}
    for c in reqs.criteria:
        cols[c.name] = c.margin(df)
    return pd.DataFrame(cols)


def margin_rows(mdf, df, reqs: Requirements, results: list[CriterionResult]) -> list[MarginRow]:
    """The margins table: one row per criterion with its worst run, worst value and percentiles.

    Parameters
    ----------
    mdf : pandas.DataFrame
        :func:`margin_frame` of the campaign.
    df : pandas.DataFrame
        The campaign's summary.
    reqs : Requirements
        The criteria.
    results : list of CriterionResult
        Their results, in the same order.

    Returns
    -------
    list of MarginRow
        One row per criterion; a pass/fail flag's worst run is the first failing one (or, for a limit
        without a scale, the one furthest beyond it).
    """
    rows = []
    run_ids = df["run_id"].to_numpy()
    for c, r in zip(reqs.criteria, results):
        m, x = c.governing(df)
        have = np.isfinite(m)
        if have.any():
            i = int(np.argmin(np.where(have, m, np.inf)))
            same = np.ones(len(x), bool)
            if c.terms:  # the percentiles of the worst run's term only: the terms have different units
                t = c.governing_term(df)
                same = t == t[i]
            xv = x[have & np.isfinite(x) & same]
            p_lo, p_hi = np.percentile(xv, MARGIN_PERCENTILES) if xv.size else (math.nan, math.nan)
            worst = (float(m[i]), int(run_ids[i]), float(x[i]))
        else:
            p_lo = p_hi = math.nan
            worst = (math.nan, None, math.nan)
        if not c.graded_on(df) and r.failed_run_ids:  # a flag: its worst run is the first that fails it, or for a
            i = int(np.searchsorted(run_ids, r.failed_run_ids[0]))  # limit without scale (<= 0) the furthest
            if c.op in ("<=", "<", ">=", ">") and x.size == run_ids.size:  # beyond it (427 N of push, not 0.001)
                bad = np.isin(run_ids, r.failed_run_ids) & np.isfinite(x)
                if bad.any():
                    xs = np.where(bad, x, -np.inf if c.op in ("<=", "<") else np.inf)
                    i = int(np.argmax(xs) if c.op in ("<=", "<") else np.argmin(xs))
            worst = (
                -1.0,
                int(run_ids[i]) if i < run_ids.size else int(r.failed_run_ids[0]),
                float(x[i]) if i < x.size else math.nan,
            )
        shown = c  # a pass/fail test with [[check.margin]] terms: the limit and unit of the term that governs
        if c.terms and c.graded_on(df) and worst[1] is not None:
            shown = c.terms[int(c.governing_term(df)[int(np.searchsorted(run_ids, worst[1]))])]
        rows.append(
            MarginRow(
                name=c.name,
                label=c.label,
                unit=_unit(shown),
                limit=shown.limit_text() if shown is not c else c.limit_text(),
                measure=shown.label if shown is not c else "",
                graded=c.graded_on(df),
                worst_margin=worst[0],
                worst_run=worst[1],
                worst_value=worst[2],
                p_lo=float(p_lo),
                p_hi=float(p_hi),
                n_value=int(have.sum()),
                n_no_value=int((~have).sum()),
                k=r.k,
            )
        )
    return rows


def _unit_of(column: str) -> str:
    from mc.outputs import unit_of

    return unit_of(column, "")


def _unit(c: Criterion) -> str:
    if c.unit:
        return c.unit
    from mc.outputs import unit_of

    u = unit_of(c.columns[0], "")
    return "" if c.reduce == "spread" else ("" if u == "-" else u)


def exposures(campaign: Campaign, reqs: Requirements) -> list[Exposure]:
    """Every limit the completed runs exceed that is not a pass/fail criterion (generic over the criteria).

    A criterion's limit applied to its quantity over the whole run (:data:`WHOLE_RUN_OF`), and the
    mechanism ratings of [parameters] (:data:`PARAMETER_LIMITS`) that no criterion bounds.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    reqs : Requirements
        Its criteria and [parameters].

    Returns
    -------
    list of Exposure
        One per exceeded limit: the runs, the worst value, its unit and a sentence.
    """
    df = campaign.summary
    ok = campaign.ok
    sub = df[ok]
    ids = sub["run_id"].to_numpy()
    out: list[Exposure] = []
    covered = {col for c in reqs.criteria for col in c.columns}
    for c in reqs.criteria:
        if not c.graded and c.op != "==":
            continue
        for col in c.columns:
            if col not in WHOLE_RUN_OF:
                continue
            whole, phase = WHOLE_RUN_OF[col]
            if whole not in sub or whole in covered:
                continue
            proxy = Criterion(
                name=c.name, columns=(whole,), op=c.op, value=c.value, reason=c.reason, tol=c.tol, unit=c.unit
            )
            x = proxy.values(sub)[:, 0]
            bad = ~proxy.passes(sub) & np.isfinite(x)
            after = ~c.passes(sub)
            if bad.any():
                worst = float(np.nanmax(x[bad]) if c.op in ("<=", "<", "==") else np.nanmin(x[bad]))
                out.append(
                    Exposure(
                        name=f"{c.name}:{whole}",
                        kind="phase",
                        count=int(bad.sum()),
                        n=int(ok.sum()),
                        run_ids=tuple(int(i) for i in ids[bad]),
                        worst=worst,
                        unit=_unit(c),
                        text=(
                            f"{whole} {_BREACH.get(c.op, 'outside')} {value_text(c.value)}{(' ' + c.unit) if c.unit else ''} {phase}, "
                            f"where no requirement applies ({c.name} bounds {col} after t_settle only; "
                            f"{int((bad & ~after).sum())} of these runs pass {c.name})"
                        ),
                    )
                )
    par = getattr(reqs, "parameters", {}) or {}
    for key, (what, cols, unit) in PARAMETER_LIMITS.items():
        if key not in par or not all(col in sub for col in cols) or covered.intersection(cols):
            continue
        x = sub[list(cols)].to_numpy(float).max(axis=1)
        bad = x > float(par[key])
        out.append(
            Exposure(
                name=key,
                kind="rating",
                count=int(bad.sum()),
                n=int(ok.sum()),
                run_ids=tuple(int(i) for i in ids[bad]),
                worst=float(np.nanmax(x)) if x.size else math.nan,
                unit=unit,
                text=f"{what} above the rating {key} = {par[key]:g} {unit} "
                f"(a [parameters] rating, not a pass/fail criterion)",
            )
        )
    return out


_BREACH = {"<=": ">", "<": ">=", ">=": "<", ">": "<=", "==": "!=", "!=": "=="}


def check(
    campaign_dir,
    requirements_path=None,
    max_failure_rate: float | None = None,
    confidence: float | None = None,
    *,
    success: float | None = None,
    print_table: bool = True,
    file=None,
    allow_incomplete: bool = False,
) -> CheckResult:
    """Evaluate a campaign directory against a requirements TOML and print the verdict table.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder (``runs/NAME``).
    requirements_path : str or Path, optional
        Requirements TOML (default ``pipelines/requirements.toml``).
    max_failure_rate : float, optional
        Allowed failure rate (0..1): PASS when the Clopper-Pearson upper bound is below it.  Default: the
        requirements' [acceptance] (pipelines/requirements.toml: 1 - 0.9973), else 0.01.
    confidence : float, optional
        Confidence of the bounds (0..1); default the requirements' [acceptance], else 0.95.
    success : float, optional
        The level as a success probability (1 - max_failure_rate; both given must agree).
    print_table : bool
        Print the verdict table (and a sequential verdict recorded by ``mc run --until-decided``).
    file : file-like, optional
        Where the table goes (default stdout).
    allow_incomplete : bool
        Judge an incomplete campaign on the runs done (without it such a verdict is never PASS).

    Returns
    -------
    CheckResult
        The verdict per criterion and overall, the margins per run; ``exit_code`` is 0 when the overall
        upper bound < ``max_failure_rate``, else 1.

    Raises
    ------
    mc.errors.InputError
        Bad input (missing campaign, bad TOML, unknown column), one line.
    """
    reqs = load_requirements(requirements_path)
    camp = open_campaign(campaign_dir)
    for line in fixed_limit_disagreements(reqs, campaign_context(camp)):
        logging.getLogger(__name__).warning(line)  # a file written for another mission
    res = evaluate(camp, reqs, max_failure_rate, confidence, success=success, allow_incomplete=allow_incomplete)
    if print_table:
        print(format_table(res), file=file or sys.stdout)
        seq = camp.sequential
        if seq.get("verdict"):
            print(
                f"sequential: mc run --until-decided stopped at {seq.get('n')} runs ({seq.get('k')} failing) with "
                f"the anytime-valid verdict {seq.get('verdict')} (allowed {_seq_num(seq.get('allowed'), True)}, "
                f"confidence {_seq_num(seq.get('confidence'), False)}; {camp.path / 'sequential.json'})",
                file=file or sys.stdout,
            )
    return res


def _seq_num(x, percent: bool) -> str:
    """A rate or confidence of sequential.json for the table: 0.0027000000000000357 -> 0.27 % (a percent) or
    0.9 (a fraction); as written when it is not a number."""
    if not isinstance(x, (int, float)):
        return str(x)
    return pct(x) if percent else f"{x:.6g}"
