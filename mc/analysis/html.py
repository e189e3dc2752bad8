"""``mc report CAMPAIGN --out reports/NAME``: a self-contained index.html (inline CSS, no
external resources, no scripts) with its PNG figures beside it."""
from __future__ import annotations

import html
import json
import logging
import math
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from mc.outputs import label_of
from mc.paths import OwnedDir

from .check import CheckResult, evaluate, incomplete_banner
from .dataset import Campaign, load_campaign
from .envelopes import compute_envelopes, load_nominal
from .requirements import Requirements, load_requirements

__all__ = ["ReportResult", "make_report", "worst_runs"]

E = html.escape
CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:24px auto;max-width:1100px;
color:#222;line-height:1.4;padding:0 12px}
h1{font-size:1.5em;margin-bottom:.2em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0;font-size:.86em} th,td{border:1px solid #ddd;padding:3px 7px}
th{background:#f3f3f3;text-align:left} td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
tr.fail td{background:#fdecea} tr.pass td{background:#edf7ed} tr.overall td{font-weight:600}
.verdict{display:inline-block;padding:6px 14px;border-radius:4px;font-weight:700;font-size:1.2em;color:#fff}
.verdict.PASS{background:#2e7d32} .verdict.FAIL{background:#c62828} .verdict.INCONCLUSIVE{background:#ef6c00}
.banner{background:#fff3e0;border:2px solid #ef6c00;padding:8px 12px;font-weight:600}
figure{margin:1em 0} figure img{max-width:100%;border:1px solid #eee} figcaption{font-size:.85em;color:#555}
pre{background:#f7f7f7;padding:8px;overflow-x:auto;font-size:.8em} code{font-size:.9em}
.note{color:#666;font-size:.85em} .small{font-size:.8em}
"""


@dataclass
class ReportResult:
    index: Path
    images: list[str]
    check: CheckResult
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def worst_runs(camp: Campaign, reqs: Requirements, n: int = 10) -> tuple[pd.DataFrame, str]:
    """Failed runs first, then the lowest margin on the spin requirement (the criterion on
    omega_final; else the smallest margin over all criteria).  Returns (rows, what)."""
    df = camp.summary
    spin = [c for c in reqs.criteria if "omega_final" in c.columns]
    if spin:
        margin = spin[0].margin(df)
        what = f"margin on {spin[0].name} ({spin[0].label})"
    else:
        margins = np.column_stack([c.margin(df) for c in reqs.criteria])
        with np.errstate(all="ignore"):
            margin = np.where(np.isnan(margins).all(axis=1), np.nan, np.nanmin(np.nan_to_num(margins, nan=np.inf), axis=1))
        what = "smallest normalised margin over all criteria"
    key = np.where(camp.ok, np.nan_to_num(margin, nan=-np.inf), -np.inf)
    order = np.lexsort((df["run_id"].to_numpy(), key))  # failed (-inf) first, then lowest margin
    rows = df.iloc[order[:n]].copy()
    rows.insert(1, "margin", margin[order[:n]])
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


def _verdict_html(res: CheckResult) -> str:
    v = res.verdict
    rows = []
    for c in res.criteria + [res.overall]:
        cls = "overall " if c.name == "overall" else ""
        cls += {"PASS": "pass", "FAIL": "fail"}.get(c.verdict, "")  # this criterion alone
        rows.append(f"<tr class='{cls}'><td>{E(c.name)}</td><td>{E(c.label)}</td><td class=num>{c.k}</td>"
                    f"<td class=num>{c.n}</td><td class=num>{_pct(c.rate)}</td><td class=num>{_pct(c.lower)}</td>"
                    f"<td class=num>{_pct(c.upper)}</td><td>{E(c.verdict)}</td>"
                    f"<td class=num>{c.runs_needed if c.runs_needed is not None else '-'}</td>"
                    f"<td class=small>{E(c.reason)}</td></tr>")
    tol = "".join(f"<li>{E(t.text)}</li>" for t in res.tolerances)
    o = res.overall
    if v == "PASS":
        why = f"upper bound <b>{_pct(o.upper)}</b> &lt; allowed <b>{_pct(res.max_failure_rate)}</b>"
    elif v == "FAIL":
        why = f"lower bound <b>{_pct(o.lower)}</b> &gt; allowed <b>{_pct(res.max_failure_rate)}</b>"
    else:
        why = (f"bounds [{_pct(o.lower)}, {_pct(o.upper)}] contain the allowed <b>{_pct(res.max_failure_rate)}</b>: "
               f"<b>{res.runs_to_pass}</b> further clean runs would make it a PASS, "
               f"{res.failures_to_fail} further failures a FAIL")
    return (f"<p><span class='verdict {v}'>{v}</span> overall {o.k} failing of {o.n} runs; {why} at "
            f"{res.confidence:.0%} confidence (one-sided Clopper-Pearson; PASS: upper bound below the allowed rate, "
            f"FAIL: lower bound above it, else INCONCLUSIVE; failed integrations count as failures of every "
            f"criterion).</p>"
            f"<table><tr><th>criterion</th><th>requirement</th><th>k</th><th>n</th><th>rate</th>"
            f"<th>lower {res.confidence:.0%}</th><th>upper {res.confidence:.0%}</th><th>verdict</th>"
            f"<th>runs for {_pct(res.max_failure_rate)} at k=0</th>"
            f"<th>reason</th></tr>{''.join(rows)}</table>"
            + (f"<p>Distribution-free tolerance bounds (order statistics):</p><ul>{tol}</ul>" if tol else ""))


def _incomplete_html(res: CheckResult) -> str:
    """The banner at the top of the report of an incomplete campaign (empty otherwise)."""
    return f"<p class=banner>{E(incomplete_banner(res))}</p>\n" if res.incomplete else ""


def _identity_html(camp: Campaign) -> str:
    m = camp.manifest
    sw = m["software"]
    keys = [("campaign", str(camp.path)), ("runs (summary rows)", camp.n), ("n (manifest)", m["n"]),
            ("design", m["design"]), ("seed", m["seed"]), ("base case", m["base_case"]["name"]),
            ("chunk size", m["chunk_size"]), ("package version", sw["mc"]),
            ("git revision", (sw["git_revision"] or "unknown") + (" (dirty tree)" if sw["git_dirty"] else "")),
            ("completed runs", int(camp.ok.sum())), ("failed runs", int((~camp.ok).sum())),
            ("history files", len(camp.history_files))]
    rows = "".join(f"<tr><th>{E(k)}</th><td>{_fmt(v) if not isinstance(v, str) else E(v)}</td></tr>" for k, v in keys)
    vers = {k: v for k, v in sw.items() if k not in ("git_revision", "git_dirty")}
    vtxt = ", ".join(f"{E(str(k))} {E(str(v))}" for k, v in vers.items())
    chunks = m["chunks"]
    ch = "".join(f"<tr><td>{E(c['summary']['file'])}</td><td class=num>{_fmt(c['rows'])}</td>"
                 f"<td><code>{E(c['summary']['sha256'][:16])}</code></td></tr>" for c in chunks[:50])
    more = f"<p class=note>... and {len(chunks) - 50} more chunks</p>" if len(chunks) > 50 else ""
    spec = m["spec"]["text"]
    return (f"<table>{rows}<tr><th>versions</th><td class=small>{vtxt}</td></tr></table>"
            f"<details><summary>dispersion spec</summary><pre>{E(spec)}</pre></details>"
            + (f"<details><summary>summary chunks ({len(chunks)})</summary><table><tr><th>file</th><th>rows</th>"
               f"<th>sha256</th></tr>{ch}</table>{more}</details>" if chunks else ""))


def _figs(items) -> str:
    return "".join(f"<figure><img src='{E(f)}' alt='{E(cap)}'><figcaption>{E(cap)}</figcaption></figure>"
                   for f, cap in items)


WORST_OUTPUTS = ("omega_final", "alpha_max_deg", "alpha_prev_dev_max_deg", "tension_max_N", "slack_events_total",
                 "stickslip_duration_s")
"""Key outputs shown for each worst run (the inputs are folded away below them)."""


def _worst_html(rows: pd.DataFrame, what: str, camp: Campaign, campaign_arg: str, out_dir: Path,
                reqs: Requirements | None = None) -> str:
    outs = [c for c in WORST_OUTPUTS if c in rows]
    head = ("<th>rerun</th><th>run_id</th><th>failing criteria</th><th>margin</th>"
            + "".join(f"<th>{E(label_of(c))}</th>" for c in outs))
    body, inputs = [], []
    ins = [c for c in camp.input_columns if c in rows]
    for _, r in rows.iterrows():
        rid = int(r["run_id"])
        cmd = (f"mc rerun {shlex.quote(campaign_arg)} --run {rid} "
               f"--out {shlex.quote(str(out_dir / f'rerun-{rid}.parquet'))}")
        one = rows.loc[[_]]
        failing = [c.name for c in (reqs.criteria if reqs is not None else []) if not bool(c.passes(one)[0])]
        if int(r.get("status", 0) or 0) != 0:
            failing = [f"status {int(r['status'])}: {r.get('fail_reason', '')}"] + [f for f in failing if f != "completed"]
        cls = "fail" if failing else ""
        cells = "".join(f"<td class=num>{_fmt(r[c])}</td>" for c in outs)
        body.append(f"<tr class='{cls}'><td><code>{E(cmd)}</code></td><td class=num>{rid}</td>"
                    f"<td>{E(', '.join(failing) or 'none')}</td><td class=num>{_fmt(r['margin'])}</td>{cells}</tr>")
        inputs.append(f"<tr><td class=num>{rid}</td>" + "".join(f"<td class=num>{_fmt(r[c])}</td>" for c in ins) + "</tr>")
    ihead = "<th>run_id</th>" + "".join(f"<th>{E(c)}</th>" for c in ins)
    return (f"<p>Failed runs first, then the lowest {E(what)} (normalised: &gt; 0 passes). Rerun a run with the "
            f"command in the first column (full time history to Parquet).</p>"
            f"<div style='overflow-x:auto'><table><tr>{head}</tr>{''.join(body)}</table></div>"
            f"<details><summary>their dispersed inputs ({len(ins)} columns)</summary><div style='overflow-x:auto'>"
            f"<table><tr>{ihead}</tr>{''.join(inputs)}</table></div></details>")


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
        mark = (f"<b>differs</b> (paper: {E(json.dumps(r.get('paper')))})" if differs
                else ("as in the paper" if r.get("in_paper") else "not in Tables 1-2"))
        row = (f"<tr class='{'fail' if differs else ''}'><td>{E(str(r.get('name')))}</td>"
               f"<td class=num>{E(json.dumps(r.get('value')))}</td><td>{E(str(r.get('unit', '')))}</td>"
               f"<td>{mark}</td><td class=small>{E(str(r.get('source', '')))}</td></tr>")
        rows.append(row)
        if differs:
            diff.append(row)
    head = "<tr><th>parameter</th><th>value</th><th>unit</th><th>vs paper</th><th>source</th></tr>"
    return (f"<p>Base case <b>{E(str(base.get('name', '?')))}</b>: {len(diff)} parameter(s) differ from the paper's "
            f"Tables 1-2 (case <code>paper_table</code>)" + (":" if diff else ".") + "</p>"
            + (f"<table>{head}{''.join(diff)}</table>" if diff else "")
            + f"<details><summary>all {len(rows)} parameters</summary><table>{head}{''.join(rows)}</table></details>")


REEL_LIMIT_PARAMS = ("reel_force_limit_N", "reel_power_limit_W")
"""Mechanism limits a requirements file may set in [parameters]; runs whose reel demand exceeds them are
flagged in the report (informative: not a pass/fail criterion unless a [[check]] says so)."""


def _reel_html(camp: Campaign, reqs: Requirements) -> str:
    df = camp.summary[camp.ok]
    cols = {"push": [f"reel_push_max_{k}_N" for k in (1, 2, 3)], "brake": [f"reel_brake_max_{k}_N" for k in (1, 2, 3)],
            "rate": [f"reel_rate_max_{k}_mps" for k in (1, 2, 3)], "power": [f"reel_power_max_{k}_W" for k in (1, 2, 3)]}
    if not all(c in df for v in cols.values() for c in v) or df.empty:
        return "<p class=note>no reel-demand columns in this campaign</p>"
    peak = {k: df[v].to_numpy(float).max(axis=1) for k, v in cols.items()}
    force = np.maximum(peak["push"], peak["brake"])
    rows = "".join(f"<tr><td>{E(name)}</td><td class=num>{np.nanmedian(x):.4g}</td><td class=num>"
                   f"{np.nanpercentile(x, 95):.4g}</td><td class=num>{np.nanmax(x):.4g}</td></tr>"
                   for name, x in (("peak push force -U (N)", peak["push"]), ("peak brake force U (N)", peak["brake"]),
                                   ("peak payout rate L' (m/s)", peak["rate"]), ("peak power |U L'| (W)", peak["power"])))
    par = getattr(reqs, "parameters", {}) or {}
    flags = []
    for key, x in (("reel_force_limit_N", force), ("reel_power_limit_W", peak["power"])):
        if isinstance(par.get(key), (int, float)):
            over = df["run_id"].to_numpy()[x > float(par[key])]
            flags.append(f"<p class='{'fail' if over.size else ''}'><b>{E(key)} = {par[key]:g}</b>: "
                         f"{over.size} of {len(df)} completed runs exceed it"
                         + (f" (runs {E(', '.join(map(str, over[:20])))}{' ...' if over.size > 20 else ''})"
                            if over.size else "") + "</p>")
    if not flags:
        flags.append(f"<p class=note>no mechanism limit set: add {E(' / '.join(REEL_LIMIT_PARAMS))} to the "
                     f"requirements' [parameters] to flag runs</p>")
    return ("<p>What the reel mechanism must deliver (control force U_k of (4.5) while paying out, over the "
            "three reels; completed runs):</p><table><tr><th>demand</th><th>median</th><th>95 %</th><th>max</th>"
            f"</tr>{rows}</table>" + "".join(flags))


def _sens_html(sens, sens_figs, top=10, prcc_ok: bool = True, rule: str = "") -> str:
    if sens is None:
        return "<p class=note>sensitivity not computed</p>"

    parts = [f"<p>{len(sens.inputs)} varying inputs"
             + (f"; constant inputs dropped: {E(', '.join(sens.dropped_constant))}" if sens.dropped_constant else "")
             + f". Spearman and PRCC with {sens.confidence:.0%} percentile-bootstrap intervals ({sens.n_boot} resamples)."
             "</p>"]
    for o, t in sens.tables.items():
        rows = "".join(f"<tr><td>{E(r['input'])}</td><td class=num>{r['spearman']:+.3f}</td>"
                       f"<td class=num>[{r['spearman_lo']:+.3f}, {r['spearman_hi']:+.3f}]</td>"
                       + (f"<td class=num>{r['prcc']:+.3f}</td><td class=num>[{r['prcc_lo']:+.3f}, {r['prcc_hi']:+.3f}]</td>"
                          if prcc_ok else "") + "</tr>"
                       for _, r in t.head(top).iterrows())
        parts.append(f"<h3>{E(o)} (n={sens.n_used[o]})</h3><table><tr><th>input</th><th>Spearman</th><th>CI</th>"
                     + ("<th>PRCC</th><th>CI</th>" if prcc_ok else "") + f"</tr>{rows}</table>")
        parts.append(_figs([fc for fc in sens_figs if fc[0] == f"tornado_{o}.png"]))
    for o, t in sens.sobol.items():
        rows = "".join(f"<tr><td>{E(r['input'])}</td><td class=num>{r['S1']:.3f} &plusmn; {r['S1_conf']:.3f}</td>"
                       f"<td class=num>{r['ST']:.3f} &plusmn; {r['ST_conf']:.3f}</td></tr>" for _, r in t.head(top).iterrows())
        parts.append(f"<h3>Sobol indices of {E(o)}</h3><table><tr><th>input</th><th>S1</th><th>ST</th></tr>{rows}</table>")
        parts.append(_figs([fc for fc in sens_figs if fc[0] == f"sobol_{o}.png"]))
    for n in sens.notes:
        parts.append(f"<p class=note>{E(n)}</p>")
    if not prcc_ok:
        parts.append(f"<p class=note>PRCC not shown: {E(rule)}</p>")
    return "".join(parts)


REPORT_MANIFEST = ".mc-report.json"
"""The report's own manifest in its --out folder: the files it wrote (name -> sha256)."""


def make_report(campaign_dir, out_dir, requirements_path=None, **kw) -> ReportResult:
    """Write ``out_dir/index.html`` and its PNGs.  Raises :class:`mc.errors.McError` for bad input.

    The --out folder belongs to the report (:class:`mc.paths.OwnedDir`): it must be new, empty, or
    hold an earlier report's manifest.  The new files are written into a staging folder and moved in
    only when the report is complete; the earlier report's files that are not written again are
    deleted, and nothing that the report's manifest does not list is ever deleted or replaced.  A
    failed report leaves the earlier one intact, and no new folder behind.
    """
    owned = OwnedDir(out_dir, REPORT_MANIFEST, owner="mc report")
    owned.check()                                   # before any work, and before anything is created:
    load_requirements(kw.get("requirements_path", requirements_path))   # bad inputs leave --out untouched
    load_campaign(campaign_dir)
    with owned as stage:
        return _render_report(campaign_dir, Path(out_dir), stage, requirements_path, **kw)


def _render_report(campaign_dir, out: Path, stage: Path, requirements_path=None, *, nominal=None,
                   max_failure_rate: float = 0.01, confidence: float = 0.95,
                   n_boot: int = 100, memory_budget_mb: float = 512.0, n_worst: int = 10,
                   campaign_arg: str | None = None, log=None, allow_incomplete: bool = False) -> ReportResult:
    """The report's files, written into ``stage`` (their final folder is ``out``)."""
    from . import plots
    from .sensitivity import sensitivity

    t0 = time.perf_counter()
    log = log or logging.getLogger(__name__).info
    reqs = load_requirements(requirements_path)
    camp = load_campaign(campaign_dir)
    notes = []
    res = evaluate(camp, reqs, max_failure_rate, confidence, allow_incomplete=allow_incomplete)
    if res.incomplete:
        log(incomplete_banner(res))
    worst, what = worst_runs(camp, reqs, n_worst)
    phases = {"load+check": time.perf_counter() - t0}
    tp = time.perf_counter()
    # sensitivity
    try:
        sens = sensitivity(camp, n_boot=n_boot, confidence=confidence)
    except Exception as exc:  # report what we can
        sens, _ = None, notes.append(f"sensitivity failed: {exc}")
    # envelopes (streamed)
    phases["sensitivity"], tp = time.perf_counter() - tp, time.perf_counter()
    nom_df, nom_note = load_nominal(nominal, camp)
    notes.append(nom_note)
    envs = compute_envelopes(camp, highlight_ids=worst["run_id"].to_numpy(), nominal=nom_df,
                             memory_budget_mb=memory_budget_mb)
    if not envs:
        notes.append("no histories: envelopes skipped")
    phases["nominal+envelopes"], tp = time.perf_counter() - tp, time.perf_counter()
    failed_ids = camp.summary["run_id"].to_numpy()[~camp.ok]
    w_orb = camp.omega_orb()

    def figs(what, fn, *a, **kw):  # one broken figure must not lose the whole report
        try:
            return fn(*a, **kw)
        except Exception as exc:
            notes.append(f"figure {what} failed: {type(exc).__name__}: {exc}".splitlines()[0])
            plots.plt.close("all")
            return []

    ts_col = pd.to_numeric(camp.summary.get("t_settle_s", pd.Series(dtype=float)), errors="coerce")
    t_settle = float(ts_col.median()) if ts_col.notna().any() else None
    nom_summary = (camp.manifest.get("nominal") or {}).get("summary") if isinstance(camp.manifest.get("nominal"), dict) else None
    env_figs = figs("envelopes", plots.plot_envelopes, envs, stage, w_orb, failed_ids=failed_ids,
                    worst_ids=worst["run_id"].to_numpy(), reqs=reqs, t_settle=t_settle)
    hist_figs = figs("histograms", plots.plot_histograms, camp.summary, camp.ok, reqs, stage,
                     extra=("tension_max_N", "tension_min_after_deploy_N", "slack_events_total",
                            "stickslip_duration_s", "reel_restarts", "omega_final_rel",
                            "alpha_max_all_deg", "alpha_prev_dev_max_all_deg", "wall_s"), nominal=nom_summary)
    from .drivers import drivers, drivers_html
    try:
        drv = drivers(camp)
        drv_figs = figs("drivers", plots.plot_drivers, drv, stage)
    except Exception as exc:  # noqa: BLE001 - report what we can
        drv, drv_figs = None, []
        notes.append(f"drivers failed: {type(exc).__name__}: {exc}".splitlines()[0])
    prcc_ok = drv.prcc_ok if drv is not None else True
    sens_figs, scat_figs = [], []
    if sens is not None:
        for o, t in sens.tables.items():
            sens_figs += figs(f"tornado {o}", plots.plot_tornado, t, o, stage, confidence=confidence,
                              show_prcc=prcc_ok)
        for o, t in sens.sobol.items():
            sens_figs += figs(f"Sobol {o}", plots.plot_sobol, t, o, stage)
        spin = [c for c in reqs.criteria if "omega_final" in c.columns]
        bands = spin[0].thresholds() if spin else []
        passed = np.ones(camp.n, bool)
        for c in reqs.criteria:
            passed &= c.passes(camp.summary)
        scat_figs = figs("scatter", plots.plot_scatter, camp.summary, camp.ok, sens.ranking("omega_final")[:6], stage,
                         output="omega_final", bands=bands, passed=passed)
    phases["figures"] = time.perf_counter() - tp
    images = [f for f, _ in env_figs + hist_figs + drv_figs + sens_figs + scat_figs]
    arg = campaign_arg or str(campaign_dir)
    tau_note = (f"omega_orb = {w_orb:.5g} 1/s (altitude {camp.altitude_m() / 1e3:g} km); "
                f"tau = omega_orb t on the top axis.")
    verdict = res.verdict
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{E(camp.name)}: dispersion report ({verdict})</title>
<meta name="viewport" content="width=device-width, initial-scale=1"><style>{CSS}</style></head>
<body>
<h1>Dispersion report: {E(camp.name)}</h1>
{_incomplete_html(res)}<p class=note>tether-mc Monte Carlo campaign of the deployment of the rotating triangular tethered formation.
Generated {E(time.strftime('%Y-%m-%d %H:%M:%S'))} by <code>mc report</code>.</p>
<h2 id="identity">Campaign</h2>
{_identity_html(camp)}
{_base_case_html(camp)}
<h2 id="verdict">Verdict</h2>
<p class=small>requirements: <code>{E(reqs.path)}</code></p>
{_verdict_html(res)}
<h2 id="drivers">What drives the results</h2>
{drivers_html(drv, _figs(drv_figs), E) if drv is not None else "<p class=note>not computed</p>"}
<h2 id="reels">Reel demand</h2>
{_reel_html(camp, reqs)}
<h2 id="envelopes">Envelopes</h2>
<p class=small>{E(tau_note)} {E(nom_note)}.</p>
{_figs(env_figs) if env_figs else "<p class=note>no histories in this campaign</p>"}
<h2 id="histograms">Outputs: histograms and ECDFs</h2>
<p class=small>Completed runs only; requirement thresholds in red dashed lines, the nominal run's value black dotted.</p>
{_figs(hist_figs)}
<h2 id="sensitivity">Sensitivity</h2>
{_sens_html(sens, sens_figs, prcc_ok=prcc_ok, rule=drv.rule if drv is not None else "")}
{_figs(scat_figs)}
<h2 id="worst">Worst runs</h2>
{_worst_html(worst, what, camp, arg, out, reqs)}
<h2 id="notes">Notes</h2>
<ul>{''.join(f'<li>{E(n)}</li>' for n in notes)}</ul>
</body></html>
"""
    index = out / "index.html"
    (stage / "index.html").write_text(doc, encoding="utf-8")
    wall = time.perf_counter() - t0
    log(f"wrote {index} ({len(images)} figures, {wall:.1f} s: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in phases.items()) + f"); verdict {verdict}")
    return ReportResult(index=index, images=images, check=res, notes=notes, wall_s=wall)
