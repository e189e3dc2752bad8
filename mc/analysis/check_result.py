"""The verdict's result: per criterion and overall (:class:`CheckResult`), the margins table's rows, the
limits exceeded outside the criteria, their JSON (``mc check --json``) and their text (``mc check``).

Computed by :func:`mc.analysis.check.evaluate`.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from mc.jsonio import json_default
from mc.errors import EXIT_NOT_PASS, EXIT_OK

from .fmt import pct
from .limit_state import FAILURE_EVENT, LimitState
from .requirements import (
    MARGIN_NORMALISATION,
)
from .stats import (
    FAIL,
    INCONCLUSIVE,
    PASS,
    clean_runs_to_pass,
    failures_to_fail,
    verdict,
)


__all__ = [
    "CheckResult",
    "CriterionResult",
    "ToleranceResult",
    "MarginRow",
    "Exposure",
    "format_table",
    "incomplete_banner",
    "FAILING_NAMED",
]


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
    fidelity: object = None  # mc.analysis.fidelity.FidelityResult from mc fidelity's re-flights, if any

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
            f"[{pct(o.lower)}, {pct(o.upper)}] vs allowed {pct(self.max_failure_rate)}"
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
            fidelity=(self.fidelity.to_dict() if self.fidelity is not None else None),
            exposures=[e.to_dict() for e in self.exposures],
        )

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=json_default)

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


def format_table(res: CheckResult) -> str:
    """The verdict as ``mc check`` prints it: the table per criterion and overall, the margins, the
    binding criterion and the limits exceeded outside the criteria.

    Parameters
    ----------
    res : CheckResult
        The verdict.

    Returns
    -------
    str
        The text.
    """
    cl = f"{res.confidence:.0%}"
    head = (
        "criterion",
        "k",
        "n",
        "rate",
        f"lower {cl}",
        f"upper {cl}",
        "verdict",
        f"runs for {pct(res.max_failure_rate)} @ k=0",
    )
    rows = []
    for c in res.criteria + [res.overall]:
        rows.append(
            (
                c.name,
                str(c.k),
                str(c.n),
                pct(c.rate),
                pct(c.lower),
                pct(c.upper),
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
    if res.fidelity is not None:
        out.append(res.fidelity.text())
    out.append(res.verdict_line())
    return "\n".join(out)


def incomplete_banner(res: CheckResult) -> str:
    """The line that heads ``mc check`` and ``mc report`` for an incomplete campaign.

    Parameters
    ----------
    res : CheckResult
        The verdict of an incomplete campaign (``res.incomplete`` set).

    Returns
    -------
    str
        The line.
    """
    how = (
        "verdict on the runs done, as asked (--allow-incomplete)"
        if res.allow_incomplete
        else "no PASS until it is complete (resume it: the same mc run command with --resume)"
    )
    return f"{res.incomplete}: {how}"
