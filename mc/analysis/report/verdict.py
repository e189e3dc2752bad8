"""The report's answer: the first screen (verdict badge, margins table, binding criterion, exceeded
limits outside the criteria), the incomplete-campaign banner and the verdict details."""

from __future__ import annotations

from html import escape as esc

from ..check import FAILING_NAMED, CheckResult, incomplete_banner
from ..fmt import fmt_5g, pct, pct_margin


def first_screen_html(res: CheckResult, rerun: dict) -> str:
    """The answer: the verdict badge, the margins table (a row per criterion), the binding criterion with
    its rerun command, and beside them every exceeded limit that is not a pass/fail criterion."""
    v, o = res.verdict, res.overall
    cl = f"{res.confidence:.0%}"
    why = {
        "PASS": f"upper {cl} bound {pct(o.upper)} &lt; allowed {pct(res.max_failure_rate)}",
        "FAIL": f"lower {cl} bound {pct(o.lower)} &gt; allowed {pct(res.max_failure_rate)}",
    }.get(
        v,
        f"{cl} bounds [{pct(o.lower)}, {pct(o.upper)}] contain the allowed {pct(res.max_failure_rate)}: "
        f"{res.runs_to_pass} further clean runs would PASS",
    )
    b = res.binding
    rows = []
    for r, c in zip(res.margin_table, res.criteria):
        cls = "fail" if r.k else ""
        if b is not None and r.name == b.name:
            cls += " binding"
        unit = esc(r.unit)
        if r.graded:
            marg = f"<td class=num>{pct_margin(r.worst_margin)}</td>"
            pcts = f"<td class=num>{fmt_5g(r.p_lo)}</td><td class=num>{fmt_5g(r.p_hi)}</td>"
        else:  # ==/!= flags and limits of 0: +-1, no distance
            marg = f"<td class=num>{'holds' if not r.k else 'fails'} (pass/fail only)</td>"
            pcts = (
                f"<td class=num>{fmt_5g(r.p_lo)}</td><td class=num>{fmt_5g(r.p_hi)}</td>"
                if r.unit and r.unit != "count"
                else "<td class=num>-</td><td class=num>-</td>"
            )
        rows.append(
            f"<tr class='{cls.strip()}'><td title='{esc(c.reason)}'><b>{esc(r.name)}</b></td>"
            f"<td class=num>{fmt_5g(r.worst_value)}</td>"
            f"{pcts}<td class=num>{esc(r.limit)}</td>{marg}<td>{unit}</td>"
            f"<td class=num>{r.worst_run if r.worst_run is not None else '-'}</td>"
            f"<td class=num>{c.k} / {c.n}</td></tr>"
        )
    if b is not None:
        cmd = rerun.get(b.worst_run, "")
        bind = (
            f"<p class=binding-line>Binding criterion (smallest margin): <b>{esc(b.name)}</b> ({esc(b.label)}): "
            f"run <b>{b.worst_run}</b>, "
            f"value {fmt_5g(b.worst_value)} {esc(b.unit)}, margin <b>{pct_margin(b.worst_margin)}</b> of its band. "
            f"Rerun: <code>{esc(cmd)}</code></p>"
        )
    else:
        bind = "<p class=binding-line>No run has a value: no margin.</p>"
    if res.classification is not None:  # robust or boundary (mc classify): the failures the tolerance decides
        bind += f"<p class=binding-line>Failing runs by {esc(res.classification.text())}.</p>"
    elif o.k:
        bind += (
            "<p class=binding-line>Failing runs not yet classified robust / boundary: "
            f"<code>mc classify {esc(str(res.campaign))}</code> re-flies them at two tighter tolerances.</p>"
        )
    if getattr(res, "fidelity", None) is not None:  # mc fidelity: does the verdict survive tether mass?
        bind += f"<p class=binding-line><a href='#fidelity'>{esc(res.fidelity.text())}</a>.</p>"
    failing = res.failing_criteria  # the verdict line's count and order (mc check)
    if failing:  # why the failing criteria matter, in the requirement's own words
        shown = "; ".join(f"<b>{esc(c.name)}</b> ({c.k} runs): {esc(c.reason)}" for c in failing[:FAILING_NAMED])
        more = f"; and {len(failing) - FAILING_NAMED} more" if len(failing) > FAILING_NAMED else ""
        bind += f"<p class=binding-line>{len(failing)} failing requirement{'' if len(failing) == 1 else 's'}: {shown}{more}.</p>"
    exc = [e for e in res.exposures if e.count]
    if exc:

        def share(k, n):  # 4 of 5000 is 0.08 %, not "0 %"
            x = 100 * k / max(n, 1)
            return f"{x:.0f}" if x >= 1 or x == 0 else f"{x:.2g}"

        items = "".join(
            f"<li><span class=count>{e.count}</span> of {e.n} runs ({share(e.count, e.n)} %): "
            f"{esc(e.text)}; worst {fmt_5g(e.worst)} {esc(e.unit)}</li>"
            for e in exc
        )
        aside = (
            f"<aside class=warn><h3>&#9888; {len(exc)} limit(s) exceeded that no pass/fail criterion covers</h3>"
            f"<ul>{items}</ul><p class=small>Counted, not failed: the verdict does not include them. "
            f"<a href='#worst'>worst runs</a> &middot; <a href='#histograms'>histograms</a></p></aside>"
        )
    else:
        aside = "<aside class=ok><b>No limit is exceeded outside the pass/fail criteria.</b></aside>"
    head = (
        "<tr><th>criterion</th><th>worst value</th><th>0.1 %</th><th>99.9 %</th><th>limit</th>"
        "<th>margin (% of band)</th><th>unit</th><th>worst run</th><th>failing</th></tr>"
    )
    return (
        f"<div class=top><div class=answer><p><span class='verdict {v}'>{v}</span> "
        f"<b>{o.k}</b> of {o.n} runs fail a criterion; {why} (one-sided Clopper-Pearson, "
        f"<a href='#statistics'>design</a>).</p>"
        f"<table class=margins>{head}{''.join(rows)}</table>{bind}"
        f"<p class=note>Margin: signed distance of the worst run's value to the limit divided by the criterion's "
        f"band (<a href='#margins-def'>definition</a>); 0.1 %/99.9 %: percentiles of the value over the runs with "
        f"one.</p></div>{aside}</div>"
    )


