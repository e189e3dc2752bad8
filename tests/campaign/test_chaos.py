"""Chaos test: a campaign SIGKILLed at random moments (one of them in the middle of a chunk write), resumed
each time, ends identical to an uninterrupted one; chunk files truncated or corrupted on disk are caught by
their checksums, re-run, and the log says so.  Marked slow; CI runs it (.ci/run)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers.fake_campaign import chunk_list
from mc.campaign import read_histories, read_manifest, read_summary, run_campaign
from mc.campaign.fake import FakeRunner

pytestmark = pytest.mark.slow

SPEC = """base = "nominal"
design = "lhs"
[params]
masses_kg = { dist = "normal", sigma_rel = 0.01, truncate_sigma = 3 }
cm_offset_dir = { dist = "sphere" }
t_e_s = { dist = "uniform", half_width = 1 }
"""
N, CHUNK, SEED = 60, 4, 5
N_CHUNKS = N // CHUNK
SCRIPT = f"""
import sys
from mc.campaign import run_campaign
from mc.campaign.fake import FakeRunner
run_campaign(sys.argv[1], {N}, sys.argv[2], seed={SEED}, chunk_size={CHUNK}, runner=FakeRunner(sleep_s=0.02),
             progress="log", resume=True)
"""


def _records(out: Path) -> int:
    d = out / "chunks"
    return len(list(d.glob("chunk-*.json"))) if d.is_dir() else 0


def _run(script, spec, out, env=None, kill_after_s=None):
    """One `mc run`-like process; SIGKILLed after kill_after_s (measured from its first chunk record),
    or left to end by itself.  Returns (returncode, stderr)."""
    proc = subprocess.Popen(
        [sys.executable, str(script), str(spec), str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
        env={**os.environ, **(env or {})},
    )
    try:
        if kill_after_s is not None:
            n0, t0 = _records(out), time.monotonic()
            while _records(out) == n0:  # wait until this process has written a chunk
                assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
                assert time.monotonic() - t0 < 60, "no progress"
                time.sleep(0.005)
            time.sleep(kill_after_s)
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, err.decode()


def _same(out: Path, ref: Path) -> None:
    a, b = read_summary(out), read_summary(ref)
    assert a["run_id"].tolist() == list(range(N))  # none lost, none duplicated
    pd.testing.assert_frame_equal(a, b)
    pd.testing.assert_frame_equal(read_histories(out), read_histories(ref))
    assert not [p for p in out.rglob("*") if ".tmp-" in p.name]  # no stray temporaries
    m = read_manifest(out)
    assert m["status"] == "complete" and sum(c["rows"] for c in chunk_list(out)) == N


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("chaos")
    spec = d / "spec.toml"
    spec.write_text(SPEC)
    script = d / "campaign.py"
    script.write_text(SCRIPT)
    ref = d / "ref"
    run_campaign(spec, N, ref, seed=SEED, chunk_size=CHUNK, runner=FakeRunner(), progress="none")
    return d, spec, script, ref


def test_sigkill_at_random_moments_and_mid_write_then_resume_is_identical(setup):
    d, spec, script, ref = setup
    rng = random.Random(int(os.environ.get("MC_CHAOS_SEED", "20261215")))
    out = d / "killed"
    kills = 0
    for _ in range(3):  # three kills at random moments
        rc, _ = _run(script, spec, out, kill_after_s=rng.uniform(0.0, 0.25))
        if rc == -signal.SIGKILL:
            kills += 1
    assert 0 < _records(out) < N_CHUNKS
    # one kill in the middle of a chunk write: the process SIGKILLs itself with half of the N-th atomic
    # write on disk (write 1 is the manifest, then 3 per chunk: history part, summary part, record)
    j = rng.randrange(0, 2)
    before = _records(out)
    rc, _ = _run(script, spec, out, env={"MC_FAULT_KILL_AT_WRITE": str(1 + 3 * j + rng.choice((1, 2)))})
    assert rc == -signal.SIGKILL and kills + 1 >= 3
    assert [p for p in out.rglob("*") if ".tmp-" in p.name]  # a half-written temporary is left ...
    assert _records(out) == before + j  # ... and its chunk does not count
    rc, err = _run(script, spec, out)  # resume to the end
    assert rc == 0, err[-2000:]
    _same(out, ref)


def test_truncated_and_corrupted_chunk_files_are_detected_and_rerun(setup):
    d, spec, script, ref = setup
    out = d / "corrupt"
    rc, err = _run(script, spec, out)
    assert rc == 0, err
    summ = out / "summary" / "part-00002.parquet"
    summ.write_bytes(summ.read_bytes()[:100])  # truncated
    hist = out / "histories" / "part-00005.parquet"
    data = bytearray(hist.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte, same size
    hist.write_bytes(bytes(data))
    rc, err = _run(script, spec, out)
    assert rc == 0, err
    assert "chunk 2: summary/part-00002.parquet has 100 bytes" in err and "re-running the chunk" in err
    assert "chunk 5: histories/part-00005.parquet: sha256 checksum mismatch (corrupted)" in err
    _same(out, ref)


# --- issue 29, What to build 5: a sweep SIGKILLed at random moments, and the report on a full disk ---------
SWEEP_SCRIPT = """
import sys
from mc.campaign.fake import FakeRunner
from mc.campaign.sweep_run import run_sweep
from tests.campaign.test_sweep import _fake_nominal, _sequential
run_sweep(sys.argv[1], sys.argv[2], nominal=_fake_nominal, progress="none", stop_for=_sequential(),
          runner=FakeRunner(fail_if_below=("v_sep_mps", "T_min_N"), sleep_s=0.01))
