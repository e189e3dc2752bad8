"""SyntheticRunner (the analysis tests' stand-in simulator): every contract column, planted violations,
the same outputs for a run whichever chunk flies it."""

from __future__ import annotations

import math

import pandas as pd
import pyarrow.parquet as pq
import pytest

from tests.helpers.fake_campaign import make_fake_campaign
from mc.campaign.fake import SyntheticRunner
from mc.model.case import load_case
from mc.outputs import HISTORY, SUMMARY


def _summary(path):
    return pd.concat(
        [pq.read_table(f).to_pandas() for f in sorted((path / "summary").glob("*.parquet"))], ignore_index=True
    )


def test_contract_columns_and_chunking(tmp_path):
    a = make_fake_campaign(tmp_path / "a", 12, chunk_size=5, n_t=9, violate={"failed": [4], "spin": [7]})
    b = make_fake_campaign(tmp_path / "b", 12, chunk_size=12, n_t=9, violate={"failed": [4], "spin": [7]})
    sa, sb = _summary(a["path"]), _summary(b["path"])
    assert {o.name for o in SUMMARY} <= set(sa.columns)
    pd.testing.assert_frame_equal(sa, sb)
    assert sa.loc[4, "status"] == 3 and math.isnan(sa.loc[4, "omega_final"])
    assert sa.loc[7, "omega_final"] < 0.8 * sa.drop([4, 7])["omega_final"].min()
    assert (sa.drop([4])["status"] == 0).all()
    h = pq.read_table(sorted((a["path"] / "histories").glob("*.parquet"))[0]).to_pandas()
    assert {o.name for o in HISTORY} <= set(h.columns)
    assert (h["run_id"] == 4).sum() < (h["run_id"] == 3).sum() == 9  # a failed run's history stops early


def test_unknown_violation_refused():
    with pytest.raises(ValueError, match="unknown violation 'nope'"):
        SyntheticRunner(violate=(("nope", (1,)),))
    out = SyntheticRunner()(load_case("paper_table"))
    assert out.summary["status"] == 0 and out.history["t"].size == 41
