"""The sweep report (``mc sweep-report``): the HTML page and the tables of a sweep.

What it shows is computed by :func:`mc.analysis.sweep_analysis.analyse_sweep` (robustness of each design
point and paired differences between neighbours, from what ``mc sweep`` wrote, never the model) and drawn
by :mod:`mc.analysis.sweep_figures`; this module writes the page into its owned --out folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from mc.outputs import STICKSLIP_RULE
from mc.paths import OwnedDir, write_text_atomic

from .sweep_analysis import PERCENTILES, STICKSLIP_COLUMN, SweepAnalysis, analyse_sweep, point_requirements
from .sweep_figures import _plots


__all__ = [
    "SweepAnalysis",
    "analyse_sweep",
    "point_requirements",
    "make_sweep_report",
    "format_sweep_table",
    "STICKSLIP_COLUMN",
    "PERCENTILES",
]

SWEEP_REPORT_MANIFEST = ".mc-sweep-report.json"
REPORT_OWNER = "mc sweep-report"


def _html_table(df: pd.DataFrame) -> str:
    return df.to_html(index=False, float_format=lambda v: f"{v:.4g}", na_rep="-", border=0, classes="t")


def format_sweep_table(an: SweepAnalysis) -> str:
    """The plain-text summary that ``mc sweep`` and ``mc sweep-report`` print.

    Parameters
    ----------
    an : SweepAnalysis
        The analysed sweep.

    Returns
    -------
    str
        One line per point, then the paired differences with their CRN variance ratios.
    """
    cl = f"{an.confidence:.0%}"
    lw = max([len("point"), *(len(str(x)) for x in an.points.get("label", []))])  # long labels stay aligned
    out = [
        f"sweep {an.path} (n = {an.manifest['n']} per point; failure bounds two-sided {cl} Clopper-Pearson; "
        f"verdict: one-sided {cl} bound vs allowed {an.max_failure_rate:g})",
        f"{'point':<{lw}} {'n':>4} {'fail':>5} {'rate [CI]':>20} {'verdict':>12} {'stick-slip':>11} "
        f"{'spin vs own p5/p50/p95 %':>26} {'T_max p95 N':>11} {'alpha p95 deg':>13}",
    ]
    for _, r in an.points.iterrows():
        if not r.get("n"):
            out.append(f"{r['label']:<{lw}} {0:>4}  (no runs yet)")
            continue
        out.append(
            f"{r['label']:<{lw}} {int(r['n']):>4} {int(r['k_overall']):>5} "
            f"{r['rate_overall']:>6.3f} [{r['lo_overall']:.3f}, {r['hi_overall']:.3f}] {r['verdict']:>12} "
            f"{int(r['k_stickslip']):>5}/{int(r['n_stickslip']):<5} "
            f"{r['spin_rel_pct_p5']:>8.2f} {r['spin_rel_pct_p50']:>8.2f} {r['spin_rel_pct_p95']:>8.2f} "
            f"{r['tension_max_N_p95']:>11.3f} {r['alpha_max_deg_p95']:>13.2f}"
        )
    if not an.paired.empty:
        out.append(
            "paired differences b - a over common run ids (mean [t interval]; CRN variance ratio "
            "var(b - a) / (var a + var b)):"
        )
        for (a, b), g in an.paired.groupby(["label_a", "label_b"], sort=False):
            cells = [
                f"{r['output']} {r['mean_diff']:+.4g} [{r['ci_low']:.4g}, {r['ci_high']:.4g}] "
                f"ratio {r['variance_ratio']:.3g}"
                for _, r in g.iterrows()
            ]
            out.append(f"  {a} -> {b}: " + "; ".join(cells))
    rec = an.recommended["label"].tolist() if "verdict" in an.points else []
    out.append(f"recommended (every requirement passes at {cl}): {', '.join(rec) if rec else 'none'}")
    return "\n".join(out)


def _follow_sentence(req: dict) -> str:
    """The report's sentence on parameters set from each point's own program (none: no sentence)."""
    import html as _h

    f = req.get("follow_nominal") or {}
    if not f:
        return ""
    pairs = ", ".join(f"{_h.escape(k)} = the point's {_h.escape(v)}" for k, v in f.items())
    return f"Requirement parameters that follow each point's own nominal program: {pairs}.\n"


def make_sweep_report(sweep_dir, out_dir) -> Path:
    """Write the sweep report into its owned folder.

    Parameters
    ----------
    sweep_dir : str or Path
        The folder ``mc sweep`` wrote.
    out_dir : str or Path
        The report's folder (new, empty, or an earlier sweep report's): ``index.html`` (figures, per-point
        table, paired differences, recommended region), its PNGs and ``sweep_summary.json``.

    Returns
    -------
    Path
        ``out_dir/index.html``.

    Raises
    ------
    mc.errors.InputError
        Not a sweep folder, or a folder the report does not own (one line; nothing written).
    """
    an = analyse_sweep(sweep_dir)
    with OwnedDir(out_dir, SWEEP_REPORT_MANIFEST, owner=REPORT_OWNER) as stage:
        _write_report(an, stage)
    return Path(out_dir) / "index.html"


def check_report_dir(out_dir) -> None:
    """Refuse a report folder that is not ours, before any work (``mc sweep`` checks it before running).

    Parameters
    ----------
    out_dir : str or Path
        The sweep report's folder.

    Raises
    ------
    mc.errors.PathError
        The folder holds files no sweep report wrote (one line).
    """
    OwnedDir(out_dir, SWEEP_REPORT_MANIFEST, owner=REPORT_OWNER).check()


def _write_report(an: SweepAnalysis, out: Path) -> None:
    """Write the figures, ``index.html`` and ``sweep_summary.json`` of the sweep report into ``out``."""
    figs = _plots(an, out)
    table, crit = _point_tables(an)
    doc = _report_html(an, figs, table, crit, _region_html(an), _paired_html(an))
    write_text_atomic(doc, out / "index.html")
    summ = {
        "sweep": str(an.path),
        "confidence": an.confidence,
        "max_failure_rate": an.max_failure_rate,
        "points": json.loads(
            an.points.drop(columns=[c for c in an.points if c.endswith("__text")]).to_json(orient="records")
        ),
        "paired": json.loads(an.paired.to_json(orient="records")) if not an.paired.empty else [],
        "recommended": an.recommended["label"].tolist() if "verdict" in an.points else [],
    }
    write_text_atomic(json.dumps(summ, indent=1), out / "sweep_summary.json")


def _point_tables(an: SweepAnalysis) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The per-point table and the failures-per-criterion table of the report."""
    cl = f"{an.confidence:.0%}"
    pts = an.points
    cols = [
        "label",
        "level",
        "status",
        "n",
        "nominal_omega_final",
        "k_overall",
        "rate_overall",
        "upper_1sided",
        "verdict",
        "verdict_rule",
        "k_sequential",
        "n_sequential",
        "rate_stickslip",
        "spin_rel_pct_p5",
        "spin_rel_pct_p50",
        "spin_rel_pct_p95",
        "omega_final_p50",
        "tension_max_N_p95",
        "alpha_max_deg_p95",
    ]
    table = pts[[c for c in cols if c in pts]].rename(
        columns={
            "nominal_omega_final": "nominal spin (1/s)",
            "k_overall": "failures k",
            "rate_overall": "failure rate",
            "upper_1sided": f"upper {cl} (1-sided)",
            "rate_stickslip": "stick-slip fraction",
            "spin_rel_pct_p5": "spin vs nominal p5 (%)",
            "spin_rel_pct_p50": "p50 (%)",
            "spin_rel_pct_p95": "p95 (%)",
            "omega_final_p50": "spin p50 (1/s)",
            "tension_max_N_p95": "peak tension p95 (N)",
            "alpha_max_deg_p95": "max alpha p95 (deg)",
        }
    )
    crit_cols = ["label"] + [f"k_{c}" for c in an.criteria if f"k_{c}" in pts]
    crit = pts[[c for c in crit_cols if c in pts]].rename(columns={f"k_{c}": c for c in an.criteria})
    return table, crit


