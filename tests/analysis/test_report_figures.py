"""Figures of the report: the output-step change of the interval-extreme channels is marked and captioned,
uninformative histograms become one-line statistics, at most three worst traces, limits drawn."""

from __future__ import annotations

import numpy as np
import pandas as pd

from mc.analysis import figure_io, plots
from mc.analysis.envelopes import QUANTILES, Envelope
from mc.analysis.requirements import requirements_from_dict


def _two_step_grid():
    return np.concatenate([np.arange(0.0, 480.01, 0.5), np.arange(490.0, 2001.0, 10.0)])


def test_grid_change_found_on_the_default_output_grid():
    t = _two_step_grid()
    assert plots.grid_change(t) == (480.0, 0.5, 10.0)
    assert plots.grid_change(np.linspace(0, 2000, 401)) is None


def _env(c, t, level):
    q = {x: level + (x - 0.5) for x in QUANTILES}
    q = {k: np.full(t.size, v) for k, v in q.items()}
    return Envelope(
        channel=c,
        t=t,
        q=q,
        min=np.full(t.size, level - 1),
        max=np.full(t.size, level + 1),
        count=np.full(t.size, 100),
        traces={i: np.full(t.size, level + 0.1 * i) for i in range(6)},
        nominal=np.full(t.size, level),
        unit="deg",
    )


REQ = requirements_from_dict(
    {
        "check": [
            {
                "name": "alpha_bounded",
                "column": "alpha_max_deg",
                "op": "<=",
                "value": 30.0,
                "unit": "deg",
                "reason": "r",
            }
        ]
    }
)


def test_envelope_marks_the_step_change_and_caps_worst_traces(tmp_path, monkeypatch):
    t = _two_step_grid()
    envs = {f"alpha_{k}_max": _env(f"alpha_{k}_max", t, 5.0 * k) for k in (1, 2, 3)}
    figs_seen = []
    orig = figure_io.save_figure

    def keep(fig, out_dir, name, **kw):
        figs_seen.append(fig)
        return orig(fig, out_dir, name, **kw)

    monkeypatch.setattr(figure_io, "save_figure", keep)
    made = plots.plot_envelopes(envs, tmp_path, 1.1e-3, worst_ids=[0, 1, 2, 3, 4, 5], reqs=REQ, t_settle=480.0)
    ((name, cap),) = made
    assert "changes from 0.5 s to 10 s at t = 480 s" in cap and "by construction" in cap
    ax_whole = figs_seen[0].axes[1]
    labels = [h.get_label() for h in ax_whole.patches + ax_whole.lines]
    assert any(lab.startswith("output step 0.5 -> 10 s") for lab in labels)
    ax_zoom = figs_seen[0].axes[0]
    assert ax_zoom.get_xlim()[1] <= plots.DEPLOY_ZOOM_S * 1.01
    worst = [ln for ln in ax_zoom.lines if ln.get_label().startswith("worst run")]
    assert len(worst) == plots.MAX_WORST_TRACES == 3
    reds = [ln for ln in ax_whole.lines if ln.get_color() == "#d62728" and tuple(ln.get_ydata()) == (30.0, 30.0)]
    assert reds, "the alpha limit is drawn"


def test_uninformative_histograms_become_one_line(tmp_path):
    n = 50
    df = pd.DataFrame(
        {
            "run_id": np.arange(n),
            "status": 0,
            "alpha_max_deg": np.linspace(1, 20, n),
            "reel_restarts": np.full(n, 7),
            "wall_s": np.linspace(1, 2, n),
        }
    )
    flat = []
    made = plots.plot_histograms(df, np.ones(n, bool), REQ, tmp_path, extra=("reel_restarts", "wall_s"), flat=flat)
    assert [m[0] for m in made] == ["hist_criteria.png", "hist_outputs.png"]
    assert len(flat) == 1 and flat[0].startswith("reel_restarts: 7 ") and "all 50 completed runs" in flat[0]
    assert not plots.informative([3.0] * 10) and plots.informative([1.0, 2.0])


def test_dispersion_table_reads_the_spec_and_its_comments():
    """The table comes from what mc run records in the manifest (spec.parsed, units, columns), reasons from
    the spec text's comments; the seed's origin compares the seed used with the spec's."""
    import json
    from pathlib import Path
    from types import SimpleNamespace
    from mc.analysis.report.inputs import dispersion_html, spec_comments, spec_of
    from mc.analysis.report.statistics import seed_html
    from mc.campaign.spec import load_spec

    path = Path(__file__).resolve().parents[2] / "dispersions" / "default.toml"
    text = path.read_text()
    why = spec_comments(text)
    assert why["masses_kg"].startswith("Mass properties: weighed to +-1 %")
    assert why["dv_r3_mps"] == why["dv_r1_mps"] and why["cm_offset_dir"] == why["dD_over_D"]
    spec = load_spec(path)
    manifest = {
        "spec": {"text": text, "base": spec.base_name, "parsed": json.loads(json.dumps(spec.to_dict()))},
        "units": {"summary": spec.input_units()},
        "columns": {"inputs": spec.input_columns()},
        "seed": 20230501,
    }
    camp = SimpleNamespace(manifest=manifest, input_columns=spec.input_columns())
    view = spec_of(camp)
    assert view.seed == 1 and len(view.dispersed) == len(spec.dispersed)
    assert sum(len(d[3]) for d in view.dispersed) == len(spec.input_columns())
    page = dispersion_html(camp, view, "")
    assert "normal, truncated at 3 sigma" in page and "[149, 151]" in page and "Young&#x27;s modulus" in page
    assert "direction uniform on the sphere" in page
    seed = seed_html(camp, view)
    assert "Seed <b>20230501</b>" in seed and "overriding the spec's <code>seed = 1</code>" in seed
    same = seed_html(SimpleNamespace(manifest={"seed": 1}), view)
    assert "the spec's <code>seed = 1</code>" in same
