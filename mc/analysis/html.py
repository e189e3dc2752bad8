"""``mc report CAMPAIGN --out reports/NAME``: a self-contained index.html (inline CSS, no
external resources, no scripts) with its PNG figures beside it."""

from __future__ import annotations

import errno
import html
import json
import logging
import math
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mc.errors import PathError
from mc.outputs import input_label, label_of
from mc.paths import OwnedDir, os_reason

from .check import FAILING_NAMED, CheckResult, evaluate, incomplete_banner
from .dataset_reader import Campaign, load_campaign
from .envelopes import compute_envelopes, load_nominal
from .gsa import share_text
from .requirements import Requirements, for_campaign, load_requirements

__all__ = ["ReportResult", "make_report", "worst_runs"]

E = html.escape
CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:10px auto;max-width:1360px;
color:#222;line-height:1.35;padding:0 14px}
h1{font-size:1.25em;margin:.1em 0 .15em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.5em 0;font-size:.86em} th,td{border:1px solid #ddd;padding:2px 7px}
th{background:#f3f3f3;text-align:left} td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
tr.fail td{background:#fdecea} tr.pass td{background:#edf7ed} tr.overall td{font-weight:600}
tr.binding td{font-weight:700;outline:2px solid #c62828}
.verdict{display:inline-block;padding:5px 14px;border-radius:4px;font-weight:700;font-size:1.25em;color:#fff;
vertical-align:middle}
.verdict.PASS{background:#2e7d32} .verdict.FAIL{background:#c62828} .verdict.INCONCLUSIVE{background:#ef6c00}
.banner{background:#fff3e0;border:2px solid #ef6c00;padding:8px 12px;font-weight:600}
.top{display:flex;gap:14px;align-items:flex-start} .answer{flex:1 1 auto;min-width:0}
table.margins{font-size:.8em} table.margins td,table.margins th{padding:2px 5px}
aside.warn{flex:0 0 30%;background:#fff4e5;border:1px solid #f0b27a;border-left:6px solid #ef6c00;padding:6px 12px;
font-size:.83em;margin-top:.4em} aside.warn h3{margin:.2em 0 .4em;font-size:1.05em;color:#b34700}
aside.warn ul{padding-left:1.1em;margin:.2em 0} aside.warn li{margin:.25em 0} aside.warn .count{font-weight:700;color:#b34700}
aside.ok{flex:0 0 30%;background:#edf7ed;border-left:6px solid #2e7d32;padding:6px 12px;font-size:.85em;margin-top:.4em}
p.fail,li.fail,span.fail,ul.fail,td.fail{color:#b71c1c;font-weight:600} span.warn,ul.warn{color:#b34700;font-weight:600} .binding-line{margin:.3em 0;font-size:.9em}
nav.toc{font-size:.85em;background:#f7f7f7;border:1px solid #e3e3e3;padding:4px 10px;margin:.6em 0}
nav.toc a{margin-right:.9em;white-space:nowrap}
figure{margin:1em 0} figure img{max-width:100%;border:1px solid #eee} figcaption{font-size:.85em;color:#555}
pre{background:#f7f7f7;padding:8px;overflow-x:auto;font-size:.8em} code{font-size:.9em}
.note{color:#666;font-size:.85em} .small{font-size:.8em} .stat{font-size:.9em}
"""


@dataclass
class ReportResult:
    index: Path
    images: list[str]
    check: CheckResult
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def worst_runs(
    camp: Campaign, reqs: Requirements, n: int = 10, res: CheckResult | None = None
) -> tuple[pd.DataFrame, str]:
    """Up to ``n`` failed runs first, then the ``n`` completed runs with the smallest signed margin over all
    criteria (each normalised by its band, requirements.MARGIN_NORMALISATION).  Returns (rows with ``margin``
    and ``criterion``, what)."""
    df = camp.summary
    res = res if res is not None else evaluate(camp, reqs)
    margin, which = res.min_margin
    what = "smallest margin over all criteria (% of each criterion's band)"
    key = np.where(camp.ok, np.nan_to_num(margin, nan=-np.inf), -np.inf)
    order = np.lexsort((df["run_id"].to_numpy(), key))  # failed (-inf) first, then lowest margin
    n_failed = int((~camp.ok).sum())
    take = np.concatenate([order[: min(n_failed, n)], order[n_failed : n_failed + n]])  # up to n of each
    rows = df.iloc[take].copy()
    rows.insert(1, "margin", margin[take])
    rows.insert(2, "criterion", which[take])
    return rows, what


def _fmt(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(v):
            return "nan" if v != v else ("inf" if v > 0 else "-inf")
        return f"{v:.5g}"
    return E(str(v))


def _pct(x: float) -> str:
    return "nan" if x != x else f"{100 * x:.3g} %"


def _pct100(x) -> str:
    """A margin (fraction of the band) in percent with a sign: '+11.4 %'."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    return "no value" if not math.isfinite(x) else f"{100 * x:+.1f} %"


def _verdict_html(res: CheckResult) -> str:
    v = res.verdict
    rows = []
    for c in res.criteria + [res.overall]:
        cls = "overall " if c.name == "overall" else ""
        cls += {"PASS": "pass", "FAIL": "fail"}.get(c.verdict, "")  # this criterion alone
        rows.append(
            f"<tr class='{cls}'><td>{E(c.name)}</td><td>{E(c.label)}</td><td class=num>{c.k}</td>"
            f"<td class=num>{c.n}</td><td class=num>{_pct(c.rate)}</td><td class=num>{_pct(c.lower)}</td>"
            f"<td class=num>{_pct(c.upper)}</td><td>{E(c.verdict)}</td>"
            f"<td class=num>{c.runs_needed if c.runs_needed is not None else '-'}</td>"
            f"<td class=small>{E(c.reason)}</td></tr>"
        )
    tol = "".join(f"<li>{E(t.text)}</li>" for t in res.tolerances)
    o = res.overall
    if v == "PASS":
        why = f"upper bound <b>{_pct(o.upper)}</b> &lt; allowed <b>{_pct(res.max_failure_rate)}</b>"
    elif v == "FAIL":
        why = f"lower bound <b>{_pct(o.lower)}</b> &gt; allowed <b>{_pct(res.max_failure_rate)}</b>"
    else:
        why = (
            f"bounds [{_pct(o.lower)}, {_pct(o.upper)}] contain the allowed <b>{_pct(res.max_failure_rate)}</b>: "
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
        f"<th>runs for {_pct(res.max_failure_rate)} at k=0</th>"
        f"<th>reason</th></tr>{''.join(rows)}</table>"
        + (f"<p>Distribution-free tolerance bounds (order statistics):</p><ul>{tol}</ul>" if tol else "")
    )


def _incomplete_html(res: CheckResult) -> str:
    """The banner at the top of the report of an incomplete campaign (empty otherwise)."""
    return f"<p class=banner>{E(incomplete_banner(res))}</p>\n" if res.incomplete else ""


def _identity_html(camp: Campaign) -> str:
    m = camp.manifest
    sw = m["software"]
    keys = [
        ("campaign", str(camp.path)),
        ("runs (summary rows)", camp.n),
        ("n (manifest)", m["n"]),
        ("design", m["design"]),
        ("seed", m["seed"]),
        ("base case", m["base_case"]["name"]),
        ("chunk size", m["chunk_size"]),
        ("package version", sw["mc"]),
        ("git revision", (sw["git_revision"] or "unknown") + (" (dirty tree)" if sw["git_dirty"] else "")),
        ("completed runs", int(camp.ok.sum())),
        ("failed runs", int((~camp.ok).sum())),
        ("history files", len(camp.history_files)),
    ]
    rows = "".join(f"<tr><th>{E(k)}</th><td>{_fmt(v) if not isinstance(v, str) else E(v)}</td></tr>" for k, v in keys)
    vers = {k: v for k, v in sw.items() if k not in ("git_revision", "git_dirty")}
    vtxt = ", ".join(f"{E(str(k))} {E(str(v))}" for k, v in vers.items())
    chunks = m["chunks"]
    ch = "".join(
        f"<tr><td>{E(c['summary']['file'])}</td><td class=num>{_fmt(c['rows'])}</td>"
        f"<td><code>{E(c['summary']['sha256'][:16])}</code></td></tr>"
        for c in chunks[:50]
    )
    more = f"<p class=note>... and {len(chunks) - 50} more chunks</p>" if len(chunks) > 50 else ""
    spec = m["spec"]["text"]
    return (
        f"<table>{rows}<tr><th>versions</th><td class=small>{vtxt}</td></tr></table>"
        f"<details><summary>dispersion spec</summary><pre>{E(spec)}</pre></details>"
        + (
            f"<details><summary>summary chunks ({len(chunks)})</summary><table><tr><th>file</th><th>rows</th>"
            f"<th>sha256</th></tr>{ch}</table>{more}</details>"
            if chunks
            else ""
        )
    )


def _figs(items) -> str:
    return "".join(
        f"<figure><img src='{E(f)}' alt='{E(cap)}'><figcaption>{E(cap)}</figcaption></figure>" for f, cap in items
    )


WORST_OUTPUTS = (
    "omega_final",
    "alpha_max_deg",
    "alpha_prev_dev_max_deg",
    "tension_max_N",
    "slack_events_total",
    "stickslip_duration_s",
)
"""Key outputs shown for each worst run (the inputs are folded away below them)."""


def _worst_html(
    rows: pd.DataFrame, what: str, camp: Campaign, campaign_arg: str, out_dir: Path, reqs: Requirements | None = None
) -> str:
    outs = [c for c in WORST_OUTPUTS if c in rows]
    head = (
        "<th>rerun</th><th>run_id</th><th>failing criteria</th><th>smallest margin (% of band)</th>"
        "<th>of criterion</th>" + "".join(f"<th>{E(label_of(c))}</th>" for c in outs)
    )
    body, inputs = [], []
    ins = [c for c in camp.input_columns if c in rows]
    for _, r in rows.iterrows():
        rid = int(r["run_id"])
        cmd = (
            f"mc rerun {shlex.quote(campaign_arg)} --run {rid} "
            f"--out {shlex.quote(str(out_dir / f'rerun-{rid}.parquet'))}"
        )
        one = rows.loc[[_]]
        failing = [c.name for c in (reqs.criteria if reqs is not None else []) if not bool(c.passes(one)[0])]
        if int(r.get("status", 0) or 0) != 0:
            failing = [f"every criterion (status {int(r['status'])}: {r.get('fail_reason', '')})"]
        cls = "fail" if failing else ""
        cells = "".join(f"<td class=num>{_fmt(r[c])}</td>" for c in outs)
        body.append(
            f"<tr class='{cls}'><td><code>{E(cmd)}</code></td><td class=num>{rid}</td>"
            f"<td>{E(', '.join(failing) or 'none')}</td><td class=num>{_pct100(r['margin'])}</td>"
            f"<td>{E(str(r['criterion']))}</td>{cells}</tr>"
        )
        inputs.append(
            f"<tr><td class=num>{rid}</td>" + "".join(f"<td class=num>{_fmt(r[c])}</td>" for c in ins) + "</tr>"
        )
    ihead = "<th>run_id</th>" + "".join(f"<th>{E(c)}</th>" for c in ins)
    return (
        f"<p>Failed runs first (at most ten), then the ten completed runs with the {E(what)}: &gt; 0 "
        f"inside every limit, 0 on one, &lt; 0 "
        f"outside. Rerun a run with the command in the first column (full time history to Parquet).</p>"
        f"<div style='overflow-x:auto'><table><tr>{head}</tr>{''.join(body)}</table></div>"
        f"<details><summary>their dispersed inputs ({len(ins)} columns)</summary><div style='overflow-x:auto'>"
        f"<table><tr>{ihead}</tr>{''.join(inputs)}</table></div></details>"
    )


def _base_case_html(camp: Campaign) -> str:
    """The campaign's base case as a parameter table (recorded by mc run in the manifest); the rows that
    differ from the paper's Tables 1-2 are highlighted."""
    table = camp.manifest.get("base_case_table")
    base = camp.manifest.get("base_case") if isinstance(camp.manifest.get("base_case"), dict) else {}
    if not isinstance(table, list):
        return "<p class=note>base case table not recorded in the manifest (campaign made by an older mc run)</p>"
    rows, diff = [], []
    for r in table:
        differs = bool(r.get("in_paper")) and r.get("paper") != r.get("value")
        mark = (
            f"<b>differs</b> (paper: {E(json.dumps(r.get('paper')))})"
            if differs
            else ("as in the paper" if r.get("in_paper") else "not in Tables 1-2")
        )
        row = (
            f"<tr class='{'fail' if differs else ''}'><td>{E(str(r.get('name')))}</td>"
            f"<td class=num>{E(json.dumps(r.get('value')))}</td><td>{E(str(r.get('unit', '')))}</td>"
            f"<td>{mark}</td><td class=small>{E(str(r.get('source', '')))}</td></tr>"
        )
        rows.append(row)
        if differs:
            diff.append(row)
    head = "<tr><th>parameter</th><th>value</th><th>unit</th><th>vs paper</th><th>source</th></tr>"
    return (
        f"<p>Base case <b>{E(str(base.get('name', '?')))}</b>: {len(diff)} parameter(s) differ from the paper's "
        f"Tables 1-2 (case <code>paper_table</code>)"
        + (":" if diff else ".")
        + "</p>"
        + (f"<table>{head}{''.join(diff)}</table>" if diff else "")
        + f"<details><summary>all {len(rows)} parameters</summary><table>{head}{''.join(rows)}</table></details>"
    )


REEL_LIMIT_PARAMS = ("reel_force_limit_N", "reel_power_limit_W")
"""Mechanism limits a requirements file may set in [parameters]; runs whose reel demand exceeds them are
flagged in the report (informative: not a pass/fail criterion unless a [[check]] says so)."""


def _reel_html(camp: Campaign, reqs: Requirements) -> str:
    df = camp.summary[camp.ok]
    cols = {
        "push": [f"reel_push_max_{k}_N" for k in (1, 2, 3)],
        "brake": [f"reel_brake_max_{k}_N" for k in (1, 2, 3)],
        "rate": [f"reel_rate_max_{k}_mps" for k in (1, 2, 3)],
        "power": [f"reel_power_max_{k}_W" for k in (1, 2, 3)],
    }
    if not all(c in df for v in cols.values() for c in v) or df.empty:
        return "<p class=note>no reel-demand columns in this campaign</p>"
    peak = {k: df[v].to_numpy(float).max(axis=1) for k, v in cols.items()}
    force = np.maximum(peak["push"], peak["brake"])
    rows = "".join(
        f"<tr><td>{E(name)}</td><td class=num>{np.nanmedian(x):.4g}</td><td class=num>"
        f"{np.nanpercentile(x, 95):.4g}</td><td class=num>{np.nanmax(x):.4g}</td></tr>"
        for name, x in (
            ("peak push force -U (N)", peak["push"]),
            ("peak brake force U (N)", peak["brake"]),
            ("peak payout rate L' (m/s)", peak["rate"]),
            ("peak power |U L'| (W)", peak["power"]),
        )
    )
    par = getattr(reqs, "parameters", {}) or {}
    flags = []
    for key, x in (("reel_force_limit_N", force), ("reel_power_limit_W", peak["power"])):
        if isinstance(par.get(key), (int, float)):
            over = df["run_id"].to_numpy()[x > float(par[key])]
            flags.append(
                f"<p class='{'fail' if over.size else ''}'><b>{E(key)} = {par[key]:g}</b>: "
                f"{over.size} of {len(df)} completed runs exceed it"
                + (
                    f" (runs {E(', '.join(map(str, over[:20])))}{' ...' if over.size > 20 else ''})"
                    if over.size
                    else ""
                )
                + "</p>"
            )
    if not flags:
        flags.append(
            f"<p class=note>no mechanism limit set: add {E(' / '.join(REEL_LIMIT_PARAMS))} to the "
            f"requirements' [parameters] to flag runs</p>"
        )
    return (
        "<p>What the reel mechanism must deliver (control force U_k of (4.5) while paying out, over the "
        "three reels; completed runs):</p><table><tr><th>demand</th><th>median</th><th>95 %</th><th>max</th>"
        f"</tr>{rows}</table>" + "".join(flags)
    )


def _sens_html(sens, sens_figs, top=10, prcc_ok: bool = True, rule: str = "", effects=None) -> str:
    if sens is None:
        return "<p class=note>sensitivity not computed</p>"

    parts = [
        _questions_html(sens),
        f"<h3>All indices</h3><p>{len(sens.inputs)} varying inputs"
        + (f"; constant inputs dropped: {E(', '.join(sens.dropped_constant))}" if sens.dropped_constant else "")
        + f". Spearman and PRCC with {sens.confidence:.0%} percentile-bootstrap intervals ({sens.n_boot} resamples); "
        "beside them the effect size: the change of the output per +1 sigma of the input (least squares on all "
        "inputs at once, with its t interval; sigma = the input's standard deviation over the runs).</p>",
    ]
    for o, t in sens.tables.items():
        rows = "".join(
            f"<tr><td>{E(input_label(r['input']))}</td><td class=num>{r['spearman']:+.3f}</td>"
            f"<td class=num>[{r['spearman_lo']:+.3f}, {r['spearman_hi']:+.3f}]</td>"
            + (
                f"<td class=num>{r['prcc']:+.3f}</td><td class=num>[{r['prcc_lo']:+.3f}, {r['prcc_hi']:+.3f}]</td>"
                if prcc_ok
                else ""
            )
            + _effects_cells(effects, o, r["input"])
            + "</tr>"
            for _, r in t.head(top).iterrows()
        )
        e = (effects or {}).get(o)
        eh = (
            f"<th>effect per +1 sigma ({E(e.unit)}) [{e.confidence:.0%} CI]; R<sup>2</sup> {e.r2:.2f}</th>"
            if e is not None
            else "<th>effect</th>"
        )
        parts.append(
            f"<h3>{E(o)} (n={sens.n_used[o]})</h3><table><tr><th>input</th><th>Spearman</th><th>CI</th>"
            + ("<th>PRCC</th><th>CI</th>" if prcc_ok else "")
            + f"{eh}</tr>{rows}</table>"
        )
        parts.append(_figs([fc for fc in sens_figs if fc[0] == f"tornado_{o}.png"]))
    parts.append(_given_html(sens, top))
    for o, t in sens.sobol.items():
        parts.append(_sobol_html(o, t, sens.sobol_check.get(o) or {}, top))
        parts.append(_figs([fc for fc in sens_figs if fc[0] == f"sobol_{o}.png"]))
    for n in sens.notes:
        parts.append(f"<p class=note>{E(n)}</p>")
    if not prcc_ok:
        parts.append(f"<p class=note>PRCC not shown: {E(rule)}</p>")
    return "".join(parts)


def _g3(x) -> str:
    """An index in a table cell: 3 decimals in [-99, 99], else 2 significant digits."""
    return "-" if not np.isfinite(x) else f"{x:.3f}" if abs(x) < 99.5 else f"{x:.1e}"


_SOBOL_STATUS = {
    "trusted": ("", "trusted: intervals within +-0.1 on the top inputs, converged from N/2 to N"),
    "screening": ("warn", "screening only"),
    "flagged": ("fail", "FLAGGED: these numbers are not variance shares"),
}


def _sobol_html(o: str, t, check: dict, top: int) -> str:
    """One output's Sobol table: its status (loud when flagged), the flags, the indices with their
    intervals, the half-design values and each row's flags."""
    from .gsa import CONCENTRATION_LIMIT, CONCENTRATION_TOP

    cls, word = _SOBOL_STATUS.get(check.get("status", ""), ("", ""))
    rows = "".join(
        f"<tr><td>{E(input_label(r['input']))}</td><td class=num>{_g3(r['S1'])} &plusmn; {_g3(r['S1_conf'])}</td>"
        f"<td class=num>{_g3(r['ST'])} &plusmn; {_g3(r['ST_conf'])}</td><td class=num>{_g3(r['S1_half'])}</td>"
        f"<td class=num>{_g3(r['ST_half'])}</td><td class='{'fail' if r['flag'] else ''}'>{E(r['flag'])}</td></tr>"
        for _, r in t.head(top).iterrows()
    )
    flags = "".join(f"<li>{E(f)}</li>" for f in check.get("flags", []))
    info = (
        f"N = {check['base']} base samples; the top {CONCENTRATION_TOP:.0%} of the runs carry "
        f"{check['concentration']:.0%} of the variance (flagged above {CONCENTRATION_LIMIT:.0%})."
        if check
        else ""
    )
    return (
        f"<h3>Sobol indices of {E(o)}: <span class='{cls}'>{E(word)}</span></h3>"
        + (f"<ul class='{cls}'>{flags}</ul>" if flags else "")
        + f"<p class=small>{E(info)} Intervals: SALib's bootstrap half-width; N/2: the same estimator on the "
        "first half of the design.</p><table><tr><th>input</th><th>S1</th><th>ST</th><th>S1 (N/2)</th>"
        f"<th>ST (N/2)</th><th>flag</th></tr>{rows}</table>"
    )


def _given_html(sens, top: int) -> str:
    """Given-data indices (any design): rank-Sobol S1 with its interval and PAWN, on the clean runs
    beside all completed runs."""
    if not sens.given:
        return ""
    parts = [
        "<h3>Given-data indices (any design)</h3><p class=small>First-order Sobol' index from the runs as "
        f"they are (OpenTURNS rank-Sobol, {sens.confidence:.0%} bootstrap interval) and PAWN (SALib; the "
        "median Kolmogorov-Smirnov distance between the output's distribution and its distribution "
        "given the input; moment-independent, no interval). "
        f"{E(sens.regime_rule)}.</p>"
    ]
    for o, g in sens.given.items():
        names = [k for k in ("clean", "all completed") if k in g]
        tabs = {k: g[k]["table"].set_index("input") for k in names}
        head = "".join(
            f"<th>S1, {E(k)} (n={g[k]['n']}; top 1 % carry {g[k]['concentration']:.0%})</th><th>PAWN</th>"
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
            rows.append(f"<tr><td>{E(input_label(inp))}</td>{cells}</tr>")
        parts.append(f"<h4>{E(o)}</h4><table><tr><th>input</th>{head}</tr>{''.join(rows)}</table>")
    return "".join(parts)


def _v(x, unit="") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.5g}"


def _first_screen_html(res: CheckResult, rerun: dict) -> str:
    """The answer: the verdict badge, the margins table (a row per criterion), the binding criterion with
    its rerun command, and beside them every exceeded limit that is not a pass/fail criterion."""
    v, o = res.verdict, res.overall
    cl = f"{res.confidence:.0%}"
    why = {
        "PASS": f"upper {cl} bound {_pct(o.upper)} &lt; allowed {_pct(res.max_failure_rate)}",
        "FAIL": f"lower {cl} bound {_pct(o.lower)} &gt; allowed {_pct(res.max_failure_rate)}",
    }.get(
        v,
        f"{cl} bounds [{_pct(o.lower)}, {_pct(o.upper)}] contain the allowed {_pct(res.max_failure_rate)}: "
        f"{res.runs_to_pass} further clean runs would PASS",
    )
    b = res.binding
    rows = []
    for r, c in zip(res.margin_table, res.criteria):
        cls = "fail" if r.k else ""
        if b is not None and r.name == b.name:
            cls += " binding"
        unit = E(r.unit)
        if r.graded:
            marg = f"<td class=num>{_pct100(r.worst_margin)}</td>"
            pcts = f"<td class=num>{_v(r.p_lo)}</td><td class=num>{_v(r.p_hi)}</td>"
        else:  # ==/!= flags and limits of 0: +-1, no distance
            marg = f"<td class=num>{'holds' if not r.k else 'fails'} (pass/fail only)</td>"
            pcts = (
                f"<td class=num>{_v(r.p_lo)}</td><td class=num>{_v(r.p_hi)}</td>"
                if r.unit and r.unit != "count"
                else "<td class=num>-</td><td class=num>-</td>"
            )
        rows.append(
            f"<tr class='{cls.strip()}'><td title='{E(c.reason)}'><b>{E(r.name)}</b></td>"
            f"<td class=num>{_v(r.worst_value)}</td>"
            f"{pcts}<td class=num>{E(r.limit)}</td>{marg}<td>{unit}</td>"
            f"<td class=num>{r.worst_run if r.worst_run is not None else '-'}</td>"
            f"<td class=num>{c.k} / {c.n}</td></tr>"
        )
    if b is not None:
        cmd = rerun.get(b.worst_run, "")
        bind = (
            f"<p class=binding-line>Binding criterion (smallest margin): <b>{E(b.name)}</b> ({E(b.label)}): "
            f"run <b>{b.worst_run}</b>, "
            f"value {_v(b.worst_value)} {E(b.unit)}, margin <b>{_pct100(b.worst_margin)}</b> of its band. "
            f"Rerun: <code>{E(cmd)}</code></p>"
        )
    else:
        bind = "<p class=binding-line>No run has a value: no margin.</p>"
    if res.classification is not None:  # robust or boundary (mc classify): the failures the tolerance decides
        bind += f"<p class=binding-line>Failing runs by {E(res.classification.text())}.</p>"
    elif o.k:
        bind += (
            "<p class=binding-line>Failing runs not yet classified robust / boundary: "
            f"<code>mc classify {E(str(res.campaign))}</code> re-flies them at two tighter tolerances.</p>"
        )
    failing = res.failing_criteria  # the verdict line's count and order (mc check)
    if failing:  # why the failing criteria matter, in the requirement's own words
        shown = "; ".join(f"<b>{E(c.name)}</b> ({c.k} runs): {E(c.reason)}" for c in failing[:FAILING_NAMED])
        more = f"; and {len(failing) - FAILING_NAMED} more" if len(failing) > FAILING_NAMED else ""
        bind += f"<p class=binding-line>{len(failing)} failing requirement{'' if len(failing) == 1 else 's'}: {shown}{more}.</p>"
    exc = [e for e in res.exposures if e.count]
    if exc:

        def share(k, n):  # 4 of 5000 is 0.08 %, not "0 %"
            x = 100 * k / max(n, 1)
            return f"{x:.0f}" if x >= 1 or x == 0 else f"{x:.2g}"

        items = "".join(
            f"<li><span class=count>{e.count}</span> of {e.n} runs ({share(e.count, e.n)} %): "
            f"{E(e.text)}; worst {_v(e.worst)} {E(e.unit)}</li>"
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


SECTIONS = (
    ("verdict", "Verdict details"),
    ("worst", "Worst runs"),
    ("envelopes", "Envelopes"),
    ("histograms", "Outputs"),
    ("inputs", "Inputs"),
    ("drivers", "What drives the results"),
    ("sensitivity", "Sensitivity"),
    ("statistics", "Statistics"),
    ("reels", "Reel demand"),
    ("appendix", "Appendix: provenance"),
    ("notes", "Notes"),
)


def _toc_html() -> str:
    return "<nav class=toc><b>Contents:</b> " + "".join(f"<a href='#{k}'>{E(t)}</a>" for k, t in SECTIONS) + "</nav>"


@dataclass
class SpecView:
    """What the report needs of the campaign's dispersion spec, read from the manifest (``spec.parsed``,
    ``units``, ``columns.inputs``, written by mc run): the analysis reads the dataset, never the spec layer."""

    base_name: str
    seed: int | None
    dispersed: list  # [(name, dist, components (dicts), columns, extra dict)]
    units: dict

    def input_columns(self) -> list[str]:
        return [c for d in self.dispersed for c in d[3]]

    def input_units(self) -> dict:
        return dict(self.units)


def _spec_of(camp: Campaign) -> SpecView | None:
    """The campaign's dispersion spec as recorded in its manifest (None when the manifest lacks it)."""
    m = camp.manifest
    sp = m.get("spec") if isinstance(m.get("spec"), dict) else {}
    parsed = sp.get("parsed")
    if not isinstance(parsed, dict) or not isinstance(parsed.get("params"), dict):
        return None
    inputs = list(m.get("columns", {}).get("inputs", []) or camp.input_columns)
    units = (m.get("units") or {}).get("summary", {}) if isinstance(m.get("units"), dict) else {}
    names = [k for k, v in parsed["params"].items() if isinstance(v, dict) and v.get("dist") != "fixed"]
    owner = {}
    for c in inputs:  # each input column belongs to the longest parameter name it is, or starts with + '_'
        match = [n for n in names if c == n or c.startswith(n + "_")]
        if match:
            owner.setdefault(max(match, key=len), []).append(c)
    disp = [
        (
            n,
            parsed["params"][n].get("dist", "?"),
            list(parsed["params"][n].get("components", []) or []),
            owner.get(n, []),
            parsed["params"][n],
        )
        for n in names
    ]
    return SpecView(
        base_name=str(parsed.get("base", sp.get("base", "?"))),
        seed=parsed.get("seed"),
        dispersed=disp,
        units={c: units.get(c, "") for c in inputs},
    )


def _spec_comments(text: str) -> dict:
    """Parameter name -> its reason: the comment lines right above its line in [params] and its inline
    comment; a parameter on the line right after another one without its own comment shares that one's."""
    import re

    out, block, in_params, prev = {}, [], False, None
    for line in text.splitlines():
        st = line.strip()
        if st.startswith("["):
            in_params, block, prev = st.startswith("[params]"), [], None
            continue
        if st.startswith("#"):
            block.append(st.lstrip("#").strip())
            prev = None
            continue
        m = re.match(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=", st)
        if m and in_params:
            inline = st.split("#", 1)[1].strip() if "#" in st.split("}")[-1] else ""
            why = " ".join(x for x in block + [inline] if x)
            out[m.group(1)] = why or (out.get(prev, "") if prev else "")
            prev = m.group(1)
        else:
            prev = None
        block = []
    return out


def _dist_cells(d) -> tuple[str, str, str]:
    """(distribution, mean, sigma or bounds) of one SpecView entry (name, dist, components, columns, raw)."""
    _name, dist, comps, _cols, raw = d

    def one(c):
        kind = c.get("dist")
        if kind == "normal":
            mean, sig = float(c.get("mean", math.nan)), float(c.get("sigma", math.nan))
            trunc = [abs(float(c[k]) - mean) / sig for k in ("low", "high") if k in c and sig > 0]
            return (
                "normal" + (f", truncated at {max(trunc):.3g} sigma" if trunc else ""),
                f"{mean:.6g}",
                f"sigma {sig:.4g}",
            )
        if kind == "uniform":
            lo, hi = float(c["low"]), float(c["high"])
            return "uniform", f"{(lo + hi) / 2:.6g}", f"[{lo:.6g}, {hi:.6g}]"
        if kind == "fixed":
            return "fixed", f"{c.get('value')}", "-"
        return str(kind), "-", "-"

    if dist in ("normal", "uniform") and comps:
        random = [
            c for c in comps if not (c.get("dist") == "fixed" or (c.get("dist") == "normal" and not c.get("sigma")))
        ]
        cells = [one(c) for c in (random or comps[:1])]
        kinds = dict.fromkeys(c[0] for c in cells)
        means = list(dict.fromkeys(c[1] for c in cells))
        sig = list(dict.fromkeys(c[2] for c in cells))
        each = f" (each of {len(comps)})" if len(comps) > 1 and len(means) == 1 and len(sig) == 1 else ""
        return " / ".join(kinds) + each, ", ".join(means), ", ".join(sig)
    if dist in ("sphere", "cone"):
        what = (
            "direction uniform on the sphere"
            if dist == "sphere"
            else f"cone, half-angle {float(raw.get('half_angle_deg', 180.0)):g} deg"
        )
        return what, "-", "-"
    return str(dist), "-", "-"


def _dispersion_html(camp: Campaign, spec, inputs_fig: str) -> str:
    m = camp.manifest
    text = m.get("spec", {}).get("text", "") if isinstance(m.get("spec"), dict) else ""
    if spec is None:
        return (
            f"<p class=note>the spec could not be parsed from the manifest: its text is in the "
            f"<a href='#appendix'>appendix</a></p>{inputs_fig}"
        )
    why = _spec_comments(text)
    units = spec.input_units()
    rows = []
    for d in spec.dispersed:
        kind, mean, sig = _dist_cells(d)
        cols = d[3]
        unit = units.get(cols[0], "") if cols else ""
        rows.append(
            f"<tr><td><b>{E(d[0])}</b><br><span class=small>{E(', '.join(cols[:3]))}"
            f"{' ...' if len(cols) > 3 else ''}</span></td><td>{E(kind)}</td><td class=num>{E(mean)}</td>"
            f"<td class=num>{E(sig)}</td><td>{E(unit)}</td><td class=small>{E(why.get(d[0], ''))}</td></tr>"
        )
    return (
        f"<p>{len(spec.dispersed)} dispersed parameters ({len(spec.input_columns())} sampled input columns), "
        f"base case <code>{E(spec.base_name)}</code>; the reasons are the spec's comments.</p>"
        "<table><tr><th>input</th><th>distribution</th><th>mean</th><th>sigma or bounds</th><th>unit</th>"
        f"<th>reason (from the spec)</th></tr>{''.join(rows)}</table>{inputs_fig}"
    )


def _seed_html(camp: Campaign, spec) -> str:
    seed = camp.manifest.get("seed")
    spec_seed = getattr(spec, "seed", None)
    if spec is None:
        src = "the spec could not be read to say where it came from"
    elif spec_seed is None:
        src = (
            "the spec gives none: the default 0 (or <code>mc run --seed 0</code>)"
            if seed == 0
            else "given to <code>mc run --seed</code> (the spec gives none)"
        )
    elif spec_seed == seed:
        src = f"the spec's <code>seed = {spec_seed}</code>"
    else:
        src = (
            f"given to <code>mc run --seed</code> (e.g. by <code>make dispersion</code> from "
            f"<code>pipelines/dispersion.toml</code> <code>run.seed</code>), overriding the spec's "
            f"<code>seed = {spec_seed}</code>"
        )
    return (
        f"<p>Seed <b>{E(str(seed))}</b> (the one the samples were drawn with, recorded by mc run in "
        f"<code>manifest.json</code>): {src}.</p>"
    )


def _stats_html(res: CheckResult, camp: Campaign, coverage: list | None, conv_figs: str, spec) -> str:
    from .stats import coverage_ok

    design = res.design or "?"
    parts = []
    if design == "random":
        parts.append(
            "<p><b>The verdict's campaign is random (i.i.d. runs)</b>: the Clopper-Pearson bound holds as it is.</p>"
        )
    elif design == "lhs" and coverage:
        ok = coverage_ok(coverage, res.confidence)
        rows = "".join(
            f"<tr><td>{E(r['kind'])}</td><td class=num>{100 * r['rate']:g} %</td><td class=num>{r['n']}</td>"
            f"<td class=num>{r['reps']}</td><td class=num>{100 * r['coverage']:.1f} % &plusmn; "
            f"{100 * r['se']:.1f}</td><td class=num>{r['var_ratio']:.2f}</td></tr>"
            for r in coverage
        )
        verdict = (
            "<b>a simulation shows that Clopper-Pearson keeps its coverage under LHS</b> for this kind of output"
            if ok
            else "<b>the simulation does NOT confirm Clopper-Pearson's coverage under LHS</b>: "
            "the verdict's confidence is not established for this design"
        )
        parts.append(
            f"<p>The campaign is a <b>Latin hypercube</b> (runs are not independent): {verdict}. Failure indicators "
            f"are thresholds of smooth functions of the inputs; the simulation draws campaigns of the same n with the "
            f"same design, an additive and an interaction (corner) threshold output of known failure rate, and "
            f"counts how often the {res.confidence:.0%} upper bound covers the true rate. Stratification does not "
            f"inflate the variance of the failure count (ratio to the binomial's &le; 1 up to noise; Owen 1997: "
            f"Var_LHS &le; n/(n-1) Var_iid for any square-integrable output), so the bound stays conservative.</p>"
            f"<table><tr><th>output kind</th><th>true rate</th><th>n</th><th>campaigns</th><th>coverage</th>"
            f"<th>var(k) / binomial</th></tr>{rows}</table>"
        )
    else:
        parts.append(
            f"<p class=fail>Design <b>{E(design)}</b>: the Clopper-Pearson bound assumes independent runs "
            f"and is not validated for this design here; read the verdict with care.</p>"
        )
    parts.append(_seed_html(camp, spec))
    parts.append(conv_figs or "<p class=note>convergence not drawn (fewer than 2 runs)</p>")
    return "".join(parts)


def _effects_cells(effects, o, inp) -> str:
    e = effects.get(o) if effects else None
    if e is None:
        return "<td>-</td>"
    row = e.table[e.table["input"] == inp]
    if row.empty:
        return "<td>-</td>"
    r = row.iloc[0]
    return f"<td class=num>{r['effect']:+.3g} [{r['lo']:+.3g}, {r['hi']:+.3g}]</td>"


def _questions_html(sens) -> str:
    """The sensitivity section's opening: one ranked table per question (what spreads the working
    deployments; what makes a deployment fail), each row with its interval, method and sample size, and a
    plain sentence for the top two inputs."""
    from mc.outputs import label_of

    q = sens.questions()
    parts = []
    sp, fl = q["spread"], q["failure"]
    parts.append("<h3>What spreads the working deployments?</h3>")
    if len(sp["rows"]):
        parts.append("<ul>" + "".join(f"<li>{E(x)}</li>" for x in sp["sentences"]) + "</ul>")
        rows = "".join(
            f"<tr><td>{E(label_of(r['output']))}</td><td class=num>{r['rank']}</td><td>{E(input_label(r['input']))}</td>"
            f"<td class=num>{r['index']:.3f} [{r['lo']:.3f}, {r['hi']:.3f}]</td><td>{E(sp['method'])}</td>"
            f"<td class=num>{r['runs']}</td></tr>"
            for _, r in sp["rows"].iterrows()
        )
        parts.append(
            "<table><tr><th>output</th><th>rank</th><th>input</th><th>share of the variance it explains alone "
            f"[{sens.confidence:.0%} CI]</th><th>method</th><th>runs</th></tr>{rows}</table>"
            f"<p class=small>{E(sens.regime_rule)}.</p>"
        )
    else:
        parts.append("<p class=note>no given-data indices (too few clean runs)</p>")
    parts.append("<h3>What makes a deployment fail?</h3>")
    parts.append("<ul>" + "".join(f"<li>{E(x)}</li>" for x in fl["sentences"]) + "</ul>")
    if len(fl["rows"]):
        rows = "".join(
            f"<tr><td>{E(r['target'])}</td><td class=num>{r['rank']}</td><td>"
            + (f"<b>{E(input_label(r['input']))}</b>" if r["significant"] else E(input_label(r["input"])))
            + f"</td><td class=num>{r['index']:.3f} [{r['lo']:.3f}, {r['hi']:.3f}]</td><td class=num>{r['p']:.2g}</td>"
            f"<td>{E(fl['method'])}</td><td class=num>{r['events']} of {r['runs']}</td></tr>"
            for _, r in fl["rows"].iterrows()
        )
        parts.append(
            "<table><tr><th>target runs</th><th>rank</th><th>input</th><th>KS distance [CI]</th><th>p</th>"
            f"<th>method</th><th>runs in the target</th></tr>{rows}</table><p class=small>KS distance: between "
            "the input's distribution in the target runs and in the others (0: the same, 1: disjoint); <b>bold</b>: "
            "p below 0.05 / the number of inputs. Details: <a href='#drivers'>What drives the results</a>.</p>"
        )
    return "".join(parts)


def _failure_html(sens, top: int = 6) -> str:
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
            parts.append(f"<p><b>{E(e['target'])}</b>: {E(e['note'])}.</p>")
            continue
        rows = "".join(
            f"<tr><td>{'<b>' if r['significant'] else ''}{E(input_label(r['input']))}{'</b>' if r['significant'] else ''}</td>"
            f"<td class=num>{r['ks']:.3f} [{r['ks_lo']:.3f}, {r['ks_hi']:.3f}]</td><td class=num>{r['p']:.2g}</td></tr>"
            for _, r in e["table"].head(top).iterrows()
        )
        parts.append(
            f"<details{' open' if e['kind'] == 'failure' else ''}><summary><b>{E(e['target'])}</b>; "
            f"n = {e['n']} runs, {e['n_event']} in the target</summary><table><tr><th>input</th>"
            f"<th>KS distance [CI]</th><th>p</th></tr>{rows}</table></details>"
        )
    return "".join(parts)


def _regime_html(rp) -> str:
    if rp is None:
        return "<p class=note>regime prediction not computed (no regime column, or one regime only)</p>"
    rows = "".join(
        f"<tr><td>{E(input_label(r['input']))}</td><td class=num>{r['auc']:.3f}</td><td class=num>{r['p']:.2g}</td></tr>"
        for _, r in rp.table.head(6).iterrows()
    )
    cls = "fail" if abs(rp.cv_auc - 0.5) < 0.1 else ""
    return (
        f"<h3>Which inputs predict the stick-slip regime?</h3><p class='{cls}'>{E(rp.verdict)}</p>"
        f"<p class=small>Stick-slip in {share_text(int(round(rp.share * rp.n)), rp.n)} of {rp.n} completed runs. AUC of each input alone "
        f"(Mann-Whitney U / (n1 n0)); linear score: least squares on all inputs, 5-fold cross-validated.</p>"
        f"<table><tr><th>input</th><th>AUC</th><th>p</th></tr>{rows}</table>"
    )


REPORT_MANIFEST = ".mc-report.json"
"""The report's own manifest in its --out folder: the files it wrote (name -> sha256)."""


def make_report(
    campaign_dir,
    out_dir,
    requirements_path=None,
    *,
    nominal=None,
    max_failure_rate: float | None = None,
    confidence: float | None = None,
    success: float | None = None,
    n_boot: int | None = None,
    memory_budget_mb: float = 512.0,
    n_worst: int = 10,
    campaign_arg: str | None = None,
    log=None,
    allow_incomplete: bool = False,
) -> ReportResult:
    """Write ``out_dir/index.html`` and its PNGs.

    The --out folder belongs to the report (:class:`mc.paths.OwnedDir`): it must be new, empty, or
    hold an earlier report's manifest.  The new files are written into a staging folder and moved in
    only when the report is complete; the earlier report's files that are not written again are
    deleted, and nothing that the report's manifest does not list is ever deleted or replaced.  A
    failed report leaves the earlier one intact, and no new folder behind.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder (``runs/NAME``).
    out_dir : str or Path
        The report's folder (``reports/NAME``).
    requirements_path : str or Path, optional
        Requirements TOML (default ``pipelines/requirements.toml``).
    nominal : str or Path, optional
        A nominal history parquet (run_id -1) to overlay (default: the campaign's ``nominal.parquet``).
    max_failure_rate : float, optional
        Allowed failure rate of the verdict (0..1); default the requirements' [acceptance] (mc.check).
    confidence : float, optional
        Confidence of the verdict's Clopper-Pearson bound and of the intervals (0..1); the same default.
    success : float, optional
        The level as a success probability (1 - max_failure_rate).
    n_boot : int, optional
        Bootstrap resamples of the sensitivity intervals (default 200).
    memory_budget_mb : float
        Memory budget of the streamed envelopes in MiB.
    n_worst : int
        Rows of the worst-runs table.
    campaign_arg : str, optional
        The campaign as the user named it, for the printed ``mc rerun`` commands (default ``campaign_dir``).
    log : callable, optional
        ``log(str)`` for progress lines (default: this module's logger, level INFO).
    allow_incomplete : bool
        Judge an incomplete campaign on the runs done (without it such a verdict is never PASS).

    Returns
    -------
    ReportResult
        The index file, the figures, the check result, the notes and the wall time in s.

    Raises
    ------
    mc.errors.McError
        Bad input (one line); nothing is written.
    """
    owned = OwnedDir(out_dir, REPORT_MANIFEST, owner="mc report")
    owned.check()  # before any work, and before anything is created:
    load_requirements(requirements_path)  # bad inputs leave --out untouched
    load_campaign(campaign_dir)
    args = _ReportArgs(
        nominal=nominal,
        max_failure_rate=max_failure_rate,
        confidence=confidence,
        success=success,
        n_boot=n_boot,
        memory_budget_mb=memory_budget_mb,
        n_worst=n_worst,
        campaign_arg=campaign_arg,
        log=log,
        allow_incomplete=allow_incomplete,
    )
    try:
        with owned as stage:
            return _render_report(campaign_dir, Path(out_dir), stage, requirements_path, args)
    except OSError as exc:  # a full or read-only disk while writing: one line, the old report kept
        raise PathError(f"{out_dir}: cannot write the report: {os_reason(exc)}") from None


_WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO)
"""OS errors of writing a file that no report can be made despite (full or read-only disk)."""


@dataclass(frozen=True)
class _ReportArgs:
    """The keyword options of :func:`make_report` (see there)."""

    nominal: Any = None
    max_failure_rate: float | None = None
    confidence: float | None = None
    success: float | None = None
    n_boot: int | None = None
    memory_budget_mb: float = 512.0
    n_worst: int = 10
    campaign_arg: str | None = None
    log: Any = None
    allow_incomplete: bool = False


@dataclass(frozen=True)
class _Report:
    """What every section of one report reads; ``notes`` grows as sections fail or say something."""

    camp: Campaign
    reqs: Requirements
    res: CheckResult
    stage: Path  # where the files are written
    out: Path  # their final folder
    arg: str  # the campaign as named in the rerun commands
    max_failure_rate: float
    confidence: float
    n_boot: int
    notes: list
    spec: Any = None
    units: dict = field(default_factory=dict)

    def figs(self, what: str, fn, *a, **kw) -> list:
        """``fn(*a, **kw)``, the figures it drew; one broken figure must not lose the whole report."""
        from . import plots

        try:
            return fn(*a, **kw)
        except OSError as exc:
            if exc.errno in _WRITE_ERRNOS:  # the disk, not the figure: no report with figures missing
                raise
            self.notes.append(f"figure {what} failed: {type(exc).__name__}: {exc}".splitlines()[0])
            plots.plt.close("all")
            return []
        except Exception as exc:  # noqa: BLE001
            self.notes.append(f"figure {what} failed: {type(exc).__name__}: {exc}".splitlines()[0])
            plots.plt.close("all")
            return []


@dataclass
class _Figures:
    """The report's figures (lists of (file, caption)) and what was found drawing them."""

    env: list
    hist: list
    inputs: list
    effects: list
    flat: list  # outputs with one value in every run (no histogram)
    drv: Any = None  # drivers (None: not computed)
    drivers: list = field(default_factory=list)
    sens: list = field(default_factory=list)
    scatter: list = field(default_factory=list)

    @property
    def prcc_ok(self) -> bool:
        return self.drv.prcc_ok if self.drv is not None else True

    def images(self) -> list:
        return [
            f for f, _ in self.env + self.hist + self.inputs + self.effects + self.drivers + self.sens + self.scatter
        ]


def _render_report(campaign_dir, out: Path, stage: Path, requirements_path, a: _ReportArgs) -> ReportResult:
    """The report's files, written into ``stage`` (their final folder is ``out``)."""
    from .sensitivity import DEFAULT_N_BOOT

    t0 = time.perf_counter()
    log = a.log or logging.getLogger(__name__).info
    camp = load_campaign(campaign_dir)
    reqs = for_campaign(load_requirements(requirements_path), camp)  # case.X / nominal.X: this campaign's
    res = evaluate(camp, reqs, a.max_failure_rate, a.confidence, success=a.success, allow_incomplete=a.allow_incomplete)
    if res.incomplete:
        log(incomplete_banner(res))
    worst, what = worst_runs(camp, reqs, a.n_worst, res)
    arg = a.campaign_arg or str(campaign_dir)
    rerun = {
        int(r): (
            f"mc rerun {shlex.quote(arg)} --run {int(r)} --out {shlex.quote(str(out / f'rerun-{int(r)}.parquet'))}"
        )
        for r in camp.summary["run_id"]
    }
    phases = {"load+check": time.perf_counter() - t0}
    tp = time.perf_counter()
    spec = _spec_of(camp)
    r = _Report(
        camp=camp,
        reqs=reqs,
        res=res,
        stage=stage,
        out=out,
        arg=arg,
        max_failure_rate=res.max_failure_rate,
        confidence=res.confidence,
        n_boot=DEFAULT_N_BOOT if a.n_boot is None else a.n_boot,
        notes=[],
        spec=spec,
        units=spec.input_units() if spec is not None else {},
    )
    sens, effects, regime = _analyse(r)
    phases["sensitivity"], tp = time.perf_counter() - tp, time.perf_counter()
    envs, nom_note, ok_worst, failed_ids = _envelopes(r, a.nominal, a.memory_budget_mb)
    phases["nominal+envelopes"], tp = time.perf_counter() - tp, time.perf_counter()
    f = _output_figures(r, envs, ok_worst, failed_ids, effects)
    _driver_figures(r, f, sens)
    phases["figures"], tp = time.perf_counter() - tp, time.perf_counter()
    coverage, conv_figs = _statistics(r)
    phases["statistics"] = time.perf_counter() - tp
    images = f.images() + [x for x, _ in conv_figs]
    doc = (
        _head_html(r, rerun, worst, what)
        + _body_html(r, f, nom_note, regime, sens, effects)
        + _tail_html(r, coverage, conv_figs)
    )
    index = out / "index.html"
    (stage / "index.html").write_text(doc, encoding="utf-8")
    wall = time.perf_counter() - t0
    log(
        f"wrote {index} ({len(images)} figures, {wall:.1f} s: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in phases.items())
        + f"); verdict {res.verdict}"
    )
    return ReportResult(index=index, images=images, check=res, notes=r.notes, wall_s=wall)


def _analyse(r: _Report) -> tuple:
    """(sensitivity, effect sizes, regime prediction) of the campaign; a failure becomes a note."""
    from .sensitivity import effect_sizes, regime_prediction, sensitivity

    failed = np.zeros(r.camp.n, bool)
    for c in r.reqs.criteria:
        failed |= ~c.passes(r.camp.summary)
    try:
        sens = sensitivity(r.camp, n_boot=r.n_boot, confidence=r.confidence, failed=failed, requirements=r.reqs)
    except Exception as exc:  # noqa: BLE001 - report what we can
        sens, _ = None, r.notes.append(f"sensitivity failed: {exc}")
    try:
        effects = effect_sizes(r.camp, confidence=r.confidence)
        regime = regime_prediction(r.camp)
    except Exception as exc:  # noqa: BLE001
        effects, regime = {}, None
        r.notes.append(f"effect sizes failed: {type(exc).__name__}: {exc}".splitlines()[0])
    return sens, effects, regime


def _envelopes(r: _Report, nominal, memory_budget_mb: float) -> tuple:
    """(envelopes, the nominal's note, the worst completed runs traced, the failed runs' ids)."""
    from . import plots

    camp = r.camp
    nom_df, nom_note = load_nominal(nominal, camp)
    r.notes.append(nom_note)
    mm, _ = r.res.min_margin  # the worst completed runs (smallest margin over all criteria) get traces
    okm = np.where(camp.ok & np.isfinite(mm), mm, np.inf)
    pick = np.argsort(okm, kind="stable")[: plots.MAX_WORST_TRACES]
    ok_worst = [int(camp.summary["run_id"].iloc[i]) for i in pick if np.isfinite(okm[i])]
    failed_ids = camp.summary["run_id"].to_numpy()[~camp.ok]
    envs = compute_envelopes(
        camp,
        highlight_ids=np.asarray(ok_worst, np.int64),
        nominal=nom_df,
        memory_budget_mb=memory_budget_mb,
        max_failed_traces=plots.MAX_WORST_TRACES,
    )
    if not envs:
        r.notes.append("no histories: envelopes skipped")
    return envs, nom_note, ok_worst, failed_ids


def _output_figures(r: _Report, envs, ok_worst: list, failed_ids, effects) -> _Figures:
    """Envelopes, histograms and ECDFs of the outputs, the inputs' histograms and the effect sizes."""
    from . import plots
    from .check import WHOLE_RUN_OF

    camp = r.camp
    ts_col = pd.to_numeric(camp.summary.get("t_settle_s", pd.Series(dtype=float)), errors="coerce")
    t_settle = float(ts_col.median()) if ts_col.notna().any() else None
    base = camp.manifest.get("base_case") if isinstance(camp.manifest.get("base_case"), dict) else {}
    t_min = base.get("T_min_N") if isinstance(base.get("T_min_N"), (int, float)) else None
    nom_summary = (
        (camp.manifest.get("nominal") or {}).get("summary") if isinstance(camp.manifest.get("nominal"), dict) else None
    )
    env_figs = r.figs(
        "envelopes",
        plots.plot_envelopes,
        envs,
        r.stage,
        camp.omega_orb(),
        failed_ids=failed_ids,
        worst_ids=ok_worst,
        reqs=r.reqs,
        t_settle=t_settle,
        t_min=t_min,
    )
    flat: list[str] = []
    extra = (
        "tension_max_N",
        "tension_min_after_deploy_N",
        "slack_events_total",
        "stickslip_duration_s",
        "reel_restarts",
        "omega_final_rel",
        *(w for w, _ in WHOLE_RUN_OF.values()),
        "wall_s",
    )
    hist_figs = r.figs(
        "histograms",
        plots.plot_histograms,
        camp.summary,
        camp.ok,
        r.reqs,
        r.stage,
        extra=tuple(dict.fromkeys(extra)),
        nominal=nom_summary,
        flat=flat,
        t_min=t_min,
    )
    input_figs = r.figs("inputs", plots.plot_inputs, camp.summary, camp.input_columns, r.units, r.stage)
    effect_figs = r.figs("effects", plots.plot_effects, effects or {}, r.stage)
    return _Figures(env=env_figs, hist=hist_figs, inputs=input_figs, effects=effect_figs, flat=flat)


def _driver_figures(r: _Report, f: _Figures, sens) -> None:
    """What drives the results (into ``f``): the drivers, the tornado and Sobol plots, the scatter."""
    from . import plots
    from .drivers import drivers

    camp = r.camp
    try:
        f.drv = drivers(camp)
        f.drivers = r.figs("drivers", plots.plot_drivers, f.drv, r.stage)
    except Exception as exc:  # noqa: BLE001 - report what we can
        f.drv, f.drivers = None, []
        r.notes.append(f"drivers failed: {type(exc).__name__}: {exc}".splitlines()[0])
    if sens is None:
        return
    for o, t in sens.tables.items():
        f.sens += r.figs(
            f"tornado {o}", plots.plot_tornado, t, o, r.stage, confidence=r.confidence, show_prcc=f.prcc_ok
        )
    for o, t in sens.sobol.items():
        st = (sens.sobol_check.get(o) or {}).get("status", "")
        f.sens += r.figs(f"Sobol {o}", plots.plot_sobol, t, o, r.stage, status=st)
    spin = [c for c in r.reqs.criteria if "omega_final" in c.columns]
    bands = spin[0].thresholds() if spin else []
    passed = np.ones(camp.n, bool)
    for c in r.reqs.criteria:
        passed &= c.passes(camp.summary)
    f.scatter = r.figs(
        "scatter",
        plots.plot_scatter,
        camp.summary,
        camp.ok,
        sens.ranking("omega_final")[:6],
        r.stage,
        output="omega_final",
        bands=bands,
        passed=passed,
        units=r.units,
    )


def _statistics(r: _Report) -> tuple:
    """(the simulated Clopper-Pearson coverage of an LHS design or None, the convergence figures)."""
    from . import plots
    from .stats import Convergence, cp_coverage

    camp, res = r.camp, r.res
    coverage = None
    if res.design == "lhs":
        coverage = cp_coverage(
            min(camp.n, 5000),
            "lhs",
            confidence=r.confidence,
            rates=tuple(sorted({r.max_failure_rate, 0.5 * r.max_failure_rate})),
            reps=300,
        )
    fail_any = np.zeros(camp.n, bool)
    for c in r.reqs.criteria:
        fail_any |= ~c.passes(camp.summary)
    graded = {m.name: res.margins[m.name].to_numpy(float) for m in res.margin_table if m.graded}
    conv = Convergence(fail_any, graded, allowed=r.max_failure_rate, confidence=r.confidence) if camp.n >= 2 else None
    return coverage, r.figs("convergence", plots.plot_convergence, conv, r.stage)


def _head_html(r: _Report, rerun: dict, worst, what: str) -> str:
    """From the title to the worst runs: the first screen (verdict, margins), the contents, the details."""
    from .requirements import MARGIN_NORMALISATION

    camp, res, reqs = r.camp, r.res, r.reqs
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{E(camp.name)}: dispersion report ({res.verdict})</title>
<meta name="viewport" content="width=device-width, initial-scale=1"><style>{CSS}</style></head>
<body>
<h1>Dispersion report: {E(camp.name)} <span class=note>({camp.n} runs, design {E(res.design)}, seed {E(str(res.seed))};
requirements <code>{E(reqs.path)}</code>; <a href="#appendix">provenance</a>)</span></h1>
{_incomplete_html(res)}{_first_screen_html(res, rerun)}
{_toc_html()}
<h2 id="verdict">Verdict details</h2>
{_verdict_html(res)}
<p id="margins-def" class=small><b>Margins.</b> {E(MARGIN_NORMALISATION)} Per run in <code>mc check --json</code>
(<code>margins</code>) and in Python (<code>mc.check(...).margins</code>).</p>
<h2 id="worst">Worst runs</h2>
{_worst_html(worst, what, camp, r.arg, r.out, reqs)}
"""


def _body_html(r: _Report, f: _Figures, nom_note: str, regime, sens, effects) -> str:
    """The figures' sections: envelopes, outputs, inputs, drivers and sensitivity."""
    from .drivers import drivers_html

    camp = r.camp
    tau_note = (
        f"omega_orb = {camp.omega_orb():.5g} 1/s (altitude {camp.altitude_m() / 1e3:g} km); "
        f"tau = omega_orb t on the top axis."
    )
    flat_html = (
        (
            "<p class=small>No histogram (one value in every run):</p><ul class=stat>"
            + "".join(f"<li>{E(x)}</li>" for x in f.flat)
            + "</ul>"
        )
        if f.flat
        else ""
    )
    drv = f.drv
    return f"""<h2 id="envelopes">Envelopes</h2>
<p class=small>{E(tau_note)} {E(nom_note)}.</p>
{_figs(f.env) if f.env else "<p class=note>no histories in this campaign</p>"}
<h2 id="histograms">Outputs: histograms and ECDFs</h2>
<p class=small>Completed runs only; requirement limits red dashed, limits that do not apply to an output red
dotted, the nominal run's value black dotted.</p>
{_figs(f.hist)}
{flat_html}
<h2 id="inputs">Inputs: the dispersions</h2>
{_dispersion_html(camp, r.spec, _figs(f.inputs))}
{_figs(f.effects)}
<h2 id="drivers">What drives the results</h2>
{_failure_html(sens)}
{_regime_html(regime)}
{drivers_html(drv, _figs(f.drivers), E) if drv is not None else "<p class=note>not computed</p>"}
<h2 id="sensitivity">Sensitivity</h2>
{_sens_html(sens, f.sens, prcc_ok=f.prcc_ok, rule=drv.rule if drv is not None else "", effects=effects)}
{_figs(f.scatter)}
"""


def _tail_html(r: _Report, coverage, conv_figs: list) -> str:
    """Statistics, reel demand, the provenance appendix and the notes."""
    camp = r.camp
    return f"""<h2 id="statistics">Statistics: design, seed, convergence</h2>
{_stats_html(r.res, camp, coverage, _figs(conv_figs), r.spec)}
<h2 id="reels">Reel demand</h2>
{_reel_html(camp, r.reqs)}
<h2 id="appendix">Appendix: provenance</h2>
<p class=note>tether-mc Monte Carlo campaign of the deployment of the rotating triangular tethered formation.
Generated {E(time.strftime("%Y-%m-%d %H:%M:%S"))} by <code>mc report</code> ({r.n_boot} bootstrap resamples).</p>
{_identity_html(camp)}
{_base_case_html(camp)}
<h2 id="notes">Notes</h2>
<ul>{"".join(f"<li>{E(n)}</li>" for n in r.notes)}</ul>
</body></html>
"""