def _region_html(an: SweepAnalysis) -> str:
    """The report's recommended-region paragraph(s), with the inconclusive points."""
    import html as _h

    cl = f"{an.confidence:.0%}"
    pts = an.points
    rec = an.recommended
    if rec.empty:
        region = (
            f"<p><b>No design point passes every requirement at {cl} confidence</b> (allowed failure rate "
            f"{an.max_failure_rate:g}; with n runs and zero failures the one-sided bound is "
            f"1 - (1 - {an.confidence:g})^(1/n)).</p>"
        )
    else:
        region = (
            f"<p><b>Recommended region</b> (every requirement passes: one-sided {cl} Clopper-Pearson upper "
            f"bound on the overall failure rate below {an.max_failure_rate:g}): "
            f"{_h.escape(', '.join(rec['label']))}.</p>"
        )
    incl = pts[pts["verdict"] == "INCONCLUSIVE"]["label"].tolist() if "verdict" in pts else []
    if incl:
        region += f"<p>Inconclusive (more runs needed): {_h.escape(', '.join(incl))}.</p>"
    return region


def _paired_html(an: SweepAnalysis) -> str:
    """The report's paired-differences section body: median variance ratios and the table."""
    import html as _h

    paired_html = (
        "<p>No neighbouring points (not a grid, or one point).</p>"
        if len(an.per_run) > 1 or len(an.manifest.get("points") or []) <= 1
        else "<p>No pair of neighbouring points with runs yet.</p>"
    )
    if not an.paired.empty:
        ptab = an.paired[
            [
                "param",
                "label_a",
                "label_b",
                "output",
                "unit",
                "n_pairs",
                "mean_diff",
                "ci_low",
                "ci_high",
                "half_width_independent",
                "variance_ratio",
            ]
        ]
        paired_html = _html_table(ptab)
        vr = an.paired.groupby("output")["variance_ratio"].median()
        paired_html = (
            "<p>Median CRN variance ratio var(paired difference) / (var(a) + var(b)) per output: "
            + ", ".join(f"{_h.escape(k)} {v:.3g}" for k, v in vr.items())
            + ".</p>"
            + paired_html
        )
    return paired_html