def incomplete_html(res: CheckResult) -> str:
    """The banner at the top of the report of an incomplete campaign (empty otherwise)."""
    return f"<p class=banner>{esc(incomplete_banner(res))}</p>\n" if res.incomplete else ""


def verdict_html(res: CheckResult) -> str:
    v = res.verdict
    rows = []
    for c in res.criteria + [res.overall]:
        cls = "overall " if c.name == "overall" else ""
        cls += {"PASS": "pass", "FAIL": "fail"}.get(c.verdict, "")  # this criterion alone
        rows.append(
            f"<tr class='{cls}'><td>{esc(c.name)}</td><td>{esc(c.label)}</td><td class=num>{c.k}</td>"
            f"<td class=num>{c.n}</td><td class=num>{pct(c.rate)}</td><td class=num>{pct(c.lower)}</td>"
            f"<td class=num>{pct(c.upper)}</td><td>{esc(c.verdict)}</td>"
            f"<td class=num>{c.runs_needed if c.runs_needed is not None else '-'}</td>"
            f"<td class=small>{esc(c.reason)}</td></tr>"
        )
    tol = "".join(f"<li>{esc(t.text)}</li>" for t in res.tolerances)
    o = res.overall
    if v == "PASS":
        why = f"upper bound <b>{pct(o.upper)}</b> &lt; allowed <b>{pct(res.max_failure_rate)}</b>"
    elif v == "FAIL":
        why = f"lower bound <b>{pct(o.lower)}</b> &gt; allowed <b>{pct(res.max_failure_rate)}</b>"
    else:
        why = (
            f"bounds [{pct(o.lower)}, {pct(o.upper)}] contain the allowed <b>{pct(res.max_failure_rate)}</b>: "
            f"<b>{res.runs_to_pass}</b> further clean runs would make it a PASS, "
            f"{res.failures_to_fail} further failures a FAIL"
        )
    return (
        f"<p><span class='verdict {v}'>{v}</span> overall {o.k} failing of {o.n} runs; {why} at "
        f"{res.confidence:.0%} confidence (one-sided Clopper-Pearson; PASS: upper bound below the allowed rate, "
        f"FAIL: lower bound above it, else INCONCLUSIVE; failed integrations count as failures of every "
        f"criterion).</p>"
        f"<table><tr><th>criterion</th><th>requirement</th><th>k</th><th>n</th><th>rate</th>"
        f"<th>lower {res.confidence:.0%}</th><th>upper {res.confidence:.0%}</th><th>verdict</th>"
        f"<th>runs for {pct(res.max_failure_rate)} at k=0</th>"
        f"<th>reason</th></tr>{''.join(rows)}</table>"
        + (f"<p>Distribution-free tolerance bounds (order statistics):</p><ul>{tol}</ul>" if tol else "")
    )
