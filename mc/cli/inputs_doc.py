"""docs/INPUTS.md, generated from the code's own tables: ``python -m mc.cli.inputs_doc > docs/INPUTS.md``.

The key sets come from the parsers (:mod:`mc.model.case` fields, :mod:`mc.campaign.spec`,
:mod:`mc.analysis.requirements`, :mod:`mc.campaign.sweep_run`, :mod:`mc.cli.pipeline`); the words about
each key are here, in :data:`WORDS`.  tests/cli/test_inputs_doc.py fails when a parser accepts a key this
module does not describe (or the reverse), and when docs/INPUTS.md differs from :func:`render`.
"""

from __future__ import annotations

import sys

from mc.analysis import requirements as rq
from mc.campaign import spec as sp
from mc.campaign import sweep_spec as sw
from mc.cli import pipeline as pl
from mc.model.case import load_case, param_table

__all__ = ["WORDS", "code_keys", "render"]

WORDS = {
    "spec": {
        "base": "built-in case name or case file (relative to the spec); `mc run --base` overrides it",
        "design": f"sampling design: {' | '.join(sp.DESIGNS)} (default random; `mc run --design` wins)",
        "seed": "default campaign seed, an integer >= 0 (`mc run --seed` wins; else 0)",
        "description": "free text",
        "params": "one distribution table per scattered Case field: `[params.X]` or `X = { ... }` (below)",
        "correlation": "`[[correlation]]` a, b, rho: rank correlation (Iman-Conover) between two draws",
        "second_order": "saltelli only: also the second-order Sobol indices (true/false)",
    },
    "dist": {
        "fixed": "`value` (a Case value: number, list of 3, or 3 lists of 3)",
        "normal": "`mean` (default: the base value), one of `sigma` / `sigma3` / `sigma_rel` / `sigma3_rel`, "
        "optional `low` / `high` or `truncate_sigma = k` (truncated, never clipped); triples: `shared`",
        "uniform": "`low` and `high`, or `half_width` / `half_width_rel` around `mean` (default: the base value)",
        "cone": "vectors: `axis` (default: the base direction), `half_angle_deg`, optional `magnitude` "
        "(a normal/uniform/fixed table; default the base magnitude)",
        "sphere": "vectors or cm_offset_dir: a direction uniform on the sphere; optional `magnitude`",
    },
    "check": {
        "name": "unique word of [A-Za-z0-9_.-]",
        "column": "one summary column (or `columns`)",
        "columns": "several summary columns, combined by `reduce`",
        "reduce": f"{' | '.join(rq.REDUCES)} (all: each must pass; spread = max/min - 1)",
        "op": f"{' | '.join(rq.OPS)}",
        "value": "a number, a boolean, a `[parameters]` name, `case.X` (the campaign's base case) or "
        "`nominal.X` (the nominal program it flies)",
        "rel_to": "optional: the limit is value x rel_to (value defaults to 1); same kinds as value",
        "tol": "within_rel: |x - v| <= tol |v|; within_abs: |x - v| <= tol",
        "unit": "for display",
        "reason": "required: why the bound is what it is",
        "scale": "optional (number or [parameters] name): a one-sided margin is (distance to v) / scale "
        "instead of / |v| (needed when v = 0)",
        "margin": "`[[check.margin]]`: for a pass/fail test, the physical measure its margin is (terms with "
        "the keys above, no name / reason)",
    },
    "tolerance": {
        "column": "summary column of the order-statistic (distribution-free) bound",
        "side": "lower (coverage of the runs lie above the bound) | upper",
        "coverage": "fraction of deployments, in (0, 1) (default: the [acceptance] success, else 0.99)",
        "confidence": "confidence of the bound, in (0, 1) (default: the [acceptance] confidence, else 0.95)",
    },
    "requirements": {
        "title": "free text",
        "description": "free text",
        "parameters": "named numbers, or `case.X` / `nominal.X`, that checks refer to by name",
        "check": "`[[check]]`: one pass/fail criterion per table (keys below)",
        "tolerance": "`[[tolerance]]`: optional order-statistic bounds printed by mc check (keys below)",
        "acceptance": "`[acceptance]` success (or max_failure_rate) and confidence: the verification level "
        "of the verdict unless a command or pipeline gives one",
    },
    "sweep": {
        "description": "free text",
        "dispersions": "the dispersion spec (relative to the sweep file)",
        "base": "optional: overrides the spec's base case (name or case file, relative to the sweep file)",
        "n": "runs per design point (the same n at every point: common random numbers)",
        "seed": "optional CRN seed (default: the spec's, else 0)",
        "dispersion_design": "optional sampling design of the scatter (default: the spec's)",
        "history": "optional: histories kept per point campaign (as mc run --history)",
        "chunk_size": "optional: runs per chunk (the unit of resume inside a point)",
        "requirements": "pass/fail criteria (mc check syntax; relative to the sweep file)",
        "max_failure_rate": "allowed failure rate of a design point",
        "confidence": "confidence of the claim",
        "follow_nominal": "{ requirement parameter = nominal program field }: set per point from its own "
        "program (`nominal.X` in the requirements does the same)",
        "design": "`[design]` kind = grid | lhs | sobol, n_points, seed, refine, and `[design.params.X]`: "
        "values = [...] (grid) or low / high / log (lhs, sobol)",
        "until_decided": "optional: each point stops at its first sequential verdict (needs design random)",
    },
    "sweep.design": {
        "kind": "grid (every combination of the values) | lhs | sobol (over ranges)",
        "n_points": "lhs / sobol: number of design points",
        "seed": "lhs / sobol: seed of the design points",
        "params": "`[design.params.X]` per design parameter (any numeric Case field)",
        "refine": "grid + until_decided: halve the spacing up to this many times where verdicts differ",
    },
}
"""The words about every key; the key sets themselves are the parsers' (:func:`code_keys`)."""

