"""The report's section "Fidelity: with tether mass": the paired verdicts of ``mc fidelity``'s re-flights
(mc.analysis.fidelity), a table per run."""

from __future__ import annotations

import math
from html import escape as esc

FIDELITY_TITLE = "Fidelity: with tether mass"
"""The section's title when the re-flights replaced ``tether_nodes`` (the lumped-mass tethers of issue 27)."""

MAX_RUNS_SHOWN = 60
"""Rows of the per-run table: every run whose verdict changed, then the others up to this count."""


def _g(x, fmt: str = ".5g") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def fidelity_title(fid) -> str:
    """The section's heading for these re-flights."""
    if fid is not None and "tether_nodes" not in fid.sets:
        return f"Fidelity: re-flown with {fid.label}"
    return FIDELITY_TITLE


def fidelity_html(res, campaign_arg: str) -> str:
    """The section's body: the 2x2 table, the tests, the changes and the table per run (or how to make them)."""
    fid = getattr(res, "fidelity", None)
    if fid is None:
        return (
            "<p class=note>No re-flights with a higher-fidelity model: "
            f"<code>mc fidelity {esc(campaign_arg)} --set tether_nodes=8</code> re-flies the failing runs and 200 "
            "passing ones with tethers of mass (same inputs and program), or the pipeline's <code>[fidelity]</code> "
            "stage.</p>"
        )
    t, m, d = fid.table, fid.mcnemar, fid.difference
    lo, hi = d["interval"]
    head = (
        f"<p><b>{esc(fid.label)}</b>: {len(fid.failing_ids)} failing runs (all) and {len(fid.passing_ids)} of "
        f"{fid.n_passing} passing runs flown again with the same inputs and program"
        + (f" (passing sample seed {esc(str(fid.seed))})" if fid.seed is not None else "")
        + (f", {fid.wall_s:.0f} s of flights" if fid.wall_s is not None else "")
        + ".</p>"
    )
    head += (
        "<p class=small>Each run is flown twice by this code: as it is (the paired reference, <i>as flown</i>) and "
        "with the change; "
        + (
            f"<span class=fail>{len(fid.not_reproduced)} stored verdicts are not reproduced by the reference "
            f"(runs {esc(', '.join(map(str, fid.not_reproduced[:20])))}): the code changed since the campaign</span>"
            if fid.not_reproduced
            else "every stored verdict is reproduced by the reference"
        )
        + ".</p>"
    )
    if fid.not_reflown:
        head += (
            f"<p class=fail>{len(fid.not_reflown)} failing runs have no re-flight (the requirements or the campaign "
            f"changed since): run <code>mc fidelity</code> again.</p>"
        )
    table = (
        "<table><tr><th></th><th>FAIL with the change</th><th>PASS with the change</th></tr>"
        f"<tr><th>FAIL as flown</th><td class=num>{t['fail_fail']}</td><td class=num>{t['fail_pass']}</td></tr>"
        f"<tr><th>PASS as flown</th><td class=num>{t['pass_fail']}</td><td class=num>{t['pass_pass']}</td></tr>"
        "</table>"
    )
    tests = (
        f"<ul class=stat><li>McNemar's exact test on the discordant runs ({m['fail_b_only']} fail only with the "
        f"change, {m['fail_a_only']} only as flown): two-sided p = {m['p_two_sided']:.3g}; more failures with the "
        f"change: p = {m['p_b_worse']:.3g}.</li>"
        f"<li>Paired difference of the failure rates (with - as flown): <b>{_g(100 * d['estimate'], '+.3g')} %</b>, "
        f"{d['confidence']:.0%} exact interval [{100 * lo:+.3g} %, {100 * hi:+.3g} %] ({esc(d['method'])}).</li>"
        + (
            f"<li>Exact test of no change for this campaign (hypergeometric): p = {d['p_no_change']:.3g}.</li>"
            if "p_no_change" in d
            else ""
        )
        + "</ul>"
    )
    ch = "".join(
        f"<tr><td>{esc(c['label'])}</td><td>{esc(c['unit'])}</td><td class=num>{c['n']}</td>"
        f"<td class=num>{_g(c['median_before'])}</td><td class=num>{_g(c['median_after'])}</td>"
        f"<td class=num>{_g(c['median_diff'], '+.4g')}</td><td class=num>{_g(c['min_diff'], '+.4g')} .. "
        f"{_g(c['max_diff'], '+.4g')}</td></tr>"
        for c in fid.changes
    )
    changes = (
        "<p>Paired changes (with - as flown), runs completed both times:</p><table><tr><th>output</th><th>unit</th>"
        "<th>runs</th><th>median as flown</th><th>median with</th><th>median change</th><th>range of changes</th>"
        f"</tr>{ch}</table>"
    )
    return head + table + tests + changes + _per_run(fid)


def _per_run(fid) -> str:
    rows = sorted(fid.per_run, key=lambda r: (r["before"] == r["after"], r["stratum"] != "failing", r["run_id"]))
    shown = rows[:MAX_RUNS_SHOWN]
    body = "".join(
        f"<tr class='{'fail' if r['after'] == 'FAIL' else 'pass'}'><td class=num>{r['run_id']}</td>"
        f"<td>{esc(r['stratum'])}</td><td>{r.get('stored', '-')}</td><td>{r['before']}</td><td><b>{r['after']}</b></td>"
        f"<td class=num>{r['status_after']}</td><td>{esc(', '.join(r['failed_after']))}</td>"
        f"<td class=num>{_g(r.get('omega_final_before'))}</td><td class=num>{_g(r.get('omega_final_after'))}</td>"
        f"<td class=num>{_g(r.get('tension_max_N_before'), '.4g')}</td>"
        f"<td class=num>{_g(r.get('tension_max_N_after'), '.4g')}</td></tr>"
        for r in shown
    )
    more = (
        f"<p class=note>{len(rows) - len(shown)} more runs (unchanged verdicts) in <code>mc check --json</code> "
        "(<code>fidelity.per_run</code>).</p>"
        if len(rows) > len(shown)
        else ""
    )
    return (
        "<p>Per run (changed verdicts first):</p><table><tr><th>run</th><th>stratum</th><th>stored</th><th>as flown</th>"
        "<th>with the change</th><th>status</th><th>failed criteria with the change</th><th>final spin as flown "
        "(1/s)</th><th>with (1/s)</th><th>peak tension as flown (N)</th><th>with (N)</th></tr>"
        f"{body}</table>{more}"
    )
