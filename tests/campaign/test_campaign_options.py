"""run_campaign's two call forms (a CampaignOptions, or its fields as keywords) write the same dataset,
and plan_campaign checks everything before anything is written."""

from __future__ import annotations

from pathlib import Path

import pytest
from pandas.testing import assert_frame_equal

from mc.campaign import CampaignError, CampaignOptions, read_summary, run_campaign
from mc.campaign.api import plan_campaign
from mc.campaign.fake import FakeRunner

SPEC = """base = "nominal"
[params]
masses_kg = { dist = "normal", sigma_rel = 0.01, truncate_sigma = 3 }
omega0_radps = { dist = "normal", mean = [0, 0, 0.1], sigma = 0.005, truncate_sigma = 3 }
"""


@pytest.fixture
def spec(tmp_path) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(SPEC)
    return p


def test_options_and_keywords_write_the_same_summary(spec, tmp_path):
    opts = CampaignOptions(seed=4, design="lhs", chunk_size=3, history="none")
    a = run_campaign(spec, 9, tmp_path / "a", opts, runner=FakeRunner(), progress="none")
    b = run_campaign(
        spec,
        9,
        tmp_path / "b",
        seed=4,
        design="lhs",
        chunk_size=3,
        history="none",
        runner=FakeRunner(),
        progress="none",
    )
    c = run_campaign(
        spec,
        9,
        tmp_path / "c",
        CampaignOptions(seed=1, design="lhs"),
        seed=4,
        chunk_size=3,
        history="none",
        runner=FakeRunner(),
        progress="none",
    )  # keywords override the options
    assert (a.n_done, a.chunks_total) == (b.n_done, b.chunks_total) == (c.n_done, c.chunks_total) == (9, 3)
    ref = read_summary(a.out_dir).drop(columns="wall_s")
    for res in (b, c):
        assert_frame_equal(ref, read_summary(res.out_dir).drop(columns="wall_s"))


def test_unknown_keyword_and_positional_options_are_type_errors(spec, tmp_path):
    with pytest.raises(TypeError, match="unexpected keyword argument 'sed'"):
        run_campaign(spec, 4, tmp_path / "x", sed=1)
    with pytest.raises(TypeError, match="options must be a CampaignOptions"):
        run_campaign(spec, 4, tmp_path / "x", 3)
    assert not (tmp_path / "x").exists()


def test_plan_writes_nothing_and_is_frozen(spec, tmp_path):
    out = tmp_path / "new" / "camp"
    plan = plan_campaign(spec, 10, out, CampaignOptions(seed=2, chunk_size=4), runner=FakeRunner())
    assert not out.parent.exists()
    assert (plan.n_runs, plan.chunk_size, [c[1:] for c in plan.chunks]) == (10, 4, [(0, 4), (4, 8), (8, 10)])
    with pytest.raises(AttributeError):
        plan.seed = 3
    with pytest.raises(CampaignError, match="--chunk-size: expected a positive integer"):
        plan_campaign(spec, 10, out, CampaignOptions(chunk_size=0))
    assert not out.parent.exists()