PIPELINE_WORDS = {
    "spec": "dispersion spec (mc run SPEC)",
    "base": "--base: fly the spec's scatter around another case (name or case file)",
    "n": "number of runs (the most, with until_decided)",
    "seed": "--seed",
    "jobs": "--jobs: worker processes",
    "out": "the stage's output folder",
    "resume": "--resume / --no-resume",
    "design": "--design",
    "command": "replaces mc run (a list of strings, {out} {n} ... substituted)",
    "args": "more mc run arguments",
    "until_decided": "mc run --until-decided: stop at the first sequential PASS / FAIL",
    "requirements": "requirements file",
    "max_failure_rate": "allowed failure rate, in (0, 1)",
    "success": "the level as a success probability (= 1 - max_failure_rate; both given must agree)",
    "confidence": "confidence, in (0, 1)",
    "campaign": "the campaign folder",
    "nominal": "a nominal run to overlay (Parquet)",
    "n_boot": "bootstrap resamples of the report's intervals",
    "memory_mb": "memory budget of the report's envelopes, MB",
    "allow_incomplete": "judge an incomplete campaign on the runs done (else never PASS)",
    "placeholder": "true: max_failure_rate not yet measured (warns)",
    "json": "write the verdict as JSON here",
    "baseline": "also `mc compare BASELINE CAMPAIGN`: exit 1 when the campaign is worse (off unless set)",
    "baseline_margin": "non-inferiority margin of the baseline comparison, in [0, 1)",
    "sweep": "the sweep file (mc sweep SWEEP)",
    "report": "the sweep report folder (default OUT/report)",
    "enabled": "fidelity: true runs the stage (mc fidelity), false skips it",
    "set": "fidelity: the case fields replaced, a table, e.g. {tether_nodes = 8}",
    "passing": "fidelity: passing runs re-flown, drawn at random (the failing ones: all)",
}


def code_keys() -> dict:
    """The keys each parser accepts, from its own tables."""
    return {
        "spec": set(sp._TOP_KEYS),
        "dist": set(sp.DIST_KINDS),
        "check": set(rq._CHECK_KEYS),
        "tolerance": set(rq._TOL_KEYS),
        "requirements": {"parameters", "check", "tolerance", "title", "description", "acceptance"},
        "sweep": set(sw._TOP_KEYS),
        "sweep.design": set(sw._DESIGN_KEYS),
        "pipeline": {k for st in pl._KEYS.values() for k in st},
    }


def _table(kind: str) -> list[str]:
    rows = ["| key | what |", "|---|---|"]
    rows += [f"| `{k}` | {WORDS[kind][k]} |" for k in sorted(WORDS[kind])]
    return rows


def _case_table() -> list[str]:
    rows = ["| field | unit | default | what | source of the default |", "|---|---|---|---|---|"]
    for r in param_table(load_case("paper_table")):
        d = str(r["default"]).replace("|", "/")
        rows.append(f"| `{r['name']}` | {r['unit'] or '-'} | {d} | {r['doc']} | {r['source']} |")
    return rows


