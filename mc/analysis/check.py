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
import math
import sys
from dataclasses import asdict, dataclass, field

import numpy as np

from mc.errors import EXIT_NOT_PASS, EXIT_OK, InputError

from .dataset import Campaign, load_campaign
from .requirements import Requirements, load_requirements
from .stats import (FAIL, INCONCLUSIVE, PASS, clean_runs_to_pass, cp_lower, cp_upper, failures_to_fail,
                    runs_needed, runs_needed_tolerance, tolerance_bound, verdict)

__all__ = ["CriterionResult", "ToleranceResult", "CheckResult", "check", "evaluate", "format_table"]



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
    lower: float = 0.0        # one-sided Clopper-Pearson lower bound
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

    @property
    def text(self) -> str:
        word = "above" if self.side == "lower" else "below"
        if self.bound is None:
            return (f"{self.side} {self.coverage:.0%}/{self.confidence:.0%} tolerance bound on {self.column}: "
                    f"undetermined, needs >= {self.runs_needed} runs, have {self.n}")
        which = "smallest" if self.side == "lower" else "largest"
        if not math.isfinite(self.bound):
            return (f"{self.side} {self.coverage:.0%}/{self.confidence:.0%} tolerance bound on {self.column}: "
                    f"no finite bound (order statistic r={self.order} of n={self.n} is a failed run, counted "
                    f"as the worst value)")
        return (f"{self.coverage:.0%} of deployments end with {self.column} {word} {self.bound:.6g} "
                f"at {self.confidence:.0%} confidence (order statistic r={self.order} {which} of n={self.n})")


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
    incomplete: str = ""            # one line when the campaign holds fewer runs than planned
    allow_incomplete: bool = False  # judge the runs done as if they were the campaign (asked explicitly)
    sequential: dict = field(default_factory=dict)  # OUT/sequential.json of mc run --until-decided, if any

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
        same = (abs(float(seq.get("allowed", -1)) - self.max_failure_rate) < 1e-12
                and abs(float(seq.get("confidence", -1)) - self.confidence) < 1e-12)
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

    def verdict_line(self) -> str:
        """One line: the verdict, the bounds against the allowed rate and what would decide it."""
        cl = f"{self.confidence:.0%}"
        o = self.overall
        head = (f"verdict: {self.verdict}: overall failure rate {o.k}/{o.n}, {cl} bounds "
                f"[{_pct(o.lower)}, {_pct(o.upper)}] vs allowed {_pct(self.max_failure_rate)}")
        if self.incomplete:
            head += (" (judged on the runs done: --allow-incomplete)" if self.allow_incomplete else
                     " (campaign incomplete: never a PASS; finish it, or pass --allow-incomplete)")
        if self.verdict == PASS:
            return head + " (upper bound < allowed)"
        if self.verdict == FAIL:
            return head + " (lower bound > allowed)"
        if self.statistical_verdict == PASS:
            return head + " (upper bound < allowed on the runs done)"
        return (head + f": neither bound decides; {self.runs_to_pass} further clean runs would PASS, "
                f"{self.failures_to_fail} further failures would FAIL")

    def to_dict(self) -> dict:
        def crit(c: CriterionResult):
            d = asdict(c)
            d["failed_run_ids"] = list(c.failed_run_ids[:100])
            return d
        return dict(campaign=self.campaign, requirements=self.requirements, n=self.n,
                    max_failure_rate=self.max_failure_rate, confidence=self.confidence,
                    verdict=self.verdict, passed=self.passed, exit_code=self.exit_code,
                    incomplete=self.incomplete, allow_incomplete=self.allow_incomplete,
                    runs_to_pass=self.runs_to_pass, failures_to_fail=self.failures_to_fail,
                    overall=crit(self.overall), criteria=[crit(c) for c in self.criteria],
                    tolerances=[dict(asdict(t), text=t.text) for t in self.tolerances])

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=_json_default)

    def table(self) -> str:
        return format_table(self)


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
        name=name, label=label, reason=reason, k=k, n=n, rate=(k / n if n else math.nan),
        upper=cp_upper(k, n, confidence),
        runs_needed=runs_needed(max_rate, confidence) if k == 0 else None,
        failed_run_ids=tuple(int(r) for r in run_ids[fail_mask]),
        lower=cp_lower(k, n, confidence), verdict=verdict(k, n, max_rate, confidence))


