"""Verdict of a campaign against its requirements (``mc check``).

For each criterion and overall (a run fails overall when it fails any criterion): failures
k of n, the point rate k/n, the one-sided Clopper-Pearson bounds at the confidence and,
when k = 0, the number of runs needed to claim the allowed rate.  The verdict has three states
(mc.analysis.stats.verdict): PASS when the overall upper bound is strictly below the allowed
failure rate, FAIL when the lower bound is above it, INCONCLUSIVE otherwise (with the number
of further clean runs that would make it a PASS).  Exit code 0 only for PASS.
"""

from __future__ import annotations

import json
import logging
import math
import sys
from dataclasses import asdict, dataclass, field

import numpy as np

from mc.errors import EXIT_NOT_PASS, EXIT_OK, InputError

from .dataset_reader import Campaign, load_campaign
from .limit_state import FAILURE_EVENT, LimitState, limit_state
from .requirements import (
    MARGIN_NORMALISATION,
    Criterion,
    Requirements,
    campaign_context,
    fixed_limit_disagreements,
    for_campaign,
    load_requirements,
)
from .stats import (
    FAIL,
    INCONCLUSIVE,
    PASS,
    clean_runs_to_pass,
    cp_lower,
    cp_upper,
    failures_to_fail,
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
]

MARGIN_PERCENTILES = (0.1, 99.9)
"""Percentiles (%) of each criterion's value shown beside its worst value."""

FAILING_NAMED = 3
"""Failing requirements named in the verdict line and on the report's first screen (most failing runs
first); the rest are counted."""


@dataclass(frozen=True)
class MarginRow:
    """One criterion's margins over the completed runs (see requirements.MARGIN_NORMALISATION)."""

    name: str
    label: str
    unit: str
    limit: str  # the allowed region in words
    graded: bool  # False for ==/!= criteria (margin +-1)
    worst_margin: float  # smallest margin over the runs with a value (nan when none)
    worst_run: int | None
    worst_value: float  # the value that gives it
    p_lo: float  # MARGIN_PERCENTILES of the governing value
    p_hi: float
    n_value: int  # runs with a margin
    n_no_value: int  # runs without (status != 0 or NaN): they fail the criterion
    k: int  # runs failing the criterion
    measure: str = ""  # a pass/fail test's margin term giving the worst margin ('' when the test is graded)

    @property
    def margin_pct(self) -> float:
        return 100.0 * self.worst_margin


@dataclass(frozen=True)
class Exposure:
    """A limit the runs exceed that is not a pass/fail criterion (a mechanism rating in [parameters], or a
    criterion's limit in a phase the criterion does not cover)."""

    name: str
    text: str  # one line: what, the limit, where
    count: int  # runs exceeding it
    n: int  # runs looked at (completed)
    run_ids: tuple[int, ...] = ()
    kind: str = "phase"  # "phase" | "rating"
    worst: float = math.nan  # worst value among the runs
    unit: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["run_ids"] = list(self.run_ids[:100])
        return d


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


@dataclass(frozen=True)
class CriterionResult:
    name: str
    label: str
    reason: str
    k: int
    n: int
    rate: float
    upper: float
    runs_needed: int | None  # only when k == 0
    failed_run_ids: tuple[int, ...] = ()
    lower: float = 0.0  # one-sided Clopper-Pearson lower bound
    verdict: str = INCONCLUSIVE

    @property
    def passed(self) -> bool:  # per-criterion, informational
        return self.k == 0