"""


def _sweep_tables(out: Path) -> list:
    import json

    m = json.loads((out / "sweep.json").read_text())
    pts = [(p["label"], p["status"], p["sequential"], p["counts"]) for p in m["points"]]
    return [pts] + [read_summary(out / p["dir"]).drop(columns=["wall_s"]) for p in m["points"]]


def test_sweep_sigkilled_at_random_moments_five_times_ends_identical(tmp_path):
    """An until_decided sweep of three points SIGKILLed 5 times at random moments (0.2-1.5 s after its start,
    whatever it is writing: sweep.json, a point's manifest, a chunk), resumed each time, ends with the same
    points, verdicts, stopping points and tables as one uninterrupted run."""
    from tests.campaign.test_sweep import _fake_nominal, _sequential, _write

    from mc.campaign.sweep_run import run_sweep

    sw = _write(tmp_path, n=60, values=[0.05, 0.3, 0.6], extra="until_decided = true")
    runner = FakeRunner(fail_if_below=("v_sep_mps", "T_min_N"), sleep_s=0.01)
    ref = tmp_path / "ref"
    run_sweep(sw, ref, nominal=_fake_nominal, progress="none", stop_for=_sequential(), runner=runner)
    script = tmp_path / "sweep_child.py"
    script.write_text(SWEEP_SCRIPT)
    out, rng = tmp_path / "out", random.Random(29)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    for _ in range(5):
        proc = subprocess.Popen(
            [sys.executable, str(script), str(sw), str(out), str(Path(__file__).parent)],
            env=env,
            start_new_session=True,
            stderr=subprocess.DEVNULL,
        )
        t0 = time.monotonic()
        while not (out / "sweep.json").is_file() and proc.poll() is None and time.monotonic() - t0 < 60:
            time.sleep(0.01)  # from its first write on: its start-up costs seconds on a loaded machine
        time.sleep(rng.uniform(0.2, 1.5))
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    m = run_sweep(sw, out, nominal=_fake_nominal, progress="none", stop_for=_sequential(), runner=runner)
    assert m["status"] == "complete"
    a, b = _sweep_tables(ref), _sweep_tables(out)
    assert a[0] == b[0]
    for x, y in zip(a[1:], b[1:]):
        pd.testing.assert_frame_equal(x, y)


CTRL_C_SCRIPT = """
import sys
import mc.campaign.sweep_run as sr
from mc.campaign.fake import FakeRunner
from mc.cli import main
from tests.campaign.test_sweep import _fake_nominal
real = sr.run_sweep
sr.run_sweep = lambda *a, **kw: real(*a, **{**kw, "runner": FakeRunner(sleep_s=float(sys.argv[4])),
                                            "nominal": _fake_nominal})
sys.exit(main(["sweep", sys.argv[1], "--out", sys.argv[2], "--jobs", "2", "--progress", "log"]))
"""


def test_sweep_ctrl_c_before_a_points_first_chunk_exits_130_on_loky(tmp_path):
    """Issue 29 C.11 on the loky path, with real signals: SIGINT to mc sweep --jobs 2 at 0, 0.5 and 2 s
    after it announces point 1 (while loky starts its workers, and while they fly the first chunk of
    10 runs of 1 s each) exits 130 without a traceback and keeps the point's campaign; the same command
    then finishes the sweep."""
    import json

    from tests.campaign.test_sweep import _write

    sw = _write(tmp_path, n=20, values=[0.1, 0.5])
    script = tmp_path / "ctrl_c_child.py"
    script.write_text(CTRL_C_SCRIPT)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out, seen = tmp_path / "out", set()
    for delay in (0.0, 0.5, 2.0):
        proc = subprocess.Popen(
            [sys.executable, str(script), str(sw), str(out), str(Path(__file__).parent), "1.0"],
            env=env,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        line = proc.stderr.readline()  # "[mc sweep] point 1/2 ...": its nominal is done, its campaign starts
        assert "point 1/2" in line, line + proc.stderr.read()
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGINT)
        err = line + proc.stderr.read()
        assert proc.wait(timeout=120) == 130, err
        assert "Traceback" not in err and "error" not in err, err
        pt = json.loads((out / "sweep.json").read_text())["points"][0]
        seen.add(pt["status"])  # pending: stopped before its campaign began; incomplete: inside it, no chunk
        assert pt["status"] == "pending" or (out / pt["dir"] / "manifest.json").is_file(), (pt, err)
        assert pt["status"] == "pending" or pt["counts"]["done"] == 0, (pt, err)
    assert "incomplete" in seen, seen  # the case that exited 2: a point campaign interrupted before its first chunk
    proc = subprocess.run(
        [sys.executable, str(script), str(sw), str(out), str(Path(__file__).parent), "0"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    assert json.loads((out / "sweep.json").read_text())["status"] == "complete"


def test_report_on_a_full_disk_is_one_line_and_leaves_nothing(setup, tmp_path):
    """mc report onto a 64 KiB tmpfs: one line naming the disk, exit 2, no folder left behind (it died
    of an OSError 28 traceback in html.py).  Needs root for the mount (skipped otherwise)."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (not root)")
    try:
        camp = tmp_path / "camp"
        _, spec, _, _ = setup
        run_campaign(spec, 8, camp, seed=SEED, chunk_size=CHUNK, runner=FakeRunner(), progress="none")
        (mnt / "fill").write_bytes(bytes(40_000))
        p = subprocess.run(
            [sys.executable, "-m", "mc", "report", str(camp), "--out", str(mnt / "rep")],
            capture_output=True,
            text=True,
            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
        )
        err = [ln for ln in p.stderr.splitlines() if ln.strip() and not ln.startswith("[")]
        assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
        assert err == [f"mc report: error: {mnt / 'rep'}: cannot write the report: No space left on device"], err
        assert sorted(x.name for x in mnt.iterdir()) == ["fill"]
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_a_chunk_that_kills_its_dask_workers_is_one_line_exit_3(tmp_path, capsys):
    """C.10: a chunk one of whose runs ends its process kills every dask worker that tries it; dask then
    raises KilledWorker, which was a traceback: now one line naming the chunk, exit 3, earlier chunks kept."""
    from mc.errors import SchedulerLost

    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    with pytest.raises(SchedulerLost, match=r"chunk 1 killed every dask worker that ran it \(4 tries; KilledWorker\)"):
        run_campaign(
            spec,
            8,
            tmp_path / "c",
            seed=SEED,
            chunk_size=4,
            jobs=1,
            backend="dask",
            runner=FakeRunner(exit_ids=frozenset({5})),
            progress="none",
        )