def _pipeline_table() -> list[str]:
    rows = ["| stage | key | type | path? | required | what |", "|---|---|---|---|---|---|"]
    for st, keys in pl._KEYS.items():
        for k, t in keys.items():
            path = "yes" if k in pl.PATH_KEYS[st] else ""
            req = "yes" if k in pl._REQUIRED[st] else ""
            rows.append(f"| {st} | `{k}` | {t.__name__} | {path} | {req} | {PIPELINE_WORDS[k]} |")
    return rows


WORKED = """## A worked mission (not the shipped one)

A formation of 12, 10 and 8 kg satellites on 300 m tethers, spun up 20 % faster than the shipped one.

```sh
mc init mine                   # mine/case.toml, spec.toml, requirements.toml, pipeline.toml
```

Edit three values in `mine/case.toml` (and, on a first try, a tension floor):

```toml
masses_kg = [12.0, 10.0, 8.0]
L_d_m = 300.0
omega0_radps = [0.0, 0.0, 0.12]   # shipped: 0.1 1/s about the normal
T_min_N = 0.5                     # a first guess (shipped: 0.3 N)
```

`mc nominal --case mine/case.toml` fails fast, exit 1 (measured):

```text
mc nominal: error: case 'mine': the nominal program does not deploy: side 2 ends at 4.1 m, not within 1 % of
L_d = 300 m; the sides disagree by 296.7 m (> 3 m); t99 = nan (the sides never all reach 0.99 L_d); ...
```

Back to `T_min_N = 0.3` (the shipped value) and it deploys, exit 0: t99 = 515.2 s, final sides 300.986,
299.033, 299.805 m, final spin 0.02704 1/s (absolute; the shipped 500 m program: 0.01402).  Then

```sh
mc pipeline mine/pipeline.toml --set run.n=50      # or: make dispersion PIPELINE=mine/pipeline.toml N=50
mc compare runs/default mine/runs/mine             # the shipped design A against this mission B
```

The requirements in `mine/requirements.toml` follow the case: the tether length is checked against
300 m (`case.L_d_m`) and the final spin against this mission's own program (`nominal.omega_final`).
tests/cli/test_new_user.py plays this path end to end.
"""


def render() -> str:
    """The whole of docs/INPUTS.md."""
    out = [
        "# Input files: every key",
        "",
        "Generated by `python -m mc.cli.inputs_doc > docs/INPUTS.md` from the parsers' own tables; "
        "tests/cli/test_inputs_doc.py fails when they drift.  `mc init DIR` writes a commented example of "
        "each file.",
        "",
        "**One path rule.** A relative path inside a file is relative to the folder of that file; a "
        "relative path on the command line (`--base`, `--case`, `--set run.spec=...`) is relative to "
        "the current folder.",
        "",
        "## Case (`--case FILE`, `base = ...` of a spec)",
        "",
        'A case file may start from another case with `base = "<built-in name or case file>"` and sets any '
        "of these fields (SI units; `mc params --case X` prints them with their values):",
        "",
        *_case_table(),
        "",
        "## Dispersion spec (`mc run SPEC`)",
        "",
        *_table("spec"),
        "",
        "Distribution kinds (`dist = ...` of a `[params.X]` table) and their keys:",
        "",
        *_table("dist"),
        "",
        "## Requirements (`mc check --requirements FILE`)",
        "",
        *_table("requirements"),
        "",
        "`[[check]]` keys:",
        "",
        *_table("check"),
        "",
        "`[[tolerance]]` keys:",
        "",
        *_table("tolerance"),
        "",
        "`case.X` and `nominal.X` (in `[parameters]`, `value` or `rel_to`): "
        + "; ".join(f"`{k}.X`: {v}" for k, v in rq.REF_SOURCES.items())
        + ".  `mc check` warns when a fixed limit on the final sides or the final spin disagrees with the "
        "campaign's own by more than the criterion's tolerance.",
        "",
        "## Sweep (`mc sweep SWEEP`)",
        "",
        *_table("sweep"),
        "",
        "`[design]` keys:",
        "",
        *_table("sweep.design"),
        "",
        "## Pipeline (`mc pipeline FILE`)",
        "",
        "Top level: `name` (substituted for `{name}`), `stages` (run, report, check; or sweep alone), "
        "`description`; then one table per stage:",
        "",
        *_pipeline_table(),
        "",
        WORKED,
    ]
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover
    sys.stdout.write(render())
