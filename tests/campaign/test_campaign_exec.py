"""Campaign execution and dataset: fault isolation, inputs reach the runner, determinism across
backends and chunking, resume, refuse-to-mix, rerun, CLI."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from tests.helpers.fake_campaign import chunk_list
from mc.model.case import builtin_case_names
from mc.campaign import (
    CampaignError,
    compare_rerun,
    read_histories,
    read_manifest,
    read_summary,
    rerun,
    run_campaign,
    sample,
    load_spec,
)
from mc.campaign.fake import FakeRunner
from mc.campaign.types import HISTORY_KEYS, SUMMARY_KEYS
from mc.status import BAD_OUTPUT, RUNNER_EXCEPTION, WATCHDOG

BASE = "nominal" if "nominal" in builtin_case_names() else "paper_table"
SPEC = f"""base = "{BASE}"
design = "lhs"
[params]
masses_kg = {{ dist = "normal", sigma_rel = 0.01, truncate_sigma = 3 }}
thrust_N = {{ dist = "normal", sigma_rel = 0.02, truncate_sigma = 3, shared = true }}
omega0_radps = {{ dist = "normal", mean = [0, 0, 0.1], sigma = 0.005, truncate_sigma = 3 }}
dv_r1_mps = {{ dist = "cone", axis = [1, 0, 0], half_angle_deg = 30, magnitude = {{ dist = "uniform", low = 0, high = 0.005 }} }}
cm_offset_dir = {{ dist = "sphere" }}
dD_over_D = {{ dist = "uniform", low = 0, high = 0.02 }}
t_e_s = {{ dist = "uniform", half_width = 1 }}
E_Pa = {{ dist = "normal", sigma_rel = 0.05, truncate_sigma = 3 }}
phi_deg = {{ dist = "fixed", value = [101, 100, 99] }}
"""


@pytest.fixture
def spec(tmp_path) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(SPEC)
    return p


def run(spec, out, n=24, **kw):
    kw.setdefault("runner", FakeRunner())
    kw.setdefault("progress", "none")
    kw.setdefault("chunk_size", 5)
    kw.setdefault("resume", True)  # the tests below call it again on the same folder to continue
    return run_campaign(spec, n, out, **kw)


def assert_same_dataset(a: Path, b: Path, histories=True):
    sa, sb = read_summary(a), read_summary(b)
    pd.testing.assert_frame_equal(sa, sb)
    assert sa["run_id"].tolist() == list(range(len(sa)))
    if histories:
        pd.testing.assert_frame_equal(read_histories(a), read_histories(b))


# --- dataset layout and inputs -------------------------------------------------------------------------
def test_dataset_layout_schema_and_manifest(spec, tmp_path):
    out = tmp_path / "c"
    res = run(spec, out, n=12, seed=5)
    assert res.complete and res.n_failed == 0 and res.chunks_total == 3
    s = read_summary(out)
    inputs = load_spec(spec).input_columns()
    assert list(s.columns[:4]) == ["run_id", "seed", "status", "fail_reason"]
    assert set(inputs) | set(SUMMARY_KEYS) <= set(s.columns)
    assert (s["seed"] == 5).all() and (s["status"] == 0).all()
    # units in the parquet schema metadata
    units = json.loads(pq.read_schema(out / "summary" / "part-00000.parquet").metadata[b"units"])
    assert units["masses_kg_1"] == "kg" and units["omega_final"] == "1/s" and units["tension_max_N"] == "N"
    assert units["cm_offset_dir_1_x"] == "-" and units["dist_min_m"] == "m"
    # pandas/pyarrow read the directory as a dataset
    assert len(pd.read_parquet(out / "summary")) == 12
    h = pd.read_parquet(out / "histories")
    assert list(h.columns) == ["run_id", *HISTORY_KEYS] and len(h) == 12 * 21
    hs = pq.read_schema(out / "histories" / "part-00000.parquet")
    assert str(hs.field("t").type) == "float" and str(hs.field("run_id").type) == "int32"
    m = read_manifest(out)
    assert m["seed"] == 5 and m["n"] == 12 and m["design"] == "lhs" and m["chunk_size"] == 5
    assert m["spec"]["text"] == spec.read_text() and m["spec"]["parsed"]["params"]["masses_kg"]["dist"] == "normal"
    assert m["status"] == "complete" and len(chunk_list(out)) == 3
    assert [c["rows"] for c in chunk_list(out)] == [5, 5, 2]
    assert all(len(c["summary"]["sha256"]) == 64 for c in chunk_list(out))
    import mc

    assert m["software"]["mc"] == mc.__version__ and "numba" in m["software"] and "numpy" in m["software"]
    assert "git_revision" in m["software"]


def test_every_dispersed_value_reaches_the_runner(spec, tmp_path):
    out = tmp_path / "c"
    run(spec, out, n=10, runner=FakeRunner(echo=True))
    s = read_summary(out)
    sp = load_spec(spec)
    for _, row in s.iterrows():
        case = json.loads(json.loads(row["extra_json"])["case_json"])
        for p in sp.dispersed:
            got = np.asarray(case[p.name], dtype=float).ravel()
            want = row[p.out_columns()].to_numpy(dtype=float)
            assert np.array_equal(got, want), (p.name, got, want)
        assert case["phi_deg"] == [101.0, 100.0, 99.0]  # fixed override
        assert case["name"] == f"spec#{row['run_id']}"
    # and the stored inputs are the sampled ones
    ref = sample(sp, None, 10, None)
    pd.testing.assert_frame_equal(s[ref.columns], ref)


# --- fault isolation -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class BadOutputRunner:
    def __call__(self, case):
        out = FakeRunner()(case)
        if case.name.endswith("#1"):
            del out.summary["omega_final"]
        if case.name.endswith("#2"):
            out.history.pop("T_2_max")
        if case.name.endswith("#3"):
            return "not an output"
        return out


def test_runner_exception_is_a_failed_row(spec, tmp_path):
    out = tmp_path / "c"
    res = run(spec, out, n=8, runner=FakeRunner(raise_ids=frozenset({3}), fail_ids=frozenset({5})))
    assert res.complete and res.n_failed == 2
    s = read_summary(out).set_index("run_id")
    assert s.loc[3, "status"] == RUNNER_EXCEPTION
    assert s.loc[3, "fail_reason"] == "RuntimeError: fake failure in run 3"
    assert np.isnan(s.loc[3, "omega_final"])
    assert s.loc[5, "status"] == 3 and s.loc[5, "fail_reason"] == "fake: integration failure"
    assert (s.drop([3, 5])["status"] == 0).all()
    h = read_histories(out)
    assert 3 not in set(h["run_id"]) and 5 in set(h["run_id"])


def test_bad_output_and_budget_are_failed_rows(spec, tmp_path):
    out = tmp_path / "c"
    res = run(spec, out, n=6, runner=BadOutputRunner())
    s = read_summary(out).set_index("run_id")
    assert res.n_failed == 3
    assert s.loc[1, "status"] == BAD_OUTPUT and "omega_final" in s.loc[1, "fail_reason"]
    assert s.loc[2, "status"] == BAD_OUTPUT and "T_2_max" in s.loc[2, "fail_reason"]
    assert s.loc[3, "status"] == BAD_OUTPUT
    out2 = tmp_path / "b"  # the wall-clock watchdog of a chunk: the last resort, recorded as such
    res = run(
        spec, out2, n=4, runner=FakeRunner(slow_ids=frozenset({1}), slow_s=0.3), chunk_watchdog_s=0.2, chunk_size=4
    )
    s = read_summary(out2).set_index("run_id")
    assert res.n_failed == 2 and list(s["status"]) == [0, 0, WATCHDOG, WATCHDOG]
    assert "watchdog expired" in s.loc[2, "fail_reason"] and "last resort" in s.loc[3, "fail_reason"]


def test_history_retention(spec, tmp_path):
    run(spec, tmp_path / "none", n=6, history="none")
    assert not (tmp_path / "none" / "histories").exists()
    assert len(read_summary(tmp_path / "none")) == 6
    run(spec, tmp_path / "sel", n=12, history="first:2+ids:7,9+failed", runner=FakeRunner(fail_ids=frozenset({4})))
    assert sorted(set(read_histories(tmp_path / "sel")["run_id"])) == [0, 1, 4, 7, 9]
    run(spec, tmp_path / "lst", n=6, history=[5])
    assert set(read_histories(tmp_path / "lst")["run_id"]) == {5}
    with pytest.raises(CampaignError, match="--history"):
        run(spec, tmp_path / "bad", n=6, history="some")
    assert not (tmp_path / "bad").exists()


# --- determinism -------------------------------------------------------------------------------------------
def test_chunking_and_jobs_do_not_change_the_dataset(spec, tmp_path):
    run(spec, tmp_path / "a", chunk_size=5)
    run(spec, tmp_path / "b", chunk_size=7, jobs=2, backend="threads")
    run(spec, tmp_path / "c", chunk_size=24)
    assert_same_dataset(tmp_path / "a", tmp_path / "b")
    assert_same_dataset(tmp_path / "a", tmp_path / "c")


def test_loky_two_processes_identical(spec, tmp_path):
    run(spec, tmp_path / "a")
    run(spec, tmp_path / "b", jobs=2, backend="loky")
    assert_same_dataset(tmp_path / "a", tmp_path / "b")


def test_dask_local_cluster_identical(spec, tmp_path):
    from dask.distributed import LocalCluster

    run(spec, tmp_path / "a", n=12)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cl:
        res = run(spec, tmp_path / "b", n=12, backend="dask", scheduler=cl.scheduler_address)
    assert res.complete
    assert_same_dataset(tmp_path / "a", tmp_path / "b")
    assert read_manifest(tmp_path / "b")["execution"]["backend"] == "dask"


# --- resume and refusal -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class InterruptingRunner:
    """Simulates Ctrl-C during run `at`."""

    at: int

    def __call__(self, case):
        if case.name.endswith(f"#{self.at}"):
            raise KeyboardInterrupt
        return FakeRunner()(case)


def test_the_manifest_stays_small_and_old_manifests_are_still_read(spec, tmp_path):
    """The manifest names chunks/ (one record per chunk, written once) instead of listing the records, so
    its size does not grow with the chunks; a campaign whose manifest lists them (written before) is read
    as before, resumed, and rewritten in the new form."""
    from mc.analysis.dataset_reader import open_campaign

    small, big = tmp_path / "a", tmp_path / "b"
    run(spec, small, n=10, chunk_size=5)
    run(spec, big, n=40, chunk_size=5)
    size = lambda out: len((out / "manifest.json").read_text())  # noqa: E731
    assert abs(size(big) - size(small)) < 20  # the counts' digits, not 6 more records
    recs = chunk_list(big)
    m = read_manifest(big)
    m["chunks"] = recs  # the older form: the records in the manifest, none naming its campaign
    del m["chunk_records"]
    (big / "manifest.json").write_text(json.dumps(m))
    for r in recs:
        r.pop("campaign")
        (big / "chunks" / f"chunk-{r['index']:05d}.json").write_text(json.dumps(r))
    old = open_campaign(big)
    assert [c["index"] for c in old.chunk_records] == list(range(8)) and old.n == 40
    res = run(spec, big, n=40, chunk_size=5)
    assert res.complete and res.chunks_skipped == 8 and res.chunks_run == 0
    assert len(chunk_list(big)) == 8  # the new form
    pd.testing.assert_frame_equal(open_campaign(big).summary, old.summary)


def test_ctrl_c_keeps_finished_chunks_and_resume_completes(spec, tmp_path):
    out = tmp_path / "c"
    res = run(spec, out, runner=InterruptingRunner(12))
    assert res.interrupted and not res.complete and res.n_done == 10
    m = read_manifest(out)
    assert m["status"] == "interrupted" and len(chunk_list(out)) == 2
    res2 = run(spec, out)
    assert res2.complete and res2.chunks_skipped == 2 and res2.chunks_run == 3
    run(spec, tmp_path / "ref")
    assert_same_dataset(out, tmp_path / "ref")
    # a third call has nothing to do
    res3 = run(spec, out)
    assert res3.chunks_run == 0 and res3.chunks_skipped == 5


def test_corrupt_chunk_is_recomputed(spec, tmp_path):
    out = tmp_path / "c"
    run(spec, out)
    part = out / "summary" / "part-00002.parquet"
    part.write_bytes(part.read_bytes()[:-20] + b"\0" * 20)
    (out / "chunks" / "chunk-00003.json").unlink()  # killed before the record was written
    res = run(spec, out)
    assert res.chunks_run == 2 and res.chunks_skipped == 3
    run(spec, tmp_path / "ref")
    assert_same_dataset(out, tmp_path / "ref")


@pytest.mark.parametrize(
    "change,key",
    [
        (dict(seed=9), "seed"),
        (dict(n=30), "n"),
        (dict(design="random"), "design"),
        (dict(chunk_size=6), "chunk_size"),
        (dict(history="none"), "history"),
        ("spec", "params.E_Pa"),
    ],
)
def test_refuse_to_mix(spec, tmp_path, change, key):
    out = tmp_path / "c"
    run(spec, out)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    kw = {}
    if change == "spec":
        spec.write_text(SPEC.replace("sigma_rel = 0.05", "sigma_rel = 0.06"))
    else:
        kw = dict(change)
    with pytest.raises(CampaignError) as ei:
        run(spec, out, **kw)
    msg = str(ei.value)
    assert msg.startswith(f"{out}: ") and key in msg and "\n" not in msg
    after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before


def test_refuse_foreign_directory_and_no_resume(spec, tmp_path):
    foreign = tmp_path / "f"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("x")
    with pytest.raises(CampaignError, match="not a campaign"):
        run(spec, foreign)
    run(spec, tmp_path / "c", n=5)
    with pytest.raises(CampaignError, match="--resume"):
        run(spec, tmp_path / "c", n=5, resume=False)


# --- rerun and CLI ---------------------------------------------------------------------------------------------
def test_rerun_reproduces_bit_for_bit(spec, tmp_path):
    out = tmp_path / "c"
    run(spec, out, runner=FakeRunner(echo=True))
    spec.write_text("garbage that must not be read")  # rerun uses the manifest only
    row, res = rerun(out, 17, runner=FakeRunner(echo=True))
    assert row["run_id"] == 17 and compare_rerun(row, res) == []
    stored = read_summary(out).set_index("run_id").loc[17]
    assert json.loads(stored["extra_json"])["case_json"] == res.summary["case_json"]
    with pytest.raises(CampaignError, match="--run"):
        rerun(out, 24, runner=FakeRunner())


def test_cli_run_and_rerun(spec, tmp_path, capsys, monkeypatch):
    import argparse

    from mc.cli.campaign import add_cli
    from mc.campaign import execute

    ap = argparse.ArgumentParser()
    add_cli(ap.add_subparsers(dest="command"))
    out = tmp_path / "c"
    # the CLI uses the default runner: swap in the fake
    monkeypatch.setattr(execute.SimulatorRunner, "__call__", lambda self, case: FakeRunner()(case))
    ns = ap.parse_args(
        [
            "run",
            str(spec),
            "-n",
            "7",
            "--out",
            str(out),
            "--seed",
            "3",
            "--design",
            "sobol",
            "--chunk-size",
            "3",
            "--history",
            "first:2",
            "--progress",
            "log",
        ]
    )
    assert ns.func(ns) == 0
    cap = capsys.readouterr()
    assert "7/7 runs" in cap.out and "[mc run]" in cap.err
    assert len(read_summary(out)) == 7 and read_manifest(out)["design"] == "sobol"
    from mc.cli import main

    assert main(["run", str(spec), "-n", "7", "--out", str(out), "--seed", "4"]) == 2
    assert "mc run: error:" in (err := capsys.readouterr().err) and "--resume" in err  # needs --resume
    assert main(["run", str(spec), "-n", "7", "--out", str(out), "--seed", "4", "--resume"]) == 2
    assert "seed" in capsys.readouterr().err
    hist = tmp_path / "h.parquet"
    ns = ap.parse_args(["rerun", str(out), "--run", "4", "--json", "--out", str(hist)])
    assert ns.func(ns) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["identical"] and doc["row"]["run_id"] == 4
    assert len(pd.read_parquet(hist)) == 21


_RUN_TIMES: list = []


@dataclass(frozen=True)
class _TimedRunner(FakeRunner):
    """FakeRunner that records (run id, start, end) of every run (threads backend: one shared list)."""

    def __call__(self, case):
        import time
        from mc.campaign.fake import run_id_of

        t0 = time.perf_counter()
        out = FakeRunner.__call__(self, case)
        _RUN_TIMES.append((run_id_of(case), t0, time.perf_counter()))
        return out


def test_slow_chunk_does_not_idle_the_other_worker(spec, tmp_path):
    """Dynamic dispatch: while one worker sits in a 2 s run, the other takes the remaining chunks.
    Judged by what ran during the slow run, not by the campaign's wall time (which a loaded machine
    stretches): with static halves the other worker could finish at most its own 20 runs meanwhile,
    with dynamic dispatch it does nearly all the other 38 (38 x 0.05 s = 1.9 s < 2 s)."""
    _RUN_TIMES.clear()
    runner = _TimedRunner(sleep_s=0.05, slow_ids=frozenset({0}), slow_s=2.0)
    res = run(spec, tmp_path / "c", n=40, chunk_size=2, jobs=2, backend="threads", runner=runner)
    assert res.complete
    times = {rid: (a, b) for rid, a, b in _RUN_TIMES if rid >= 0}  # -1: a call on the base case
    assert sorted(times) == list(range(40))
    slow_start, slow_end = times[0]
    during = [rid for rid, (a, b) in times.items() if rid != 0 and slow_start <= a and b <= slow_end]
    assert len(during) >= 25, sorted(during)


def test_saltelli_campaign_manifest(spec, tmp_path):
    out = tmp_path / "s"
    res = run(spec, out, n=2, design="saltelli", chunk_size=50)
    m = read_manifest(out)
    p = m["saltelli_problem"]
    g = len(set(p["groups"])) if p.get("groups") else p["num_vars"]
    assert res.n_runs == 2 * (g + 2) == m["n_runs"] and m["second_order"] is False
    row, out_ = rerun(out, res.n_runs - 1, runner=FakeRunner())
    assert compare_rerun(row, out_) == []


@pytest.mark.slow
def test_real_simulator_identical_across_backends_and_rerun(tmp_path):
    """The real runner (mc.model.simulate via SimulatorRunner): same dataset sequentially, on threads and on
    loky processes; rerun reproduces a run bit for bit."""
    root = Path(__file__).resolve().parents[2]
    spec = root / "dispersions" / "default.toml"
    kw = dict(base=BASE, progress="none", history="first:2", chunk_size=2)
    run_campaign(spec, 8, tmp_path / "a", **kw)
    run_campaign(spec, 8, tmp_path / "b", jobs=2, backend="threads", **kw)
    run_campaign(spec, 8, tmp_path / "c", jobs=2, backend="loky", **kw)
    ref = read_summary(tmp_path / "a").drop(columns=["wall_s"])
    for d in ("b", "c"):
        pd.testing.assert_frame_equal(ref, read_summary(tmp_path / d).drop(columns=["wall_s"]))
        pd.testing.assert_frame_equal(read_histories(tmp_path / "a"), read_histories(tmp_path / d))
    row, out = rerun(tmp_path / "a", 5)
    assert compare_rerun(row, out) == []


def test_rerun_with_base_override(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SPEC.replace(f'base = "{BASE}"', 'base = "not_built_yet"'))
    run(p, tmp_path / "c", n=6, base="paper_table")
    row, out = rerun(tmp_path / "c", 4, runner=FakeRunner())
    assert compare_rerun(row, out) == []
    assert read_manifest(tmp_path / "c")["base_case"]["name"] == "paper_table"


def test_the_campaign_stores_its_nominal_for_the_report(spec, tmp_path):
    """The undispersed base case, flown once by the campaign's runner, is in the dataset (run_id -1),
    so the report overlays it without running the simulator."""
    from mc.analysis.dataset_reader import open_campaign
    from mc.analysis.envelopes import load_nominal

    out = tmp_path / "c"
    run(spec, out, n=6)
    rec = read_manifest(out)["nominal"]
    assert rec["status"] == 0 and rec["history"]["file"] == "nominal.parquet"
    nom, note = load_nominal(None, open_campaign(out))
    base = FakeRunner()(load_spec(spec).base)
    assert "nominal.parquet" in note and (nom["run_id"] == -1).all()
    np.testing.assert_allclose(nom["omega"], base.history["omega"], rtol=1e-6)
