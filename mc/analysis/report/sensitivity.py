"""The sensitivity section: Spearman/PRCC tables with effect sizes, the given-data indices (rank-Sobol,
PAWN) and the Sobol indices with their trust status."""

from __future__ import annotations

from html import escape as esc

from mc.outputs import input_label

from ..fmt import fmt_index
from .drivers import effects_cells, questions_html
from .style import figs_html


def sens_html(sens, sens_figs, top=10, prcc_ok: bool = True, rule: str = "", effects=None) -> str:
    if sens is None:
        return "<p class=note>sensitivity not computed</p>"

    parts = [
        questions_html(sens),
        f"<h3>All indices</h3><p>{len(sens.inputs)} varying inputs"
        + (f"; constant inputs dropped: {esc(', '.join(sens.dropped_constant))}" if sens.dropped_constant else "")
        + f". Spearman and PRCC with {sens.confidence:.0%} percentile-bootstrap intervals ({sens.n_boot} resamples); "
        "beside them the effect size: the change of the output per +1 sigma of the input (least squares on all "
        "inputs at once, with its t interval; sigma = the input's standard deviation over the runs).</p>",
    ]
    for o, t in sens.tables.items():
        rows = "".join(
            f"<tr><td>{esc(input_label(r['input']))}</td><td class=num>{r['spearman']:+.3f}</td>"
            f"<td class=num>[{r['spearman_lo']:+.3f}, {r['spearman_hi']:+.3f}]</td>"
            + (
                f"<td class=num>{r['prcc']:+.3f}</td><td class=num>[{r['prcc_lo']:+.3f}, {r['prcc_hi']:+.3f}]</td>"
                if prcc_ok
                else ""
            )
            + effects_cells(effects, o, r["input"])
            + "</tr>"
            for _, r in t.head(top).iterrows()
        )
        e = (effects or {}).get(o)
        eh = (
            f"<th>effect per +1 sigma ({esc(e.unit)}) [{e.confidence:.0%} CI]; R<sup>2</sup> {e.r2:.2f}</th>"
            if e is not None
            else "<th>effect</th>"
        )
        parts.append(
            f"<h3>{esc(o)} (n={sens.n_used[o]})</h3><table><tr><th>input</th><th>Spearman</th><th>CI</th>"
            + ("<th>PRCC</th><th>CI</th>" if prcc_ok else "")
            + f"{eh}</tr>{rows}</table>"
        )
        parts.append(figs_html([fc for fc in sens_figs if fc[0] == f"tornado_{o}.png"]))
    parts.append(given_html(sens, top))
    for o, t in sens.sobol.items():
        parts.append(sobol_html(o, t, sens.sobol_check.get(o) or {}, top))
        parts.append(figs_html([fc for fc in sens_figs if fc[0] == f"sobol_{o}.png"]))
    for n in sens.notes:
        parts.append(f"<p class=note>{esc(n)}</p>")
    if not prcc_ok:
        parts.append(f"<p class=note>PRCC not shown: {esc(rule)}</p>")
    return "".join(parts)


_SOBOL_STATUS = {
    "trusted": ("", "trusted: intervals within +-0.1 on the top inputs, converged from N/2 to N"),
    "screening": ("warn", "screening only"),
    "flagged": ("fail", "FLAGGED: these numbers are not variance shares"),
}


def sobol_html(o: str, t, check: dict, top: int) -> str:
    """One output's Sobol table: its status (loud when flagged), the flags, the indices with their
    intervals, the half-design values and each row's flags."""
    from ..gsa import CONCENTRATION_LIMIT, CONCENTRATION_TOP

    cls, word = _SOBOL_STATUS.get(check.get("status", ""), ("", ""))
    rows = "".join(
        f"<tr><td>{esc(input_label(r['input']))}</td><td class=num>{fmt_index(r['S1'])} &plusmn; {fmt_index(r['S1_conf'])}</td>"
        f"<td class=num>{fmt_index(r['ST'])} &plusmn; {fmt_index(r['ST_conf'])}</td><td class=num>{fmt_index(r['S1_half'])}</td>"
        f"<td class=num>{fmt_index(r['ST_half'])}</td><td class='{'fail' if r['flag'] else ''}'>{esc(r['flag'])}</td></tr>"
        for _, r in t.head(top).iterrows()
    )
    flags = "".join(f"<li>{esc(f)}</li>" for f in check.get("flags", []))
    info = (
        f"N = {check['base']} base samples; the top {CONCENTRATION_TOP:.0%} of the runs carry "
        f"{check['concentration']:.0%} of the variance (flagged above {CONCENTRATION_LIMIT:.0%})."
        if check
        else ""
    )
    return (
        f"<h3>Sobol indices of {esc(o)}: <span class='{cls}'>{esc(word)}</span></h3>"
        + (f"<ul class='{cls}'>{flags}</ul>" if flags else "")
        + f"<p class=small>{esc(info)} Intervals: SALib's bootstrap half-width; N/2: the same estimator on the "
        "first half of the design.</p><table><tr><th>input</th><th>S1</th><th>ST</th><th>S1 (N/2)</th>"
        f"<th>ST (N/2)</th><th>flag</th></tr>{rows}</table>"
    )


def given_html(sens, top: int) -> str:
    """Given-data indices (any design): rank-Sobol S1 with its interval and PAWN, on the clean runs
    beside all completed runs."""
    if not sens.given:
        return ""
    parts = [
        "<h3>Given-data indices (any design)</h3><p class=small>First-order Sobol' index from the runs as "
        f"they are (OpenTURNS rank-Sobol, {sens.confidence:.0%} bootstrap interval) and PAWN (SALib; the "
        "median Kolmogorov-Smirnov distance between the output's distribution and its distribution "
        "given the input; moment-independent, no interval). "
        f"{esc(sens.regime_rule)}.</p>"
    ]
    for o, g in sens.given.items():
        names = [k for k in ("clean", "all completed") if k in g]
        tabs = {k: g[k]["table"].set_index("input") for k in names}
        head = "".join(
            f"<th>S1, {esc(k)} (n={g[k]['n']}; top 1 % carry {g[k]['concentration']:.0%})</th><th>PAWN</th>"
            for k in names
        )
        rows = []
        for inp in tabs[names[0]].index[:top]:
            cells = ""
            for k in names:
                r = tabs[k].loc[inp]
                cls = " fail" if r["flag"] == "outside" else ""
                cells += (
                    f"<td class='num{cls}'>{r['S1']:+.3f} [{r['S1_lo']:+.3f}, {r['S1_hi']:+.3f}]</td>"
                    f"<td class=num>{r['pawn']:.3f}</td>"
                )
            rows.append(f"<tr><td>{esc(input_label(inp))}</td>{cells}</tr>")
        parts.append(f"<h4>{esc(o)}</h4><table><tr><th>input</th>{head}</tr>{''.join(rows)}</table>")
    return "".join(parts)