@dataclass(frozen=True)
class ToleranceResult:
    column: str
    side: str
    coverage: float
    confidence: float
    n: int
    bound: float | None
    order: int | None  # r: the r-th smallest (lower) / largest (upper)
    runs_needed: int
    unit: str = ""

    @property
    def text(self) -> str:
        word = "above" if self.side == "lower" else "below"
        u = f" {self.unit}" if self.unit and self.unit != "-" else ""
        if self.bound is None:
            return (
                f"{self.side} {self.coverage:.0%}/{self.confidence:.0%} tolerance bound on {self.column}: "
                f"undetermined, needs >= {self.runs_needed} runs, have {self.n}"
            )
        which = "smallest" if self.side == "lower" else "largest"
        if not math.isfinite(self.bound):
            return (
                f"{self.side} {self.coverage:.0%}/{self.confidence:.0%} tolerance bound on {self.column}: "
                f"no finite bound (order statistic r={self.order} of n={self.n} is a failed run, counted "
                f"as the worst value)"
            )
        return (
            f"{self.coverage:.0%} of deployments end with {self.column} {word} {self.bound:.6g}{u} "
            f"at {self.confidence:.0%} confidence (order statistic r={self.order} {which} of n={self.n})"
        )


@dataclass
class CheckResult:
    campaign: str
    requirements: str
    n: int
    max_failure_rate: float
    confidence: float
    criteria: list[CriterionResult]
    overall: CriterionResult
    tolerances: list[ToleranceResult] = field(default_factory=list)
    manifest: dict = field(default_factory=dict)
    incomplete: str = ""  # one line when the campaign holds fewer runs than planned
    allow_incomplete: bool = False  # judge the runs done as if they were the campaign (asked explicitly)
    sequential: dict = field(default_factory=dict)  # OUT/sequential.json of mc run --until-decided, if any
    margins: object = None  # pandas DataFrame: run_id + one signed normalised margin column per criterion
    margin_table: list = field(default_factory=list)  # [MarginRow] per criterion
    exposures: list = field(default_factory=list)  # [Exposure]: exceeded limits that are not criteria
    design: str = ""
    seed: object = None
    limit_state: LimitState | None = None  # g per run: the smallest margin (mc.analysis.limit_state)
    classification: object = None  # mc.analysis.tolerance.Classification from mc classify's re-flights, if any

    @property
    def binding(self):
        """The MarginRow of the graded criterion (a distance to a limit, not a ==/!= flag) with the smallest
        worst margin; a flag only when no criterion is graded (None when no run has a margin)."""
        rows = [r for r in self.margin_table if r.worst_run is not None and r.graded]
        rows = rows or [r for r in self.margin_table if r.worst_run is not None]
        if not rows:
            return None
        return min(rows, key=lambda r: (r.worst_margin, r.name))

    @property
    def min_margin(self):
        """Per run: (smallest margin over all criteria, the criterion giving it) as two numpy arrays;
        NaN / '' for a run without any margin (a failed run)."""
        df = self.margins
        names = [r.name for r in self.margin_table]
        if df is None or not names:
            return np.zeros(0), np.zeros(0, object)
        M = df[names].to_numpy(float)
        filled = np.where(np.isnan(M), np.inf, M)
        j = np.argmin(filled, axis=1)
        m = filled[np.arange(len(M)), j]
        none = np.isinf(m)
        return np.where(none, np.nan, m), np.where(none, "", np.asarray(names, object)[j])

    @property
    def statistical_verdict(self) -> str:
        """PASS, FAIL or INCONCLUSIVE on the overall failure rate of the runs present."""
        return verdict(self.overall.k, self.overall.n, self.max_failure_rate, self.confidence)

    @property
    def verdict(self) -> str:
        """The statistical verdict, except that an incomplete campaign is never a PASS (INCONCLUSIVE)
        unless ``allow_incomplete``: runs that were never made must not pass by being left out."""
        v = self.statistical_verdict
        if v == PASS and self.incomplete and not self.allow_incomplete:
            return INCONCLUSIVE
        if self.sequential.get("verdict") and v == PASS and self.sequential_verdict != PASS:
            # a campaign that looked after every chunk is judged by its anytime-valid test: a fixed-N bound
            # on its final runs after undecided looks would inflate the false-PASS rate
            return INCONCLUSIVE
        return v

    @property
    def sequential_verdict(self) -> str:
        """The anytime-valid verdict recorded by ``mc run --until-decided`` at this allowed rate and
        confidence ('' when the campaign was not run so; INCONCLUSIVE when it was stopped at another rate)."""
        seq = self.sequential
        if not seq.get("verdict"):
            return ""
        same = (
            abs(float(seq.get("allowed", -1)) - self.max_failure_rate) < 1e-12
            and abs(float(seq.get("confidence", -1)) - self.confidence) < 1e-12
        )
        return str(seq["verdict"]) if same else INCONCLUSIVE

    @property
    def passed(self) -> bool:
        return self.verdict == PASS

    @property
    def runs_to_pass(self) -> int:
        """Further runs, all clean, that would make the verdict a PASS (0 when it is one)."""
        return clean_runs_to_pass(self.overall.k, self.overall.n, self.max_failure_rate, self.confidence)

    @property
    def failures_to_fail(self) -> int:
        """Further runs, all failing, that would make the verdict a FAIL (0 when it is one)."""
        return failures_to_fail(self.overall.k, self.overall.n, self.max_failure_rate, self.confidence)

    @property
    def exit_code(self) -> int:
        """0 for PASS; 1 for FAIL and for INCONCLUSIVE (a gate must not pass on missing evidence)."""
        return EXIT_OK if self.passed else EXIT_NOT_PASS

    @property
    def failing_criteria(self) -> list[CriterionResult]:
        """The requirements that at least one run fails, most failing runs first (then in file order)."""
        return sorted((c for c in self.criteria if c.k), key=lambda c: -c.k)

    def failing_text(self) -> str:
        """'k failing requirements: a (3 runs), b (1 run) and 2 more' (the FAILING_NAMED first); a failed
        integration fails every requirement (see the table)."""
        f = self.failing_criteria
        head = f"{len(f)} failing requirement{'' if len(f) == 1 else 's'}"
        if not f:
            return head
        shown = ", ".join(f"{c.name} ({c.k} run{'' if c.k == 1 else 's'})" for c in f[:FAILING_NAMED])
        more = f" and {len(f) - FAILING_NAMED} more" if len(f) > FAILING_NAMED else ""
        return f"{head}: {shown}{more}"

    def verdict_line(self) -> str:
        """One line: the verdict, the bounds against the allowed rate, what would decide it and how many
        requirements fail (named, the FAILING_NAMED with most failing runs)."""
        return f"{self._verdict_head()}; {self.failing_text()}"

    def _verdict_head(self) -> str:
        cl = f"{self.confidence:.0%}"
        o = self.overall
        head = (
            f"verdict: {self.verdict}: overall failure rate {o.k}/{o.n}, {cl} bounds "
            f"[{_pct(o.lower)}, {_pct(o.upper)}] vs allowed {_pct(self.max_failure_rate)}"
        )
        if self.incomplete:
            head += (
                " (judged on the runs done: --allow-incomplete)"
                if self.allow_incomplete
                else " (campaign incomplete: never a PASS; finish it, or pass --allow-incomplete)"
            )
        if self.classification is not None and o.k:
            c = self.classification
            head += f"; failing: {c.n_robust} robust, {c.n_boundary} boundary (decided by the tolerance)"
            if c.unclassified:
                head += f", {len(c.unclassified)} not re-flown"
        if self.verdict == PASS:
            return head + " (upper bound < allowed)"
        if self.verdict == FAIL:
            return head + " (lower bound > allowed)"
        if self.statistical_verdict == PASS:
            return head + " (upper bound < allowed on the runs done)"
        return (
            head + f": neither bound decides; {self.runs_to_pass} further clean runs would PASS, "
            f"{self.failures_to_fail} further failures would FAIL"
        )

    def to_dict(self) -> dict:
        def crit(c: CriterionResult):
            d = asdict(c)
            d["failed_run_ids"] = list(c.failed_run_ids[:100])
            return d

        return dict(
            campaign=self.campaign,
            requirements=self.requirements,
            n=self.n,
            max_failure_rate=self.max_failure_rate,
            confidence=self.confidence,
            verdict=self.verdict,
            verdict_line=self.verdict_line(),
            n_failing_requirements=len(self.failing_criteria),
            failing_requirements=[dict(name=c.name, k=c.k) for c in self.failing_criteria],
            passed=self.passed,
            exit_code=self.exit_code,
            incomplete=self.incomplete,
            allow_incomplete=self.allow_incomplete,
            runs_to_pass=self.runs_to_pass,
            failures_to_fail=self.failures_to_fail,
            overall=crit(self.overall),
            criteria=[crit(c) for c in self.criteria],
            tolerances=[dict(asdict(t), text=t.text) for t in self.tolerances],
            margin_normalisation=MARGIN_NORMALISATION,
            binding=(
                dict(asdict(self.binding), margin_pct=self.binding.margin_pct) if self.binding is not None else None
            ),
            margin_summary=[dict(asdict(r), margin_pct=r.margin_pct) for r in self.margin_table],
            margins=_margins_dict(self.margins),
            limit_state=_limit_state_dict(self.limit_state),
            tolerance_classification=(self.classification.to_dict() if self.classification is not None else None),
            exposures=[e.to_dict() for e in self.exposures],
        )

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=_json_default)

    def table(self) -> str:
        return format_table(self)


