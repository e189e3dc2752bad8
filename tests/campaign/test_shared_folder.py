"""Issue 20, the quick half: a lock per campaign folder, --out that never replaces a file mc did not write,
SIGTERM handled like Ctrl-C (mc run, mc report), nothing printed after the error line on a full disk, and a
dask cluster of one worker thread that runs the chunks on the cluster (and the manifest says so)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest

from mc.campaign import read_manifest, run_campaign
from mc.campaign import dataset_store as ds
from mc.campaign.fake import FakeRunner
from mc.cli import main
from mc.errors import EXIT_INTERRUPTED

SPEC = 'base = "nominal"\n[params]\nt_e_s = { dist = "uniform", half_width = 1 }\n'

# `mc ...` in a subprocess whose simulator is the fake runner (cheap; sleep_s per run), in the mc process and
# in its loky workers alike (a sitecustomize on PYTHONPATH, which the workers inherit)
SITECUSTOMIZE = """
import os, time
from mc.campaign import execute
from mc.campaign.fake import FakeRunner
GATE = {gate!r}  # a file the runs wait for ("" = none): holds a writer in its runs as long as a test needs


def _run(self, case):
    t0 = time.monotonic()
    while GATE and not os.path.exists(GATE) and time.monotonic() - t0 < 300:
        time.sleep(0.01)
    return FakeRunner(sleep_s={sleep})(case)


execute.SimulatorRunner.__call__ = _run
"""
FAKE_MC = """
import sys
{extra}
from mc.cli import main
sys.exit(main(sys.argv[1:]))
"""

HOLDER = """
import sys, time
from pathlib import Path
from mc.campaign.dataset_store import campaign_lock
out = Path(sys.argv[1])
with campaign_lock(out, "mc run"):
    (out / ".manifest.json.tmp-999999").write_text("a live writer's temporary")
    print("held", flush=True)
    time.sleep(600)
