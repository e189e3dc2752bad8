"""What drives the results: rank correlations of the key outputs with the dispersed inputs *and* the
internal diagnostics (stick-slip count and duration, peak tension), the key outputs conditioned on the
regime (stick-slip or not, mc.outputs.STICKSLIP_RULE), and the rule for showing PRCC and Sobol indices.

Spearman's rho needs no model of the dependence and is meaningful at any n; PRCC (one partial
correlation per input, conditioned on all the others) needs many more runs than inputs, so it is shown
only when n >= PRCC_RUNS_PER_INPUT x the number of varying inputs; Sobol indices only for a Saltelli
design.  Only completed runs enter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats

from mc.outputs import DIAGNOSTICS, KEY_OUTPUTS, REGIME_COLUMN, STICKSLIP_RULE, input_label, label_of

from .dataset_reader import Campaign
from .gsa import share_text

__all__ = ["Drivers", "drivers", "PRCC_RUNS_PER_INPUT", "prcc_supported"]

PRCC_RUNS_PER_INPUT = 10
"""PRCC is shown when the completed runs number at least 10 per varying input (rule of thumb for
multiple-regression-type statistics; below it the bootstrap intervals span most of [-1, 1])."""


def prcc_supported(n_runs: int, n_inputs: int) -> bool:
    """Whether PRCC is shown: at least :data:`PRCC_RUNS_PER_INPUT` completed runs per varying input.

    Parameters
    ----------
    n_runs : int
        Completed runs.
    n_inputs : int
        Varying inputs.

    Returns
    -------
    bool
        True when PRCC is supported.
    """
    return n_inputs > 0 and n_runs >= PRCC_RUNS_PER_INPUT * n_inputs


@dataclass
class Drivers:
    n: int
    inputs: list[str]
    tables: dict = field(default_factory=dict)  # output -> DataFrame(driver, kind, spearman, p)
    regime: np.ndarray | None = None  # bool per completed run: stick-slip
    regime_table: dict = field(default_factory=dict)  # output -> {regime: (count, median, p5, p95)}
    values: dict = field(default_factory=dict)  # output -> values of the completed runs
    strongest: dict = field(default_factory=dict)  # output -> (driver, kind, rho)
    prcc_ok: bool = False
    sobol_ok: bool = False
    rule: str = ""
    notes: list[str] = field(default_factory=list)


def drivers(camp: Campaign, outputs=KEY_OUTPUTS, diagnostics=DIAGNOSTICS) -> Drivers:
    """What drives the results of a campaign's completed runs (the report's section).

    Parameters
    ----------
    camp : Campaign
        The campaign.
    outputs : sequence of str
        Key outputs (default :data:`mc.outputs.KEY_OUTPUTS`).
    diagnostics : sequence of str
        Internal diagnostics correlated beside the inputs (default :data:`mc.outputs.DIAGNOSTICS`).

    Returns
    -------
    Drivers
        Per output the Spearman table of inputs and diagnostics, the strongest driver, the outputs by
        regime (stick-slip or not) and the rule that decides whether PRCC and Sobol indices are shown.
    """
    df = camp.summary[camp.ok].reset_index(drop=True)
    inputs = [c for c in camp.input_columns if c in df and np.ptp(pd.to_numeric(df[c], errors="coerce")) > 0]
    n = len(df)
    d = Drivers(n=n, inputs=inputs)
    d.prcc_ok = prcc_supported(n, len(inputs))
    d.sobol_ok = camp.design == "saltelli"
    d.rule = (
        f"PRCC is shown when there are >= {PRCC_RUNS_PER_INPUT} completed runs per varying input "
        f"(here {n} runs, {len(inputs)} inputs: {'shown' if d.prcc_ok else 'not shown'}); Sobol indices "
        f"need a Saltelli design (here {camp.design}: {'shown' if d.sobol_ok else 'not shown'})."
    )
    diags = [c for c in diagnostics if c in df]
    for o in outputs:
        if o not in df:
            continue
        y = pd.to_numeric(df[o], errors="coerce").to_numpy(float)
        d.values[o] = y
        rows = []
        for kind, cols in (("input", inputs), ("diagnostic", diags)):
            for c in cols:
                if c == o:
                    continue
                x = pd.to_numeric(df[c], errors="coerce").to_numpy(float)
                m = np.isfinite(x) & np.isfinite(y)
                if m.sum() < 5 or np.ptp(x[m]) == 0 or np.ptp(y[m]) == 0:
                    continue
                r, p = stats.spearmanr(x[m], y[m])
                rows.append(dict(driver=c, kind=kind, spearman=float(r), p=float(p), n=int(m.sum())))
        t = pd.DataFrame(rows, columns=["driver", "kind", "spearman", "p", "n"])
        if not t.empty:
            t = t.reindex(t["spearman"].abs().sort_values(ascending=False).index).reset_index(drop=True)
            d.strongest[o] = (t.loc[0, "driver"], t.loc[0, "kind"], float(t.loc[0, "spearman"]))
        d.tables[o] = t
    if REGIME_COLUMN in df and n:
        reg = pd.to_numeric(df[REGIME_COLUMN], errors="coerce").fillna(0).to_numpy() > 0
        d.regime = reg
        for o, y in d.values.items():
            row = {}
            for name, m in (("stick-slip", reg), ("no stick-slip", ~reg)):
                v = y[m & np.isfinite(y)]
                row[name] = (int(m.sum()), *(np.percentile(v, [50, 5, 95]) if v.size else (np.nan,) * 3))
            d.regime_table[o] = row
    else:
        d.notes.append(f"no {REGIME_COLUMN} column: regimes not separated")
    return d


def drivers_html(d: Drivers, figs_html: str, E) -> str:
    """HTML of the section (E: the escaping function)."""
    parts = []
    if d.n == 0:
        return "<p class=note>no completed runs</p>"
    if d.regime is not None:
        parts.append(
            f"<p><b>Regime.</b> {E(STICKSLIP_RULE)}. Stick-slip in <b>{d.regime.sum()}</b> of {d.n} "
            f"completed runs ({share_text(int(d.regime.sum()), d.n)}).</p>"
        )
    lead = []
    for o, (drv, kind, r) in d.strongest.items():
        lead.append(
            f"<li><b>{E(label_of(o))}</b>: strongest driver <b>{E(input_label(drv))}</b> ({E(kind)}, Spearman {r:+.2f})</li>"
        )
    if lead:
        parts.append("<ul>" + "".join(lead) + "</ul>")
    if d.regime_table:
        head = "<tr><th>output</th><th>regime</th><th>runs</th><th>median</th><th>5 %</th><th>95 %</th></tr>"
        rows = []
        for o, row in d.regime_table.items():
            for name, (cnt, med, p5, p95) in row.items():
                rows.append(
                    f"<tr><td>{E(label_of(o))}</td><td>{E(name)}</td><td class=num>{cnt}</td>"
                    f"<td class=num>{med:.5g}</td><td class=num>{p5:.5g}</td><td class=num>{p95:.5g}</td></tr>"
                )
        parts.append(f"<table>{head}{''.join(rows)}</table>")
    parts.append(figs_html)
    for o, t in d.tables.items():
        if t.empty:
            continue
        rows = "".join(
            f"<tr><td>{E(input_label(r['driver']))}</td><td>{E(r['kind'])}</td><td class=num>{r['spearman']:+.3f}</td>"
            f"<td class=num>{r['p']:.2g}</td></tr>"
            for _, r in t.head(6).iterrows()
        )
        parts.append(
            f"<details><summary>{E(label_of(o))}: top drivers</summary><table><tr><th>driver</th>"
            f"<th>kind</th><th>Spearman</th><th>p</th></tr>{rows}</table></details>"
        )
    parts.append(f"<p class=note>{E(d.rule)}</p>")
    for n in d.notes:
        parts.append(f"<p class=note>{E(n)}</p>")
    return "".join(parts)
