"""The page: its head (first screen, contents, verdict details, worst runs), its body (the figures'
sections) and its tail (statistics, reels, provenance, notes), each from the sections' modules."""

from __future__ import annotations

import time
from html import escape as esc

from .context import ReportContext, ReportFigures
from .drivers import failure_html, regime_html
from .fidelity import fidelity_html, fidelity_title
from .inputs import dispersion_html
from .provenance import base_case_html, identity_html
from .reels import reel_html
from .sensitivity import sens_html
from .statistics import stats_html
from .style import CSS, figs_html, toc_html
from .verdict import first_screen_html, incomplete_html, verdict_html
from .worst import worst_html


def head_html(r: ReportContext, rerun: dict, worst, what: str) -> str:
    """From the title to the worst runs: the first screen (verdict, margins), the contents, the details."""
    from ..requirements import MARGIN_NORMALISATION

    camp, res, reqs = r.camp, r.res, r.reqs
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(camp.name)}: dispersion report ({res.verdict})</title>
<meta name="viewport" content="width=device-width, initial-scale=1"><style>{CSS}</style></head>
<body>
<h1>Dispersion report: {esc(camp.name)} <span class=note>({camp.n} runs, design {esc(res.design)}, seed {esc(str(res.seed))};
requirements <code>{esc(reqs.path)}</code>; <a href="#appendix">provenance</a>)</span></h1>
{incomplete_html(res)}{first_screen_html(res, rerun)}
{toc_html()}
<h2 id="verdict">Verdict details</h2>
{verdict_html(res)}
<p id="margins-def" class=small><b>Margins.</b> {esc(MARGIN_NORMALISATION)} Per run in <code>mc check --json</code>
(<code>margins</code>) and in Python (<code>mc.check(...).margins</code>).</p>
<h2 id="fidelity">{esc(fidelity_title(res.fidelity))}</h2>
{fidelity_html(res, r.arg)}
<h2 id="worst">Worst runs</h2>
{worst_html(worst, what, camp, r.arg, r.out, reqs)}
"""


def body_html(r: ReportContext, f: ReportFigures, nom_note: str, regime, sens, effects) -> str:
    """The figures' sections: envelopes, outputs, inputs, drivers and sensitivity."""
    from ..drivers import drivers_html

    camp = r.camp
    tau_note = (
        f"omega_orb = {camp.omega_orb():.5g} 1/s (altitude {camp.altitude_m() / 1e3:g} km); "
        f"tau = omega_orb t on the top axis."
    )
    flat_html = (
        (
            "<p class=small>No histogram (one value in every run):</p><ul class=stat>"
            + "".join(f"<li>{esc(x)}</li>" for x in f.flat)
            + "</ul>"
        )
        if f.flat
        else ""
    )
    drv = f.drv
    return f"""<h2 id="envelopes">Envelopes</h2>
<p class=small>{esc(tau_note)} {esc(nom_note)}.</p>
{figs_html(f.env) if f.env else "<p class=note>no histories in this campaign</p>"}
<h2 id="histograms">Outputs: histograms and ECDFs</h2>
<p class=small>Completed runs only; requirement limits red dashed, limits that do not apply to an output red
dotted, the nominal run's value black dotted.</p>
{figs_html(f.hist)}
{flat_html}
<h2 id="inputs">Inputs: the dispersions</h2>
{dispersion_html(camp, r.spec, figs_html(f.inputs))}
{figs_html(f.effects)}
<h2 id="drivers">What drives the results</h2>
{failure_html(sens)}
{regime_html(regime)}
{drivers_html(drv, figs_html(f.drivers), esc) if drv is not None else "<p class=note>not computed</p>"}
<h2 id="sensitivity">Sensitivity</h2>
{sens_html(sens, f.sens, prcc_ok=f.prcc_ok, rule=drv.rule if drv is not None else "", effects=effects)}
{figs_html(f.scatter)}
"""


def tail_html(r: ReportContext, coverage, conv_figs: list) -> str:
    """Statistics, reel demand, the provenance appendix and the notes."""
    camp = r.camp
    return f"""<h2 id="statistics">Statistics: design, seed, convergence</h2>
{stats_html(r.res, camp, coverage, figs_html(conv_figs), r.spec)}
<h2 id="reels">Reel demand</h2>
{reel_html(camp, r.reqs)}
<h2 id="appendix">Appendix: provenance</h2>
<p class=note>tether-mc Monte Carlo campaign of the deployment of the rotating triangular tethered formation.
Generated {esc(time.strftime("%Y-%m-%d %H:%M:%S"))} by <code>mc report</code> ({r.n_boot} bootstrap resamples).</p>
{identity_html(camp)}
{base_case_html(camp)}
<h2 id="notes">Notes</h2>
<ul>{"".join(f"<li>{esc(n)}</li>" for n in r.notes)}</ul>
</body></html>
"""
