"""Robust or boundary failures (issue 31, part 6.2): mc classify re-flies a campaign's failing runs at tighter
tolerances (campaign layer, mc.campaign.reflight), mc check reads the rows and counts both kinds."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.helpers.fake_campaign import make_fake_campaign
from mc.analysis.check import check
from mc.campaign.fake import SyntheticRunner, run_id_of
from mc.campaign.reflight import read_reflights, reflight_case, refly
from mc.errors import InputError

REQ = Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml"
VIOLATE = {"spin": [5, 7], "alpha": [11]}


class TolRunner:
    """The campaign's synthetic runner, except that run 7's violation disappears at rtol <= 1e-11 (a boundary
    failure) and that every rtol it saw is recorded."""

    def __init__(self):
        self.seen = []

    def __call__(self, case):
        rid = run_id_of(case)
        self.seen.append((rid, case.rtol))
        v = {k: [r for r in ids if not (r == 7 and case.rtol <= 1e-11)] for k, ids in VIOLATE.items()}
        return SyntheticRunner(seed=0, n_out=11, violate=tuple((k, tuple(i)) for k, i in v.items()))(case)


@pytest.fixture()
def camp(tmp_path):
    return make_fake_campaign(tmp_path / "runs" / "c", 40, n_t=11, chunk_size=20, violate=VIOLATE)


def test_refly_classify_and_the_verdict_shows_both_counts(camp, capsys):
    res = check(camp["path"], REQ, print_table=False)
    failing = sorted(res.overall.failed_run_ids)
    assert failing == [5, 7, 11] and res.classification is None
    assert "not classified (mc classify" in res.table()
    runner = TolRunner()
    df = refly(camp["path"], failing, (1e-9, 1e-11), runner=runner, reason="test")
    assert sorted(runner.seen) == sorted((r, t) for r in failing for t in (1e-9, 1e-11))  # only rtol changes
    assert len(df) == 6 and set(df["rtol"]) == {1e-9, 1e-11}
    rows, meta = read_reflights(camp["path"])
    assert meta["rtols"] == [1e-9, 1e-11] and meta["run_ids"] == failing and len(rows) == 6
    res = check(camp["path"], REQ, print_table=False)
    c = res.classification
    assert (c.robust, c.boundary, c.passes_at) == ((5, 11), (7,), {7: (1e-11,)})
    assert "2 robust, 1 boundary" in res.verdict_line()
    assert "tolerance: 2 robust" in res.table()
    d = json.loads(res.to_json())["tolerance_classification"]
    assert (d["n_robust"], d["n_boundary"], d["boundary"]) == (2, 1, [7])


def test_reflight_case_replaces_rtol_only(camp):
    c0, _, _ = reflight_case(camp["path"], 5)
    c1, _, _ = reflight_case(camp["path"], 5, rtol=1e-11)
    assert c1.rtol == 1e-11 and c1.replace(rtol=c0.rtol) == c0
    with pytest.raises(InputError, match="rtol"):
        reflight_case(camp["path"], 5, rtol=2.0)
    with pytest.raises(InputError, match="run id"):
        reflight_case(camp["path"], 40)
