"""Streamed envelopes equal numpy's quantiles on the full (runs x time) matrix."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tests.helpers.fake_campaign import make_fake_campaign, restamp
from mc.analysis.dataset_reader import HISTORY_CHANNELS, open_campaign, omega_orb
from mc.analysis.envelopes import QUANTILES, compute_envelopes, load_nominal, plan_passes, time_grid


@pytest.fixture(scope="module")
def camp(tmp_path_factory):
    info = make_fake_campaign(
        tmp_path_factory.mktemp("env") / "c", 157, n_t=33, chunk_size=40, violate={"failed": [4, 60, 61]}
    )
    return info


def _full_matrix(path, channel):
    files = sorted((path / "histories").glob("*.parquet"))
    df = pd.concat([pq.read_table(f).to_pandas() for f in files])
    return df.pivot(index="run_id", columns="t", values=channel)


def test_omega_orb_500km():
    assert omega_orb(500e3) == pytest.approx(1.1068e-3, rel=2e-4)


@pytest.mark.parametrize("budget_mb", [512.0, 0.004])  # 0.004 MB forces single channels in time blocks
def test_streamed_quantiles_match_numpy(camp, budget_mb):
    c = open_campaign(camp["path"])
    envs = compute_envelopes(c, memory_budget_mb=budget_mb)
    assert set(envs) == set(HISTORY_CHANNELS)
    ok_ids = c.summary["run_id"][c.ok].to_numpy()
    for ch in ("alpha_1_max", "T_3_max", "omega", "L_2"):
        full = _full_matrix(camp["path"], ch)
        m = full.loc[ok_ids].to_numpy()  # completed runs only, in the stored dtype
        assert not np.isnan(m).any()
        e = envs[ch]
        np.testing.assert_array_equal(e.t, full.columns.to_numpy(float))
        ref = np.quantile(m, QUANTILES, axis=0)
        for i, q in enumerate(QUANTILES):
            np.testing.assert_allclose(e.q[q], ref[i], rtol=1e-6, atol=1e-7)
        np.testing.assert_array_equal(e.min, m.min(axis=0))
        np.testing.assert_array_equal(e.max, m.max(axis=0))
        assert (e.count == len(ok_ids)).all()
        # failed runs are kept aside as traces (truncated -> NaN tail), not in the bands
        assert set(e.traces) == {4, 60, 61}
        tr = e.traces[60]
        row = full.loc[60].to_numpy()
        np.testing.assert_array_equal(np.isnan(tr), np.isnan(row))
        np.testing.assert_array_equal(tr[~np.isnan(tr)], row[~np.isnan(row)])


def test_highlight_and_missing_points(tmp_path):
    """A completed run with missing points: nan-aware quantiles over the runs present."""
    info = make_fake_campaign(tmp_path / "c", 30, n_t=11)
    f = sorted((tmp_path / "c" / "histories").glob("*.parquet"))[0]
    tab = pq.read_table(f)
    df = tab.to_pandas()
    df = df[~((df["run_id"] == 2) & (df["t"] > 1000))]  # drop part of run 2
    pq.write_table(pa.Table.from_pandas(df, schema=tab.schema, preserve_index=False), f)
    restamp(info["path"])  # the edit is on purpose: record its checksum
    c = open_campaign(info["path"])
    nom, note = load_nominal(None, c)
    assert nom is not None and "nominal.parquet" in note
    envs = compute_envelopes(c, ["omega"], highlight_ids=[7, 2], nominal=nom)
    e = envs["omega"]
    full = _full_matrix(info["path"], "omega").to_numpy(np.float32)
    np.testing.assert_allclose(e.q[0.5], np.nanquantile(full, 0.5, axis=0), rtol=1e-6)
    assert e.count[-1] == 29 and e.count[0] == 30
    assert set(e.traces) == {2, 7}
    np.testing.assert_allclose(e.traces[7], full[7], rtol=0)
    np.testing.assert_allclose(e.nominal, nom["omega"].to_numpy(float), rtol=1e-6)


def test_units_from_schema_metadata(tmp_path):
    info = make_fake_campaign(tmp_path / "c", 10, n_t=5)
    for f in (tmp_path / "c" / "histories").glob("*.parquet"):
        t = pq.read_table(f)
        t = t.replace_schema_metadata({"units": json.dumps({"alpha_1_max": "rad"})})
        pq.write_table(t, f)
    restamp(info["path"])
    envs = compute_envelopes(open_campaign(info["path"]), ["alpha_1_max", "alpha_2_max"])
    # the file's metadata wins; else the output contract's unit (degrees)
    assert envs["alpha_1_max"].unit == "rad" and envs["alpha_2_max"].unit == "deg"


def test_plan_passes_respects_budget():
    p = plan_passes(100000, 401, list(HISTORY_CHANNELS), 512.0)
    assert all(len(ch) * 100000 * (j1 - j0) * 8 <= 512 * 2**20 for ch, j0, j1 in p)
    assert sum(len(ch) for ch, _, _ in p) == len(HISTORY_CHANNELS) and len(p) == len(HISTORY_CHANNELS)
    p = plan_passes(20000, 401, list(HISTORY_CHANNELS), 512.0)
    assert all(len(ch) * 20000 * (j1 - j0) * 8 <= 512 * 2**20 for ch, j0, j1 in p) and len(p) == 3  # 8 + 8 + 6
    p = plan_passes(1_000_000, 401, ["omega"], 100.0)
    assert len(p) > 1 and all((j1 - j0) * 8e6 <= 100 * 2**20 for _, j0, j1 in p)
    assert p[0][1] == 0 and p[-1][2] == 401


def test_no_histories(tmp_path):
    info = make_fake_campaign(tmp_path / "c", 10, histories=False)
    assert compute_envelopes(open_campaign(info["path"])) == {}
    assert time_grid([]).size == 0