def _margins_dict(df) -> dict:
    """Column-wise margins for JSON: run_id and one list per criterion (null: no margin, a failed run)."""
    if df is None:
        return {}
    out = {"run_id": [int(r) for r in df["run_id"]]}
    for c in df.columns:
        if c != "run_id":
            out[c] = [None if not math.isfinite(v) else float(v) for v in df[c].to_numpy(float)]
    return out


def _limit_state_dict(ls: LimitState | None) -> dict:
    """g per run for JSON (run_id, g, governing criterion), the failure event and the smallest g."""
    if ls is None or not len(ls.g):
        return {}
    i = int(np.argmin(ls.g))
    ok = ~ls.failed
    j = int(np.argmin(np.where(ok, ls.g, np.inf))) if ok.any() else None
    return dict(
        event=FAILURE_EVENT,
        definition="g = the smallest margin over the criteria (margin_normalisation); a criterion without a "
        "margin for a run counts -1",
        n_failing=int((ls.g <= 0).sum()),
        n_disagree=ls.n_disagree,
        min_g=float(ls.g[i]),
        min_g_run=int(ls.run_id[i]),
        min_g_passing=(float(ls.g[j]) if j is not None else None),
        min_g_passing_run=(int(ls.run_id[j]) if j is not None else None),
        run_id=[int(r) for r in ls.run_id],
        g=[float(v) for v in ls.g],
        governing=[str(v) for v in ls.governing],
    )


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    raise TypeError(type(o))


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
    """The (allowed failure rate, confidence) a verdict uses: the caller's (success or max_failure_rate, and
    confidence), else the requirements' [acceptance], else :data:`DEFAULT_LEVEL`.  Success and rate that
    disagree are an InputError."""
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
    )


