"""SIGKILL a running campaign (twice), resume, and get the uninterrupted dataset: no run lost or duplicated."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers.fake_campaign import chunk_list
from mc.model.case import builtin_case_names
from mc.campaign import read_histories, read_manifest, read_summary, run_campaign
from mc.campaign.fake import FakeRunner

BASE = "nominal" if "nominal" in builtin_case_names() else "paper_table"
SPEC = f"""base = "{BASE}"
design = "lhs"
[params]
masses_kg = {{ dist = "normal", sigma_rel = 0.01, truncate_sigma = 3 }}
cm_offset_dir = {{ dist = "sphere" }}
t_e_s = {{ dist = "uniform", half_width = 1 }}
"""
N, CHUNK = 48, 4
SCRIPT = """
import sys
from mc.campaign import run_campaign
from mc.campaign.fake import FakeRunner
run_campaign(sys.argv[1], {n}, sys.argv[2], seed=11, chunk_size={chunk}, runner=FakeRunner(sleep_s=0.03),
             progress="none", resume=True)
""".format(n=N, chunk=CHUNK)


def _start(spec: Path, out: Path, script: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(script), str(spec), str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )


def _kill_after(proc: subprocess.Popen, out: Path, n_records: int, timeout: float = 60.0) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        recs = list((out / "chunks").glob("chunk-*.json")) if (out / "chunks").is_dir() else []
        if len(recs) >= n_records:
            break
        if proc.poll() is not None:
            pytest.fail(f"campaign ended before it was killed: {proc.stderr.read().decode()[-2000:]}")
        time.sleep(0.01)
    else:
        proc.kill()
        pytest.fail("campaign made no progress")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    return len(list((out / "chunks").glob("chunk-*.json")))


def test_sigkill_and_resume_equals_uninterrupted(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    script = tmp_path / "campaign.py"
    script.write_text(SCRIPT)
    out = tmp_path / "killed"

    _kill_after(_start(spec, out, script), out, 3)
    m = read_manifest(out)
    assert m["status"] == "running"  # died without finishing
    done1 = len(list((out / "chunks").glob("chunk-*.json")))
    assert done1 < N // CHUNK

    # resume in a subprocess and kill it again, later
    _kill_after(_start(spec, out, script), out, done1 + 3)
    done2 = len(list((out / "chunks").glob("chunk-*.json")))
    assert done1 < done2 < N // CHUNK

    res = run_campaign(spec, N, out, seed=11, runner=FakeRunner(), progress="none", resume=True)
    assert res.complete and res.chunks_skipped >= done2 and res.chunks_run == N // CHUNK - res.chunks_skipped

    ref = tmp_path / "ref"
    run_campaign(spec, N, ref, seed=11, chunk_size=CHUNK, runner=FakeRunner(), progress="none")
    a, b = read_summary(out), read_summary(ref)
    assert a["run_id"].tolist() == list(range(N))  # none lost, none duplicated
    pd.testing.assert_frame_equal(a, b)
    pd.testing.assert_frame_equal(read_histories(out), read_histories(ref))
    # the directory, read as a plain parquet dataset, holds exactly N rows (no stray temporaries)
    assert len(pd.read_parquet(out / "summary")) == N
    assert not [p for p in out.rglob("*") if ".tmp-" in p.name]
    m = read_manifest(out)
    assert m["status"] == "complete" and sum(c["rows"] for c in chunk_list(out)) == N
