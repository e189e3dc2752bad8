"""The report reads what the real campaign engine writes (mc.campaign with its FakeRunner,
no simulator): check, envelopes and sensitivity (incl. Sobol on a Saltelli design)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mc.analysis.check import check
from mc.analysis.dataset_reader import open_campaign
from mc.analysis.envelopes import compute_envelopes
from mc.analysis.sensitivity import sensitivity
from mc.campaign import api as campaign_api
from mc.campaign import fake

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "dispersions" / "default.toml"
REQ = ROOT / "pipelines" / "requirements.toml"


def _run(out, n, design, fail_ids=()):
    return campaign_api.run_campaign(
        SPEC,
        n,
        out,
        seed=3,
        design=design,
        jobs=1,
        backend="threads",
        runner=fake.FakeRunner(fail_ids=frozenset(fail_ids)),
        progress="none",
        base="paper_table",
    )


def test_engine_dataset(tmp_path):
    out = tmp_path / "runs" / "eng"
    _run(out, 30, "lhs", fail_ids={2, 11})
    camp = open_campaign(out)
    assert camp.n == 30 and int((~camp.ok).sum()) == 2
    assert "masses_kg_1" in camp.input_columns and "omega_final" not in camp.input_columns
    res = check(out, REQ, print_table=False)
    assert res.n == 30 and {2, 11} <= set(res.overall.failed_run_ids)
    assert res.criteria[0].k == 2  # completed
    envs = compute_envelopes(camp, ["omega", "alpha_1"])
    if envs:  # the engine keeps histories by default
        e = envs["omega"]
        assert e.count.max() == 28 and np.isfinite(e.median).all()
    sens = sensitivity(camp, ["omega_final"], n_boot=10)
    assert sens.n_used["omega_final"] == 28


def test_engine_saltelli_sobol(tmp_path):
    out = tmp_path / "runs" / "sal"
    _run(out, 8, "saltelli")
    camp = open_campaign(out)
    assert camp.design == "saltelli"
    sens = sensitivity(camp, ["omega_final"], n_boot=5)
    assert "omega_final" in sens.sobol, sens.notes
    tab = sens.sobol["omega_final"]
    assert np.isfinite(tab["ST"]).all() and len(tab) >= 5
