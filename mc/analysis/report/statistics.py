"""The statistics section: the design, the seed and the convergence of the verdict."""

from __future__ import annotations

from html import escape as esc

from ..check import CheckResult
from ..dataset_reader import Campaign


def seed_html(camp: Campaign, spec) -> str:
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
        f"<p>Seed <b>{esc(str(seed))}</b> (the one the samples were drawn with, recorded by mc run in "
        f"<code>manifest.json</code>): {src}.</p>"
    )


def stats_html(res: CheckResult, camp: Campaign, coverage: list | None, conv_figs: str, spec) -> str:
    from ..stats import coverage_ok

    design = res.design or "?"
    parts = []
    if design == "random":
        parts.append(
            "<p><b>The verdict's campaign is random (i.i.d. runs)</b>: the Clopper-Pearson bound holds as it is.</p>"
        )
    elif design == "lhs" and coverage:
        ok = coverage_ok(coverage, res.confidence)
        rows = "".join(
            f"<tr><td>{esc(r['kind'])}</td><td class=num>{100 * r['rate']:g} %</td><td class=num>{r['n']}</td>"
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
            f"<p class=fail>Design <b>{esc(design)}</b>: the Clopper-Pearson bound assumes independent runs "
            f"and is not validated for this design here; read the verdict with care.</p>"
        )
    parts.append(seed_html(camp, spec))
    parts.append(conv_figs or "<p class=note>convergence not drawn (fewer than 2 runs)</p>")
    return "".join(parts)