def _report_html(an: SweepAnalysis, figs, table, crit, region: str, paired_html: str) -> str:
    """The report's HTML document from its parts."""
    import html as _h

    man = an.manifest
    cl = f"{an.confidence:.0%}"
    pts = an.points
    incomplete = man.get("status") != "complete"
    banner = (
        "<p style='background:#fdd;padding:6px'><b>INCOMPLETE SWEEP</b>: some points have fewer runs "
        "than planned; rerun the same mc sweep command to resume.</p>"
        if incomplete
        else ""
    )
    fig_html = "".join(
        f"<figure><img src='{_h.escape(f)}' alt='{_h.escape(f)}'><figcaption>{_h.escape(c)}</figcaption></figure>"
        for f, c in figs
    )
    req = man.get("requirements", {})
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>sweep {_h.escape(man["sweep"]["name"])}</title>
<style>body{{font-family:sans-serif;max-width:1150px;margin:auto}} table.t{{border-collapse:collapse;font-size:12px}}
table.t td,table.t th{{border:1px solid #ccc;padding:2px 5px}} figure{{margin:12px 0}} img{{max-width:100%}}
pre{{background:#f4f4f4;padding:6px;font-size:11px;white-space:pre-wrap}}</style></head><body>
<h1>Design sweep {_h.escape(man["sweep"]["name"])}</h1>{banner}
<p>{_h.escape(man["sweep"].get("description", ""))}</p>
<p>{len(pts)} design points ({_h.escape(man["design"]["kind"])} over {_h.escape(", ".join(an.params))}), n = {man["n"]}
runs per point, dispersion spec <code>{_h.escape(str(man["spec"]["path"]))}</code>, sampling design
{_h.escape(man["dispersion_design"])}, seed {man["seed"]}. Common random numbers: {_h.escape(man["common_random_numbers"])}.
Each point flies its own nominal program (computed from the point's undispersed base case). Requirements
<code>{_h.escape(str(req.get("path")))}</code>, allowed failure rate {an.max_failure_rate:g} at {cl} confidence;
{_follow_sentence(req)}{_h.escape(STICKSLIP_RULE)}.</p>
<h2>Recommended region</h2>{region}
<h2>Per design point</h2>{_html_table(table)}
<h3>Failures per criterion (k of n)</h3>{_html_table(crit)}
<h2>Figures</h2>{fig_html}
<h2>Paired differences between neighbouring points</h2>{paired_html}
<h2>Sweep file</h2><pre>{_h.escape(man["sweep"]["text"])}</pre>
<p>code revision {_h.escape(str(man.get("software", {}).get("git_revision")))}</p>
</body></html>"""