"""


@pytest.fixture
def spec(tmp_path):
    p = tmp_path / "spec.toml"
    p.write_text(SPEC)
    return p


def _script(tmp_path: Path, sleep: float = 0.0, extra: str = "", gate: str = "") -> Path:
    site = tmp_path / "site"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE.format(sleep=sleep, gate=gate))
    s = tmp_path / "fake_mc.py"
    s.write_text(FAKE_MC.format(extra=textwrap.dedent(extra)))
    return s


def _env(tmp_path: Path) -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "site"), os.environ.get("PYTHONPATH", "")])}


def _tree(root: Path) -> dict:
    return {
        str(p.relative_to(root)): (p.stat().st_size, p.read_bytes() if p.is_file() else b"")
        for p in sorted(root.rglob("*"))
    }


def _holder(out: Path) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    return p


# --- the lock ------------------------------------------------------------------------------------------
def test_second_writer_refused_naming_the_holder_and_its_temporaries_kept(spec, tmp_path, capsys):
    out = tmp_path / "c"
    run_campaign(spec, 8, out, seed=1, chunk_size=4, runner=FakeRunner(), progress="none")
    holder = _holder(out)
    try:
        before = _tree(out)
        rc = main(["run", str(spec), "-n", "8", "--seed", "1", "--out", str(out), "--resume"])
        err = capsys.readouterr().err
        assert rc == 2, err
        lines = [ln for ln in err.splitlines() if ln.strip() and ": warning: " not in ln]  # the level warning aside
        assert len(lines) == 1, err
        assert lines[0].startswith(
            f"mc run: error: {out}: locked by another writer (pid {holder.pid} on host "
            f"{socket.gethostname()}, mc run since "
        ), lines[0]
        assert _tree(out) == before  # its temporary is still there, nothing changed
        assert (out / ".manifest.json.tmp-999999").is_file()
    finally:
        holder.kill()
        holder.wait()


def test_stale_lock_after_sigkill_is_taken_over(spec, tmp_path, caplog):
    out = tmp_path / "c"
    run_campaign(spec, 8, out, seed=1, chunk_size=4, runner=FakeRunner(), progress="none")
    (out / "chunks" / "chunk-00001.json").unlink()  # one chunk left to do
    holder = _holder(out)
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    assert json.loads((out / ds.LOCK).read_text())["pid"] == holder.pid  # it never released it
    with caplog.at_level("WARNING", logger="mc.campaign.dataset_store"):
        res = run_campaign(spec, 8, out, seed=1, chunk_size=4, runner=FakeRunner(), progress="none", resume=True)
    assert res.complete and res.chunks_run == 1
    assert f"took over the lock of pid {holder.pid}" in caplog.text
    assert not (out / ".manifest.json.tmp-999999").exists()  # a dead writer's temporary is cleaned
    assert (out / ds.LOCK).read_text() == ""  # released cleanly


def test_two_writers_at_once_one_is_refused(spec, tmp_path):
    out = tmp_path / "c"
    gate = tmp_path / "go"  # the first writer's runs wait for it, so it holds the lock however slow b starts
    script = _script(tmp_path, gate=str(gate))
    cmd = [
        sys.executable,
        str(script),
        "run",
        str(spec),
        "-n",
        "40",
        "--chunk-size",
        "4",
        "--out",
        str(out),
        "--resume",
        "--progress",
        "none",
    ]
    a = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=_env(tmp_path))
    t0 = time.monotonic()
    while not (out / ds.MANIFEST).is_file():
        assert a.poll() is None and time.monotonic() - t0 < 60
        time.sleep(0.02)
    try:
        b = subprocess.run(cmd, stderr=subprocess.PIPE, text=True, timeout=120, env=_env(tmp_path))
    finally:
        gate.write_text("")  # now the first writer may run
    _, err_a = a.communicate(timeout=120)
    assert a.returncode == 0, err_a
    assert b.returncode == 2 and f"locked by another writer (pid {a.pid} on host" in b.stderr, b.stderr
    assert len(pd.read_parquet(out / "summary")) == 40


def test_a_campaign_that_fails_first_leaves_no_lock_file_nor_folder(spec, tmp_path):
    out = tmp_path / "new" / "c"

    @dataclass(frozen=True)
    class Boom:
        def __call__(self, case):
            raise SystemExit("boom")  # not a run's failure: the campaign itself stops

    with pytest.raises(SystemExit):
        run_campaign(spec, 4, out, runner=Boom(), progress="none")
    assert not (tmp_path / "new").exists()


def test_ctrl_c_before_the_first_manifest_leaves_no_lock_file_nor_folder(spec, tmp_path, monkeypatch):
    """A Ctrl-C between making a fresh campaign's folder and writing its first manifest (here: while the
    code revision is read) leaves nothing, so the same command can start again (issue 29's sweep Ctrl-C
    test hit this window under load: the point's folder stayed without a manifest and was refused)."""
    out = tmp_path / "new" / "c"

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(ds, "git_revision", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, 4, out, runner=FakeRunner(), progress="none")
    assert not (tmp_path / "new").exists()
    monkeypatch.undo()
    assert run_campaign(spec, 4, out, runner=FakeRunner(), progress="none").n_runs == 4


# --- --out never replaces what mc did not write ------------------------------------------------------
def test_out_replaces_mc_files_and_foreign_files_only_with_force(tmp_path, capsys):
    short = ["--set", "t_end_s=600"]  # a window the nominal program deploys in (fail-fast refuses 300 s)
    mine = tmp_path / "prog.parquet"
    assert main(["nominal", *short, "--out", str(mine)]) == 0
    assert main(["nominal", "--set", "t_end_s=650", "--out", str(mine)]) == 0  # mc's own file: replaced
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes")
    capsys.readouterr()
    assert main(["nominal", *short, "--out", str(notes)]) == 2
    assert "was not written by mc" in capsys.readouterr().err and notes.read_text() == "my notes"
    assert main(["nominal", *short, "--out", str(notes), "--force"]) == 0
    assert notes.read_bytes()[:4] == b"PAR1"


# --- SIGTERM like Ctrl-C ------------------------------------------------------------------------------
def test_sigterm_to_mc_run_keeps_chunks_says_interrupted_and_resume_completes(spec, tmp_path):
    out = tmp_path / "c"
    script = _script(tmp_path, sleep=0.05)
    cmd = [
        sys.executable,
        str(script),
        "run",
        str(spec),
        "-n",
        "60",
        "--chunk-size",
        "4",
        "--out",
        str(out),
        "--progress",
        "none",
    ]
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=_env(tmp_path))
    t0 = time.monotonic()
    while len(list((out / "chunks").glob("chunk-*.json")) if (out / "chunks").is_dir() else []) < 2:
        assert p.poll() is None and time.monotonic() - t0 < 60
        time.sleep(0.02)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == EXIT_INTERRUPTED, err
    lines = [ln for ln in err.splitlines() if ln.strip() and ": warning: " not in ln]  # the level warning aside
    assert len(lines) == 1 and lines[0].startswith("mc run: interrupted: ") and "--resume" in lines[0], err
    man = read_manifest(out)
    assert man["status"] == "interrupted" and man["counts"]["chunks_done"] >= 2
    r = subprocess.run(cmd + ["--resume"], stderr=subprocess.PIPE, text=True, timeout=120, env=_env(tmp_path))
    assert r.returncode == 0, r.stderr
    assert read_manifest(out)["status"] == "complete"


