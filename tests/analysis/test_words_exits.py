"""Words and exits (issue 26): mc sweep exits like the sweep pipeline (1 when nothing is recommended), its
table stays aligned with long point labels, the report has no empty follow-nominal sentence, mc run says
"crashed" for integration failures (the requirements are mc check's)."""

from __future__ import annotations


import pytest

from tests.campaign.test_sweep import FAKE, _fake_nominal, _write  # noqa: E402

from mc.analysis.sweep_report import analyse_sweep, format_sweep_table, make_sweep_report  # noqa: E402
from mc.cli import main  # noqa: E402


@pytest.fixture()
def fake_sweeps(monkeypatch):
    """mc sweep with the fake runner and nominal of tests/campaign/test_sweep.py (the CLI builds the real ones)."""
    import mc.campaign.sweep_run as sr

    real = sr.run_sweep

    def run_sweep(*a, **kw):
        kw.update(runner=FAKE, nominal=_fake_nominal)
        return real(*a, **kw)

    monkeypatch.setattr(sr, "run_sweep", run_sweep)


@pytest.mark.parametrize(("values", "rc"), [([0.05, 0.1], 0), ([0.8, 0.9], 1)])
def test_mc_sweep_exits_1_when_nothing_is_recommended(tmp_path, fake_sweeps, capsys, values, rc):
    sw = _write(tmp_path, n=20, values=values)
    assert main(["sweep", str(sw), "--out", str(tmp_path / "out"), "--progress", "none", "--no-report"]) == rc
    out = capsys.readouterr().out
    assert ("recommended (every requirement passes at 99%): none" in out) == (rc == 1)


def test_sweep_table_aligned_and_no_empty_sentence(tmp_path):
    from mc.campaign.sweep_run import run_sweep

    sw = _write(tmp_path, n=20, values=[0.05, 0.123456789], extra="", param="T_min_N")
    text = sw.read_text().replace('follow_nominal = { omega_nominal = "omega_final" }', "")
    sw.write_text(text.replace("omega_nominal", "omega_nominal"))
    (tmp_path / "req.toml").write_text((tmp_path / "req.toml").read_text().replace('"omega_nominal"', "0.015"))
    run_sweep(sw, tmp_path / "out", runner=FAKE, nominal=_fake_nominal, progress="none")
    an = analyse_sweep(tmp_path / "out")
    lines = format_sweep_table(an).splitlines()
    head = lines[1]
    rows = [ln for ln in lines[2:] if ln.startswith("T_min_N=")]
    assert len(rows) == 2
    end_n = head.index(" n ") + 2  # where the header's n column ends
    assert all(r[end_n - 1] != " " and r[end_n] == " " for r in rows), "\n".join([head, *rows])
    widths = {len(r.split()[0]) for r in rows}
    assert len(widths) == 2  # labels of different lengths ...
    assert len({r.index(r.split()[1]) + len(r.split()[1]) for r in rows}) == 1  # ... n column right-aligned
    html = make_sweep_report(tmp_path / "out", tmp_path / "rep").read_text()
    assert "{}" not in html and "nominal program: {" not in html


def test_vector_components_named_in_the_frame_the_case_states():
    import dataclasses

    from mc.model.case import Case
    from mc.outputs import VECTOR_COMPONENTS, input_label

    docs = {f.name: f.metadata["doc"] for f in dataclasses.fields(Case)}
    assert "x radial, y along-track, z normal" in docs["dv_r1_mps"]  # the frame of the words below
    assert "x along tether 1, z along the orbit normal" in docs["omega0_radps"]
    assert set(VECTOR_COMPONENTS) <= set(docs)
    assert input_label("dv_r1_mps_2") == "dv_r1_mps_2 (along-track)"
    assert input_label("dv_r3_mps_1") == "dv_r3_mps_1 (radial)"
    assert input_label("omega0_radps_3") == "omega0_radps_3 (z orbit normal)"
    assert input_label("thrust_N_2") == "thrust_N_2 (engine 2)" and input_label("t_e_s") == "t_e_s"


def test_figures_name_vector_components_as_the_text_does(tmp_path, monkeypatch):
    """The tornado, Sobol and scatter figures label inputs by mc.outputs.input_label (the text's label)
    and outputs by label_of, never by the raw column name alone."""
    import numpy as np
    import pandas as pd

    from mc.analysis import figure_io, plots
    from mc.outputs import input_axis_label, input_label, label_of

    figs = []
    orig = figure_io.save_figure
    monkeypatch.setattr(
        figure_io, "save_figure", lambda fig, d, name, **kw: figs.append(fig) or orig(fig, d, name, **kw)
    )
    inputs = ["dv_r1_mps_2", "masses_kg_1", "t_e_s"]
    t = pd.DataFrame({"input": inputs})
    for c in ("spearman", "prcc", "S1", "ST"):
        t[c], t[c + "_lo"], t[c + "_hi"], t[c + "_conf"] = 0.5, 0.4, 0.6, 0.1
    plots.plot_tornado(t, "omega_final", tmp_path)
    plots.plot_sobol(t, "omega_final", tmp_path)
    rng = np.random.default_rng(1)
    summary = pd.DataFrame({c: rng.normal(size=40) for c in [*inputs, "omega_final"]})
    plots.plot_scatter(summary, np.ones(40, bool), inputs, tmp_path, units={"dv_r1_mps_2": "m/s", "masses_kg_1": "kg"})
    tornado, sobol, scatter = (f.axes[0] for f in figs)
    assert [x.get_text() for x in tornado.get_yticklabels()] == [input_label(i) for i in inputs[::-1]]
    assert [x.get_text() for x in sobol.get_xticklabels()] == [input_label(i) for i in inputs]
    assert input_label("dv_r1_mps_2") in [x.get_text() for x in sobol.get_xticklabels()]
    assert tornado.get_title().startswith(label_of("omega_final") + ":") and label_of("omega_final") != "omega_final"
    assert scatter.get_xlabel() == input_axis_label("dv_r1_mps_2", "m/s") == "dv_r1_mps_2 (along-track, m/s)"
    assert figs[2].axes[1].get_xlabel() == "masses_kg_1 (satellite 1, kg)"
