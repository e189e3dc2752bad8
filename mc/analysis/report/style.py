"""The report page's style sheet, its sections in order (the contents bar) and its figure markup."""

from __future__ import annotations

from html import escape as esc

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


SECTIONS = (
    ("verdict", "Verdict details"),
    ("fidelity", "Fidelity"),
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


def toc_html() -> str:
    return "<nav class=toc><b>Contents:</b> " + "".join(f"<a href='#{k}'>{esc(t)}</a>" for k, t in SECTIONS) + "</nav>"


def figs_html(items) -> str:
    return "".join(
        f"<figure><img src='{esc(f)}' alt='{esc(cap)}'><figcaption>{esc(cap)}</figcaption></figure>" for f, cap in items
    )
