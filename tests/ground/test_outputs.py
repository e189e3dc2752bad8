"""The output contract (mc/outputs.py) is the only list of output names and units, and the interval
extremes make the envelopes of peaks exact."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from mc import outputs
from mc.campaign import run_campaign
from mc.campaign.fake import FakeRunner
from mc.model.case import load_case

ROOT = Path(__file__).resolve().parents[2]
SOURCE_KINDS = ("stats", "ext", "derived", "integrator", "setup")


def test_contract_entries_are_complete_and_resolvable():
    from mc.core import geocentric as g

    for o in outputs.SUMMARY + outputs.HISTORY:
        assert o.unit and o.description and o.dtype in ("float64", "float32", "int64", "int32", "bool", "string")
        kind, _, src = o.source.partition(":")
        assert kind in SOURCE_KINDS, o
        if kind == "stats":
            name, _, k = src.partition("+")
            assert 0 <= getattr(g, name) + int(k or 0) < g.N_STATS, o
        if kind == "ext":
            ch, side = src.split(":")
            name, _, k = ch.partition("+")
            assert 0 <= getattr(g, name) + int(k or 0) < g.N_EXT_CH and side in ("min", "max"), o
    # the two disagreements the hand-kept copies had
    assert outputs.unit_of("omega_final_rel") == "1/s"
    assert all(outputs.unit_of(f"alpha_{k}_max") == "deg" for k in (1, 2, 3))


@pytest.fixture(scope="module")
def short_run():
    from mc.model.simulate import run_case

    case = load_case("nominal").replace(t_end_s=600.0)
    return case, run_case(case)


def test_run_case_summary_and_history_are_the_contract(short_run):
    _, r = short_run
    assert list(r.summary) == outputs.summary_names()
    assert list(r.history) == outputs.history_names()
    n = len(r.history["t"])
    assert all(np.asarray(v).shape == (n,) for v in r.history.values())


def test_interval_extremes_hold_the_run_peaks(short_run):
    case, r = short_run
    s, h = r.summary, r.history
    Tmax = np.nanmax([h[f"T_{k}_max"] for k in (1, 2, 3)])
    assert Tmax == pytest.approx(s["tension_max_N"], rel=1e-12)
    for k in (1, 2, 3):
        i = np.nanargmax(h[f"T_{k}_max"])
        assert h[f"T_{k}_max"][i] == pytest.approx(s[f"tension_peak_{k}_N"], rel=1e-12)
        assert h["t"][i - 1] < s[f"tension_peak_t_{k}_s"] <= h["t"][i] + 1e-9
        assert np.all(h[f"T_{k}_min"] <= h[f"T_{k}_max"])
    after = h["t"] > s["t_settle_s"]
    assert after.any() and 0 < s["t_settle_s"] < case.t_end_s
    amax = np.nanmax([h[f"alpha_{k}_max"][after] for k in (1, 2, 3)])
    assert amax == pytest.approx(s["alpha_max_deg"], rel=1e-12)
    dev = np.nanmax(
        [np.maximum(h[f"alpha_prev_{k}_max"][after] - 60.0, 60.0 - h[f"alpha_prev_{k}_min"][after]) for k in (1, 2, 3)]
    )
    assert dev == pytest.approx(s["alpha_prev_dev_max_deg"], rel=1e-9)
    # dense grid during deployment, coarse after, t_settle on the grid
    dt = np.diff(h["t"])
    assert dt[~after[1:]].max() <= case.dt_out_deploy_s + 1e-9
    assert dt.max() <= case.dt_out_settled_s + 1e-9
    assert np.isclose(h["t"], s["t_settle_s"], rtol=0, atol=1e-9).any()
    # stick-slip diagnostics are consistent counters
    assert s["reel_stops"] == sum(s[f"reel_stops_{k}"] for k in (1, 2, 3))
    assert s["reel_restarts"] == sum(s[f"reel_restarts_{k}"] for k in (1, 2, 3))
    assert s["slack_events_total"] == sum(s[f"slack_events_{k}"] for k in (1, 2, 3))
    assert (s["stickslip_duration_s"] > 0) <= (s["slack_events_total"] > 1)
    assert (s["reel_cycling_span_s"] > 0) == (s["reel_restarts"] > 0)


def test_paper_table_reel_push_demand():
    """paper_table at t = 25 s: reel 1 lags its program, so (4.5) asks it to push tether out (U < 0);
    the peak push force is recorded (the issue's reading: about 214 N)."""
    from mc.model.simulate import run_case

    r = run_case(load_case("paper_table").replace(t_end_s=200.0))
    push = [r.summary[f"reel_push_max_{k}_N"] for k in (1, 2, 3)]
    assert max(push) > 100.0
    assert all(r.summary[f"reel_rate_max_{k}_mps"] > 0 for k in (1, 2, 3))


def test_campaign_schemas_come_from_the_contract(tmp_path):
    spec = ROOT / "dispersions" / "default.toml"
    run_campaign(spec, 4, tmp_path / "c", runner=FakeRunner(), progress="none", chunk_size=2)
    summ = pq.read_schema(next((tmp_path / "c" / "summary").glob("*.parquet")))
    hist = pq.read_schema(next((tmp_path / "c" / "histories").glob("*.parquet")))
    manifest = json.loads((tmp_path / "c" / "manifest.json").read_text())
    inputs = set(manifest["columns"]["inputs"])
    for f in summ:
        unit = f.metadata[b"unit"].decode()
        if f.name in ("run_id", "seed", "extra_json") or f.name in inputs:
            continue
        assert f.name in outputs.SUMMARY_BY_NAME, f"summary column {f.name} missing from the output contract"
        assert unit == outputs.unit_of(f.name)
    assert set(outputs.summary_names()) <= set(summ.names)
    for f in hist:
        if f.name == "run_id":
            continue
        assert f.name in outputs.HISTORY_BY_NAME, f"history column {f.name} missing from the output contract"
        assert f.metadata[b"unit"].decode() == outputs.unit_of(f.name)
        assert str(f.type) == {"float64": "double", "float32": "float"}[outputs.HISTORY_BY_NAME[f.name].dtype]
    assert [n for n in hist.names if n != "run_id"] == outputs.history_names()


def test_report_labels_come_from_the_contract():
    from mc.analysis.dataset_reader import HISTORY_CHANNELS, KNOWN_OUTPUTS
    from mc.analysis.envelopes import DOCUMENTED_UNITS

    assert set(HISTORY_CHANNELS) | {"t"} == set(outputs.history_names())
    assert set(KNOWN_OUTPUTS) - {"side_spread"} == set(outputs.summary_names()) - {"status", "fail_reason"}
    assert all(DOCUMENTED_UNITS[c] == outputs.unit_of(c) for c in HISTORY_CHANNELS)
    assert outputs.label_of("tension_max_N") == "peak tension (N)"


@pytest.mark.slow
def test_campaign_envelope_max_equals_summary_max(tmp_path):
    """Acceptance: the max of the tension envelope over a campaign equals the max of tension_max_N over
    its runs to 1e-9 relative; the same for alpha after t_settle."""
    from mc.analysis.dataset_reader import open_campaign
    from mc.analysis.envelopes import compute_envelopes

    spec = ROOT / "dispersions" / "default.toml"
    base = load_case("nominal").replace(t_end_s=600.0)
    run_campaign(spec, 4, tmp_path / "c", base=base, progress="none", chunk_size=2)
    camp = open_campaign(tmp_path / "c")
    assert camp.ok.all()
    envs = compute_envelopes(camp)
    s = camp.summary
    tmax = max(np.nanmax(envs[f"T_{k}_max"].max) for k in (1, 2, 3))
    assert tmax == pytest.approx(s["tension_max_N"].max(), rel=1e-9) and tmax >= s["tension_max_N"].max()
    ts = float(s["t_settle_s"].iloc[0])
    e = envs["alpha_1_max"]
    after = e.t > ts + 1e-3  # float32 time column
    amax = max(np.nanmax(envs[f"alpha_{k}_max"].max[after]) for k in (1, 2, 3))
    assert amax == pytest.approx(s["alpha_max_deg"].max(), rel=1e-9)


def test_round_outward_keeps_envelopes_conservative():
    rng = np.random.default_rng(3)
    a = np.concatenate([rng.normal(0, 10, 10000), [0.0, -0.0, np.nan, np.inf, 1e-300]])
    for side in ("max", "min"):
        r = outputs.round_outward(a, outputs.EXTREME_KEEP_BITS, side)
        fin = np.isfinite(a)
        assert np.all(r[fin] >= a[fin]) if side == "max" else np.all(r[fin] <= a[fin])
        rel = np.abs(r[fin] - a[fin]) / np.maximum(np.abs(a[fin]), 1e-300)
        assert rel.max() <= 2.0**-outputs.EXTREME_KEEP_BITS < 1e-9
        assert np.isnan(r[~fin][0]) and r[~fin][1] == np.inf
