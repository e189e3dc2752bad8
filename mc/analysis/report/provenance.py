"""The provenance appendix: the campaign's identity, software, chunks and spec text, and the base case
beside the paper's Tables 1-2."""

from __future__ import annotations

import json
from html import escape as esc

from ..dataset_reader import Campaign
from ..fmt import fmt_cell


def identity_html(camp: Campaign) -> str:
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
    rows = "".join(
        f"<tr><th>{esc(k)}</th><td>{fmt_cell(v) if not isinstance(v, str) else esc(v)}</td></tr>" for k, v in keys
    )
    vers = {k: v for k, v in sw.items() if k not in ("git_revision", "git_dirty")}
    vtxt = ", ".join(f"{esc(str(k))} {esc(str(v))}" for k, v in vers.items())
    chunks = camp.chunk_records
    ch = "".join(
        f"<tr><td>{esc(c['summary']['file'])}</td><td class=num>{fmt_cell(c['rows'])}</td>"
        f"<td><code>{esc(c['summary']['sha256'][:16])}</code></td></tr>"
        for c in chunks[:50]
    )
    more = f"<p class=note>... and {len(chunks) - 50} more chunks</p>" if len(chunks) > 50 else ""
    spec = m["spec"]["text"]
    return (
        f"<table>{rows}<tr><th>versions</th><td class=small>{vtxt}</td></tr></table>"
        f"<details><summary>dispersion spec</summary><pre>{esc(spec)}</pre></details>"
        + (
            f"<details><summary>summary chunks ({len(chunks)})</summary><table><tr><th>file</th><th>rows</th>"
            f"<th>sha256</th></tr>{ch}</table>{more}</details>"
            if chunks
            else ""
        )
    )


def base_case_html(camp: Campaign) -> str:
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
            f"<b>differs</b> (paper: {esc(json.dumps(r.get('paper')))})"
            if differs
            else ("as in the paper" if r.get("in_paper") else "not in Tables 1-2")
        )
        row = (
            f"<tr class='{'fail' if differs else ''}'><td>{esc(str(r.get('name')))}</td>"
            f"<td class=num>{esc(json.dumps(r.get('value')))}</td><td>{esc(str(r.get('unit', '')))}</td>"
            f"<td>{mark}</td><td class=small>{esc(str(r.get('source', '')))}</td></tr>"
        )
        rows.append(row)
        if differs:
            diff.append(row)
    head = "<tr><th>parameter</th><th>value</th><th>unit</th><th>vs paper</th><th>source</th></tr>"
    return (
        f"<p>Base case <b>{esc(str(base.get('name', '?')))}</b>: {len(diff)} parameter(s) differ from the paper's "
        f"Tables 1-2 (case <code>paper_table</code>)"
        + (":" if diff else ".")
        + "</p>"
        + (f"<table>{head}{''.join(diff)}</table>" if diff else "")
        + f"<details><summary>all {len(rows)} parameters</summary><table>{head}{''.join(rows)}</table></details>"
    )