def test_sigterm_to_mc_report_removes_its_stage_folder(tmp_path):
    camp = tmp_path / "camp"
    (tmp_path / "spec.toml").write_text(SPEC)
    run_campaign(tmp_path / "spec.toml", 40, camp, seed=1, chunk_size=10, runner=FakeRunner(), progress="none")
    rep = tmp_path / "rep"
    p = subprocess.Popen(
        [sys.executable, "-m", "mc", "report", str(camp), "--out", str(rep)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    t0 = time.monotonic()
    while not list(rep.glob(".stage.tmp-*")) if rep.is_dir() else True:
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < 120
        time.sleep(0.01)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == EXIT_INTERRUPTED, err
    assert "mc report: interrupted" in err
    assert not rep.exists() or not list(rep.glob(".stage.tmp-*")), list(rep.iterdir())


# --- a full disk: the error line is the last ----------------------------------------------------------
def test_disk_full_error_is_the_last_line(spec, tmp_path):
    extra = """
    from mc.campaign.dataset_store import files as _ds
    from mc.errors import PathError
    _real, _n = _ds._atomic_bytes, [0]
    def _full(data, path):
        _n[0] += 1
        if _n[0] == 8:
            raise PathError(f"{path}: cannot write: No space left on device")
        return _real(data, path)
    _ds._atomic_bytes = _full
    """
    script = _script(tmp_path, sleep=0.02, extra=extra)
    out = tmp_path / "c"
    r = subprocess.run(
        [
            sys.executable,
            str(script),
            "run",
            str(spec),
            "-n",
            "60",
            "--chunk-size",
            "2",
            "--out",
            str(out),
            "--progress",
            "none",
            "--jobs",
            "2",
        ],
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        env=_env(tmp_path),
    )
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and ": warning: " not in ln]  # the level warning aside
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "No space left on device" in lines[0], r.stderr
    assert read_manifest(out)["status"] == "incomplete"


# --- a cluster of one worker thread ------------------------------------------------------------------
@dataclass(frozen=True)
class WhereRunner:
    """FakeRunner that records the thread it ran in."""

    def __call__(self, case):
        out = FakeRunner()(case)
        out.summary["thread"] = threading.current_thread().name
        return out


def test_one_thread_cluster_runs_the_chunks_on_the_cluster(spec, tmp_path):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cl:
        res = run_campaign(
            spec,
            6,
            tmp_path / "c",
            chunk_size=2,
            runner=WhereRunner(),
            backend="dask",
            scheduler=cl.scheduler_address,
            progress="none",
        )
    assert res.complete
    threads = {json.loads(x)["thread"] for x in pd.read_parquet(tmp_path / "c" / "summary")["extra_json"]}
    assert threading.current_thread().name not in threads and all(
        "Dask-" in t or "worker" in t.lower() for t in threads
    ), threads
    ran = read_manifest(tmp_path / "c")["execution"]["ran"]
    assert ran["runs_on"] == "the dask workers" and ran["threads_at_start"] == 1 and ran["workers_at_start"] == 1


def test_jobs_1_says_it_runs_in_the_mc_process(spec, tmp_path):
    run_campaign(spec, 4, tmp_path / "c", runner=FakeRunner(), progress="none")
    assert read_manifest(tmp_path / "c")["execution"]["ran"]["runs_on"].startswith("the mc process")
    assert os.path.exists(tmp_path / "c" / ds.LOCK)


def test_sigterm_to_a_pipeline_is_passed_to_its_run_stage(spec, tmp_path):
    _script(tmp_path, sleep=0.05)  # the fake simulator for the stage's `mc run`
    (tmp_path / "p.toml").write_text(
        f'[run]\nspec = "{spec}"\nn = 60\nout = "c"\nargs = ["--chunk-size", "4", '
        f'"--progress", "none"]\n[report]\ncampaign = "c"\nout = "r"\n'
        f'[check]\ncampaign = "c"\nmax_failure_rate = 0.5\n'
    )
    p = subprocess.Popen(
        [sys.executable, "-m", "mc", "pipeline", "p.toml"],
        cwd=tmp_path,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(tmp_path),
    )
    out = tmp_path / "c"
    t0 = time.monotonic()
    while len(list((out / "chunks").glob("chunk-*.json")) if (out / "chunks").is_dir() else []) < 2:
        assert p.poll() is None and time.monotonic() - t0 < 60, p.communicate()
        time.sleep(0.02)
    p.send_signal(signal.SIGTERM)  # to the pipeline only, not to its process group
    _, err = p.communicate(timeout=90)
    assert p.returncode == EXIT_INTERRUPTED, err
    assert "mc run: interrupted: " in err and "mc pipeline: interrupted" in err, err
    assert read_manifest(out)["status"] == "interrupted"
