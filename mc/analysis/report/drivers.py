"""What drives the results: the questions an engineer asks of the sensitivity (which inputs move
which output), the failure drivers and the regime prediction."""

from __future__ import annotations

from html import escape as esc

from mc.outputs import input_label

from ..gsa import share_text


def effects_cells(effects, o, inp) -> str:
    e = effects.get(o) if effects else None
    if e is None:
        return "<td>-</td>"
    row = e.table[e.table["input"] == inp]
    if row.empty:
        return "<td>-</td>"
    r = row.iloc[0]
    return f"<td class=num>{r['effect']:+.3g} [{r['lo']:+.3g}, {r['hi']:+.3g}]</td>"


def questions_html(sens) -> str:
    """The sensitivity section's opening: one ranked table per question (what spreads the working
    deployments; what makes a deployment fail), each row with its interval, method and sample size, and a
    plain sentence for the top two inputs."""
    from mc.outputs import label_of

    q = sens.questions()
    parts = []
    sp, fl = q["spread"], q["failure"]
    parts.append("<h3>What spreads the working deployments?</h3>")
    if len(sp["rows"]):
        parts.append("<ul>" + "".join(f"<li>{esc(x)}</li>" for x in sp["sentences"]) + "</ul>")
        rows = "".join(
            f"<tr><td>{esc(label_of(r['output']))}</td><td class=num>{r['rank']}</td><td>{esc(input_label(r['input']))}</td>"
            f"<td class=num>{r['index']:.3f} [{r['lo']:.3f}, {r['hi']:.3f}]</td><td>{esc(sp['method'])}</td>"
            f"<td class=num>{r['runs']}</td></tr>"
            for _, r in sp["rows"].iterrows()
        )
        parts.append(
            "<table><tr><th>output</th><th>rank</th><th>input</th><th>share of the variance it explains alone "
            f"[{sens.confidence:.0%} CI]</th><th>method</th><th>runs</th></tr>{rows}</table>"
            f"<p class=small>{esc(sens.regime_rule)}.</p>"
        )
    else:
        parts.append("<p class=note>no given-data indices (too few clean runs)</p>")
    parts.append("<h3>What makes a deployment fail?</h3>")
    parts.append("<ul>" + "".join(f"<li>{esc(x)}</li>" for x in fl["sentences"]) + "</ul>")
    if len(fl["rows"]):
        rows = "".join(
            f"<tr><td>{esc(r['target'])}</td><td class=num>{r['rank']}</td><td>"
            + (f"<b>{esc(input_label(r['input']))}</b>" if r["significant"] else esc(input_label(r["input"])))
            + f"</td><td class=num>{r['index']:.3f} [{r['lo']:.3f}, {r['hi']:.3f}]</td><td class=num>{r['p']:.2g}</td>"
            f"<td>{esc(fl['method'])}</td><td class=num>{r['events']} of {r['runs']}</td></tr>"
            for _, r in fl["rows"].iterrows()
        )
        parts.append(
            "<table><tr><th>target runs</th><th>rank</th><th>input</th><th>KS distance [CI]</th><th>p</th>"
            f"<th>method</th><th>runs in the target</th></tr>{rows}</table><p class=small>KS distance: between "
            "the input's distribution in the target runs and in the others (0: the same, 1: disjoint); <b>bold</b>: "
            "p below 0.05 / the number of inputs. Details: <a href='#drivers'>What drives the results</a>.</p>"
        )
    return "".join(parts)


def failure_html(sens, top: int = 6) -> str:
    """What drives the failures (the drivers section's lead): per target the inputs ranked by the Monte
    Carlo filtering distance, with interval, p-value, method and the number of runs it rests on."""
    if sens is None or not sens.failure:
        return ""
    parts = [
        "<h3>What drives the failures</h3><p class=small>Monte Carlo filtering (regional sensitivity): the "
        "Kolmogorov-Smirnov distance between an input's distribution in the target runs and in all the others "
        f"(0: the same, 1: disjoint), its {sens.confidence:.0%} stratified bootstrap interval and its p-value "
        "(scipy ks_2samp); <b>bold</b>: p below 0.05 / the number of inputs. The targets: the failing runs of "
        "each criterion and, where the margin is continuous, the runs in its lowest 10 % (near failures, "
        "present even where nothing fails).</p>"
    ]
    for e in sens.failure.values():
        if e["table"] is None:
            parts.append(f"<p><b>{esc(e['target'])}</b>: {esc(e['note'])}.</p>")
            continue
        rows = "".join(
            f"<tr><td>{'<b>' if r['significant'] else ''}{esc(input_label(r['input']))}{'</b>' if r['significant'] else ''}</td>"
            f"<td class=num>{r['ks']:.3f} [{r['ks_lo']:.3f}, {r['ks_hi']:.3f}]</td><td class=num>{r['p']:.2g}</td></tr>"
            for _, r in e["table"].head(top).iterrows()
        )
        parts.append(
            f"<details{' open' if e['kind'] == 'failure' else ''}><summary><b>{esc(e['target'])}</b>; "
            f"n = {e['n']} runs, {e['n_event']} in the target</summary><table><tr><th>input</th>"
            f"<th>KS distance [CI]</th><th>p</th></tr>{rows}</table></details>"
        )
    return "".join(parts)


def regime_html(rp) -> str:
    if rp is None:
        return "<p class=note>regime prediction not computed (no regime column, or one regime only)</p>"
    rows = "".join(
        f"<tr><td>{esc(input_label(r['input']))}</td><td class=num>{r['auc']:.3f}</td><td class=num>{r['p']:.2g}</td></tr>"
        for _, r in rp.table.head(6).iterrows()
    )
    cls = "fail" if abs(rp.cv_auc - 0.5) < 0.1 else ""
    return (
        f"<h3>Which inputs predict the stick-slip regime?</h3><p class='{cls}'>{esc(rp.verdict)}</p>"
        f"<p class=small>Stick-slip in {share_text(int(round(rp.share * rp.n)), rp.n)} of {rp.n} completed runs. AUC of each input alone "
        f"(Mann-Whitney U / (n1 n0)); linear score: least squares on all inputs, 5-fold cross-validated.</p>"
        f"<table><tr><th>input</th><th>AUC</th><th>p</th></tr>{rows}</table>"
    )