def evaluate(campaign: Campaign, reqs: Requirements, max_failure_rate: float = 0.01,
             confidence: float = 0.95, *, allow_incomplete: bool = False) -> CheckResult:
    if not 0 < max_failure_rate < 1:
        raise InputError(f"--max-failure-rate: must be in (0, 1), got {max_failure_rate}")
    if not 0 < confidence < 1:
        raise InputError(f"--confidence: must be in (0, 1), got {confidence}")
    df = campaign.summary
    run_ids = df["run_id"].to_numpy()
    any_fail = np.zeros(len(df), bool)
    results = []
    for c in reqs.criteria:
        fail = ~c.passes(df)
        any_fail |= fail
        results.append(_result(c.name, c.label, c.reason, fail, run_ids, confidence, max_failure_rate))
    overall = _result("overall", "all criteria", "a run passes only if it meets every criterion",
                      any_fail, run_ids, confidence, max_failure_rate)
    tols = []
    for t in reqs.tolerances:
        if t.column not in df:
            raise InputError(f"{reqs.path}: tolerance.{t.column}: column not in the campaign summary")
        vals = np.asarray(df[t.column], dtype=float).copy()
        vals[~campaign.ok] = np.nan  # failed runs count as worst
        b, r, n = tolerance_bound(vals, t.coverage, t.confidence, t.side)
        tols.append(ToleranceResult(column=t.column, side=t.side, coverage=t.coverage,
                                    confidence=t.confidence, n=n, bound=b, order=r,
                                    runs_needed=runs_needed_tolerance(t.coverage, t.confidence)))
    return CheckResult(campaign=str(campaign.path), requirements=reqs.path, n=len(df),
                       max_failure_rate=max_failure_rate, confidence=confidence, criteria=results,
                       overall=overall, tolerances=tols, manifest=campaign.manifest,
                       incomplete=campaign.incomplete, allow_incomplete=allow_incomplete,
                       sequential=campaign.sequential)


def check(campaign_dir, requirements_path=None, max_failure_rate: float = 0.01, confidence: float = 0.95,
          *, print_table: bool = True, file=None, allow_incomplete: bool = False) -> CheckResult:
    """Evaluate a campaign directory against a requirements TOML and print the verdict table.

    Raises :class:`mc.errors.InputError` for bad input (missing campaign, bad TOML, unknown column).
    ``result.exit_code`` is 0 when the overall upper bound < ``max_failure_rate``, else 1.
    """
    reqs = load_requirements(requirements_path)
    camp = load_campaign(campaign_dir)
    res = evaluate(camp, reqs, max_failure_rate, confidence, allow_incomplete=allow_incomplete)
    if print_table:
        print(format_table(res), file=file or sys.stdout)
        seq = camp.sequential
        if seq.get("verdict"):
            print(f"sequential: mc run --until-decided stopped at {seq.get('n')} runs ({seq.get('k')} failing) with "
                  f"the anytime-valid verdict {seq.get('verdict')} (allowed {seq.get('allowed')}, confidence "
                  f"{seq.get('confidence')}; {camp.path / 'sequential.json'})", file=file or sys.stdout)
    return res


def _pct(x: float) -> str:
    if x != x:
        return "nan"
    return f"{100 * x:.3g} %"


def format_table(res: CheckResult) -> str:
    cl = f"{res.confidence:.0%}"
    head = ("criterion", "k", "n", "rate", f"lower {cl}", f"upper {cl}", "verdict",
            f"runs for {_pct(res.max_failure_rate)} @ k=0")
    rows = []
    for c in res.criteria + [res.overall]:
        rows.append((c.name, str(c.k), str(c.n), _pct(c.rate), _pct(c.lower), _pct(c.upper), c.verdict,
                     str(c.runs_needed) if c.runs_needed is not None else "-"))
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    line = lambda r: "  ".join(s.ljust(w[i]) if i == 0 else s.rjust(w[i]) for i, s in enumerate(r))
    out = [incomplete_banner(res)] if res.incomplete else []
    out += [f"campaign {res.campaign}  (n={res.n}, design={res.manifest.get('design', '?')}, "
           f"seed={res.manifest.get('seed', '?')})  requirements {res.requirements}",
           line(head), line(tuple("-" * x for x in w))]
    out += [line(r) for r in rows[:-1]]
    out.append(line(tuple("-" * x for x in w)))
    out.append(line(rows[-1]))
    for t in res.tolerances:
        out.append("tolerance: " + t.text)
    out.append(res.verdict_line())
    return "\n".join(out)


def incomplete_banner(res: CheckResult) -> str:
    """The line that heads ``mc check`` and ``mc report`` for an incomplete campaign."""
    how = ("verdict on the runs done, as asked (--allow-incomplete)" if res.allow_incomplete
           else "no PASS until it is complete (resume it: the same mc run command with --resume)")
    return f"{res.incomplete}: {how}"