def margin_frame(df, reqs: Requirements):
    """DataFrame: run_id and each criterion's signed normalised margin per run (NaN: no margin)."""
    import pandas as pd

    cols = {"run_id": df["run_id"].to_numpy()}
    for c in reqs.criteria:
        cols[c.name] = c.margin(df)
    return pd.DataFrame(cols)


def margin_rows(mdf, df, reqs: Requirements, results: list[CriterionResult]) -> list[MarginRow]:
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
        if not c.graded and r.failed_run_ids:  # a flag: its worst run is the first that fails it, or for a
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
        if c.terms and worst[1] is not None:
            shown = c.terms[int(c.governing_term(df)[int(np.searchsorted(run_ids, worst[1]))])]
        rows.append(
            MarginRow(
                name=c.name,
                label=c.label,
                unit=_unit(shown),
                limit=shown.limit_text() if shown is not c else c.limit_text(),
                measure=shown.label if shown is not c else "",
                graded=c.graded,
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
    """Every limit the completed runs exceed that is not a pass/fail criterion (generic over the criteria):
    a criterion's limit applied to its quantity over the whole run (WHOLE_RUN_OF), and the mechanism
    ratings of [parameters] (PARAMETER_LIMITS) that no criterion bounds."""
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
                            f"{whole} {_BREACH.get(c.op, 'outside')} {_num(c.value)}{(' ' + c.unit) if c.unit else ''} {phase}, "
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


def _num(v) -> str:
    return str(v).lower() if isinstance(v, bool) else f"{v:g}"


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
    camp = load_campaign(campaign_dir)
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
    return _pct(x) if percent else f"{x:.6g}"


def _pct(x: float) -> str:
    if x != x:
        return "nan"
    return f"{100 * x:.3g} %"


def format_table(res: CheckResult) -> str:
    cl = f"{res.confidence:.0%}"
    head = (
        "criterion",
        "k",
        "n",
        "rate",
        f"lower {cl}",
        f"upper {cl}",
        "verdict",
        f"runs for {_pct(res.max_failure_rate)} @ k=0",
    )
    rows = []
    for c in res.criteria + [res.overall]:
        rows.append(
            (
                c.name,
                str(c.k),
                str(c.n),
                _pct(c.rate),
                _pct(c.lower),
                _pct(c.upper),
                c.verdict,
                str(c.runs_needed) if c.runs_needed is not None else "-",
            )
        )
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    line = lambda r: "  ".join(s.ljust(w[i]) if i == 0 else s.rjust(w[i]) for i, s in enumerate(r))
    out = [incomplete_banner(res)] if res.incomplete else []
    out += [
        f"campaign {res.campaign}  (n={res.n}, design={res.manifest.get('design', '?')}, "
        f"seed={res.manifest.get('seed', '?')})  requirements {res.requirements}",
        line(head),
        line(tuple("-" * x for x in w)),
    ]
    out += [line(r) for r in rows[:-1]]
    out.append(line(tuple("-" * x for x in w)))
    out.append(line(rows[-1]))
    if res.margin_table:
        out.append("margins (signed, % of each criterion's band; mc check --json: per run and how normalised):")
        for r in res.margin_table:
            if r.worst_run is None:
                out.append(f"  {r.name}: no run with a value")
                continue
            u = f" {r.unit}" if r.unit else ""
            what = f"{r.measure.split(' ')[0]} " if r.measure else ""
            out.append(
                f"  {r.name}: worst {what}{r.worst_value:.6g}{u} (run {r.worst_run}) vs {r.limit}{u}: "
                f"margin {r.margin_pct:+.1f} %" + ("" if r.graded else " (pass/fail only: no distance)")
            )
        b = res.binding
        if b is not None:
            out.append(f"binding criterion: {b.name} (run {b.worst_run}, margin {b.margin_pct:+.1f} %)")
    ls = res.limit_state
    if ls is not None and len(ls.g):
        ok = ~ls.failed
        tail = ""
        if ok.any():
            j = int(np.argmin(np.where(ok, ls.g, np.inf)))
            tail = f"; smallest among passing runs {ls.g[j]:+.4g} (run {ls.run_id[j]}, {ls.governing[j]})"
        out.append(
            f"limit state g = smallest margin: {int((ls.g <= 0).sum())} of {len(ls.g)} runs with {FAILURE_EVENT} "
            f"(= failing overall){tail}"
        )
    for e in res.exposures:
        if e.count:
            out.append(f"exceeded, not a criterion: {e.count} of {e.n} runs: {e.text}")
    for t in res.tolerances:
        out.append("tolerance: " + t.text)
    if res.classification is not None:
        out.append(res.classification.text())
    elif res.overall.k:
        out.append(f"tolerance: the {res.overall.k} failing runs are not classified (mc classify {res.campaign})")
    out.append(res.verdict_line())
    return "\n".join(out)


def incomplete_banner(res: CheckResult) -> str:
    """The line that heads ``mc check`` and ``mc report`` for an incomplete campaign."""
    how = (
        "verdict on the runs done, as asked (--allow-incomplete)"
        if res.allow_incomplete
        else "no PASS until it is complete (resume it: the same mc run command with --resume)"
    )
    return f"{res.incomplete}: {how}"
