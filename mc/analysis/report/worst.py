"""The worst runs: failed runs first, then the completed runs with the smallest margin, with the
command that reruns each."""

from __future__ import annotations

import shlex
from html import escape as esc
from pathlib import Path

import numpy as np
import pandas as pd

from mc.outputs import label_of

from ..check import CheckResult, evaluate
from ..dataset_reader import Campaign
from ..fmt import fmt_cell, pct_margin
from ..requirements import Requirements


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


WORST_OUTPUTS = (
    "omega_final",
    "alpha_max_deg",
    "alpha_prev_dev_max_deg",
    "tension_max_N",
    "slack_events_total",
    "stickslip_duration_s",
)
"""Key outputs shown for each worst run (the inputs are folded away below them)."""


def worst_html(
    rows: pd.DataFrame, what: str, camp: Campaign, campaign_arg: str, out_dir: Path, reqs: Requirements | None = None
) -> str:
    outs = [c for c in WORST_OUTPUTS if c in rows]
    head = (
        "<th>rerun</th><th>run_id</th><th>failing criteria</th><th>smallest margin (% of band)</th>"
        "<th>of criterion</th>" + "".join(f"<th>{esc(label_of(c))}</th>" for c in outs)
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
        cells = "".join(f"<td class=num>{fmt_cell(r[c])}</td>" for c in outs)
        body.append(
            f"<tr class='{cls}'><td><code>{esc(cmd)}</code></td><td class=num>{rid}</td>"
            f"<td>{esc(', '.join(failing) or 'none')}</td><td class=num>{pct_margin(r['margin'])}</td>"
            f"<td>{esc(str(r['criterion']))}</td>{cells}</tr>"
        )
        inputs.append(
            f"<tr><td class=num>{rid}</td>" + "".join(f"<td class=num>{fmt_cell(r[c])}</td>" for c in ins) + "</tr>"
        )
    ihead = "<th>run_id</th>" + "".join(f"<th>{esc(c)}</th>" for c in ins)
    return (
        f"<p>Failed runs first (at most ten), then the ten completed runs with the {esc(what)}: &gt; 0 "
        f"inside every limit, 0 on one, &lt; 0 "
        f"outside. Rerun a run with the command in the first column (full time history to Parquet).</p>"
        f"<div style='overflow-x:auto'><table><tr>{head}</tr>{''.join(body)}</table></div>"
        f"<details><summary>their dispersed inputs ({len(ins)} columns)</summary><div style='overflow-x:auto'>"
        f"<table><tr>{ihead}</tr>{''.join(inputs)}</table></div></details>"
    )
