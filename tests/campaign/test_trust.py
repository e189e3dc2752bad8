"""Issue 29 (trustworthy anywhere): what the bad-input table cannot hold as one row each.

Side files repaired by --resume (B.6), the sweep's own lock (B.8), deterministic sequential stopping
(A.3), the numeric stack in the manifest (A.2)."""

from __future__ import annotations

import logging
from pathlib import Path

from tests.helpers.fake_campaign import chunk_list
from mc.analysis.dataset_reader import open_campaign
from mc.campaign import run_campaign
from mc.campaign.fake import FakeRunner

SPEC = 'base = "nominal"\n[params]\nt_e_s = { dist = "uniform", half_width = 1 }\n'


def test_resume_repairs_a_truncated_nominal(tmp_path, caplog):
    """B.6: `mc run --resume` checks nominal.parquet against its record and flies the nominal again when it
    is damaged (it used to keep it, and mc report then died of an ArrowInvalid traceback)."""
    (tmp_path / "s.toml").write_text(SPEC)
    out = tmp_path / "c"
    kw = dict(seed=1, chunk_size=4, runner=FakeRunner(), progress="none")
    run_campaign(tmp_path / "s.toml", 8, out, **kw)
    good = (out / "nominal.parquet").read_bytes()
    (out / "nominal.parquet").write_bytes(good[:50])
    with caplog.at_level(logging.WARNING):
        run_campaign(tmp_path / "s.toml", 8, out, resume=True, **kw)
    assert "nominal.parquet has 50 bytes" in caplog.text and "flying the nominal again" in caplog.text
    assert (out / "nominal.parquet").read_bytes() == good  # the same nominal, flown again
    assert open_campaign(out).n == 8


HOLD = """
import sys, time
from mc.campaign.dataset_store import campaign_lock
with campaign_lock(sys.argv[1], "mc sweep"):
    print("held", flush=True)
    time.sleep(600)
"""


def test_a_second_sweep_on_a_held_folder_is_refused_and_changes_nothing(tmp_path):
    """B.8: a sweep holds its folder's lock; a second `mc sweep` on it is refused at once (it used to
    rewrite sweep.json to 'incomplete' and resume finished points) and leaves sweep.json as it was."""
    import subprocess
    import sys

    import pytest

    from tests.campaign.test_sweep import FAKE, _fake_nominal, _write

    from mc.campaign.sweep_run import run_sweep
    from mc.campaign.dataset_store import CampaignLocked

    sw = _write(tmp_path, n=20, values=[0.1, 0.5])
    out = tmp_path / "out"
    run_sweep(sw, out, runner=FAKE, nominal=_fake_nominal, progress="none")
    before = (out / "sweep.json").read_bytes()
    h = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert h.stdout.readline().strip() == "held"
        with pytest.raises(CampaignLocked, match=r"locked by another writer \(pid \d+ on host .*mc sweep since"):
            run_sweep(sw, out, runner=FAKE, nominal=_fake_nominal, progress="none")
    finally:
        h.kill()
        h.wait()
    assert (out / "sweep.json").read_bytes() == before


# --- A.3: deterministic sequential stopping ---------------------------------------------------------------
REQ_OK = '[[check]]\nname = "completed"\ncolumn = "status"\nop = "=="\nvalue = 0\nreason = "r"\n'
HALF = frozenset(i for i in range(100) if i % 10 < 5)  # half of every chunk of 10 fails
# at 20 %/90 %: 5/10 and 10/20 are undecided, 15/30 is a FAIL, 20/40 too: the first decided look is n = 30;
# chunk 1 is slow, so with two workers chunks 2 and 3 finish before it (a look at the prefix on arrival
# would first see 40 runs)
SEQ_RUNNER = dict(fail_ids=HALF, slow_ids=frozenset({10}), slow_s=0.6)


def _seq_campaign(tmp_path, out, jobs=1, resume=False, runner=None):
    from mc.campaign.dataset_store import read_summary
    from mc.campaign.fake import FakeRunner
    from mc.cli.campaign import sequential_stop

    (tmp_path / "s.toml").write_text(SPEC)
    (tmp_path / "r.toml").write_text(REQ_OK)
    stop, state = sequential_stop(tmp_path / "r.toml", 0.2, 0.9, log=lambda m: None)
    res = run_campaign(
        tmp_path / "s.toml",
        100,
        out,
        seed=5,
        chunk_size=10,
        jobs=jobs,
        backend="threads",
        resume=resume,
        runner=runner or FakeRunner(**SEQ_RUNNER),
        progress="none",
        stop=stop,
    )
    assert res.stopped
    ids = read_summary(out)["run_id"].tolist()
    return state["n"], state["k"], state["verdict"], state["looks"], ids


CHILD = """
import sys
from mc.campaign import run_campaign
from mc.campaign.fake import FakeRunner
from mc.cli.campaign import sequential_stop
stop, state = sequential_stop(sys.argv[2] + "/r.toml", 0.2, 0.9, log=lambda m: None)
run_campaign(sys.argv[2] + "/s.toml", 100, sys.argv[1], seed=5, chunk_size=10, jobs=2, backend="threads",
             runner=FakeRunner(fail_ids=frozenset(i for i in range(100) if i % 10 < 5), sleep_s=0.05),
             progress="none", stop=stop)
"""


def test_until_decided_stops_at_the_same_look_whatever_the_order_of_chunks(tmp_path):
    """A.3: the looks are taken at fixed chunk boundaries in run-id order, so one worker, two workers whose
    chunks finish out of order, and a SIGKILLed campaign resumed all stop at the same look (n = 30, FAIL),
    with the same looks and the same stored runs (the chunks finished beyond the decision are dropped)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    want = (30, 15, "FAIL", [[10, 5], [20, 10], [30, 15]], list(range(30)))
    assert _seq_campaign(tmp_path, tmp_path / "j1", jobs=1) == want
    assert _seq_campaign(tmp_path, tmp_path / "j2", jobs=2) == want
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(out), str(tmp_path)], env=env, start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (out / "chunks" / "chunk-00000.json").is_file():
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _seq_campaign(tmp_path, out, jobs=2, resume=True) == want
    assert _seq_campaign(tmp_path, out, jobs=1, resume=True) == want  # resuming a stopped one: the same look


SWEEP_CHILD = """
import sys
from mc.campaign.fake import FakeRunner
from mc.campaign.sweep_run import run_sweep
from tests.campaign.test_sweep import _fake_nominal, _sequential
run_sweep(sys.argv[1], sys.argv[2], jobs=2, backend="threads", nominal=_fake_nominal, progress="none",
          runner=FakeRunner(fail_if_below=("v_sep_mps", "T_min_N"), sleep_s=0.02), stop_for=_sequential())
"""


def _seq_points(sw, out, jobs, runner):

    from tests.campaign.test_sweep import _fake_nominal, _sequential

    from mc.campaign.sweep_run import run_sweep

    m = run_sweep(
        sw,
        out,
        jobs=jobs,
        backend="threads",
        runner=runner,
        nominal=_fake_nominal,
        progress="none",
        stop_for=_sequential(),
    )
    assert m["status"] == "complete"
    return [(p["label"], p["sequential"], p["counts"]) for p in m["points"]]


def test_until_decided_sweep_is_the_same_with_one_or_two_workers_and_after_sigkill(tmp_path):
    """A.3 for sweeps: every point's stopping point, verdict and counts are the same with one worker, with
    two whose chunks finish out of order, and after a SIGKILL in the middle and a resume."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from tests.campaign.test_sweep import _write

    from mc.campaign.fake import FakeRunner

    sw = _write(tmp_path, n=80, values=[0.1, 0.6], extra="until_decided = true")
    slow = FakeRunner(fail_if_below=("v_sep_mps", "T_min_N"), slow_ids=frozenset({10}), slow_s=0.4)
    want = _seq_points(sw, tmp_path / "j1", 1, slow)
    assert {p[1]["verdict"] for p in want} == {"PASS", "FAIL"}, want
    assert _seq_points(sw, tmp_path / "j2", 2, slow) == want
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    args = [sys.executable, "-c", SWEEP_CHILD, str(sw), str(out), str(Path(__file__).parent)]
    proc = subprocess.Popen(args, env=env, start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (out / "points" / "p000" / "chunks" / "chunk-00001.json").is_file():
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _seq_points(sw, out, 2, slow) == want


# --- A.2: the numeric stack of every chunk, and what a resume or rerun on another one says ----------------
def test_manifest_records_the_numeric_stack_and_a_resume_elsewhere_warns(tmp_path, caplog):
    """Every chunk names the numeric stack it was computed on (CPU model and features, numba target,
    numpy/numba/llvmlite/scipy, libm), the manifest holds the stacks; a resume on another stack (here: chunk
    0's record says it came from an AVX-512 host) warns that the bits agree only to the cross-stack
    tolerance, and mc rerun then compares to that tolerance, not bit for bit."""
    import json

    from mc.campaign.api import compare_rerun, rerun_stack_differences
    from mc.campaign.numeric_stack import CROSS_STACK_TOLERANCE, numeric_stack

    (tmp_path / "s.toml").write_text(SPEC)
    out = tmp_path / "c"
    kw = dict(seed=1, chunk_size=4, runner=FakeRunner(), progress="none")
    run_campaign(tmp_path / "s.toml", 8, out, **kw)
    here = numeric_stack()
    m = json.loads((out / "manifest.json").read_text())
    assert m["numeric_stacks"] == {here["id"]: here} and {c["stack"] for c in chunk_list(out)} == {here["id"]}
    assert {"cpu_model", "cpu_flags", "numba_target", "numpy", "numba", "llvmlite", "scipy", "libm"} <= set(here)
    assert rerun_stack_differences(out, 5) == []
    other = {**here, "numba_target": "icelake-server", "cpu_flags": ["avx512f"], "id": "0ther5tack00"}
    m["numeric_stacks"] = {other["id"]: other}
    (out / "manifest.json").write_text(json.dumps(m))
    for k in (0, 1):
        rec = json.loads((out / "chunks" / f"chunk-0000{k}.json").read_text())
        rec["stack"] = other["id"]
        (out / "chunks" / f"chunk-0000{k}.json").write_text(json.dumps(rec))
    (out / "chunks" / "chunk-00001.json").unlink()  # chunk 1 is computed again, here
    with caplog.at_level(logging.WARNING):
        run_campaign(tmp_path / "s.toml", 8, out, resume=True, **kw)
    assert "is on another numeric stack than the campaign's first chunks" in caplog.text
    assert "numba_target 'icelake-server' -> " in caplog.text
    m = json.loads((out / "manifest.json").read_text())
    assert set(m["numeric_stacks"]) == {other["id"], here["id"]}
    assert [c["stack"] for c in chunk_list(out)] == [other["id"], here["id"]]
    assert any(d.startswith("numba_target") for d in rerun_stack_differences(out, 2))
    assert rerun_stack_differences(out, 5) == []

    class Out:
        summary = {"status": 0, "omega_final": 1.0005, "steps": 1010}

    row = {"status": 0, "omega_final": 1.0, "steps": 1000}
    assert compare_rerun(row, Out()) == ["omega_final", "steps"]  # the same stack: bit for bit
    assert compare_rerun(row, Out(), CROSS_STACK_TOLERANCE) == []  # another: 1e-3 and 2 %


def test_until_decided_flag_is_the_key_for_a_refined_grid(tmp_path):
    """C.11: `mc sweep --until-decided` on a file with design.refine but no until_decided key is accepted
    (the help says the flag equals the key); without the flag the file is refused as before."""

    import pytest

    from tests.campaign.test_sweep import _write_adaptive

    from mc.campaign.sweep_run import SweepError, load_sweep

    sw = _write_adaptive(tmp_path, refine=1)
    sw.write_text(sw.read_text().replace("until_decided = true\n", ""))
    with pytest.raises(SweepError, match="design.refine: needs until_decided = true"):
        load_sweep(sw)
    s = load_sweep(sw, until_decided=True)
    assert s.until_decided and s.refine == 1


def test_ctrl_c_before_a_points_first_chunk_is_an_interruption_of_the_sweep(tmp_path, capsys):
    """C.11: Ctrl-C before a sweep point's first chunk is an interruption (mc sweep exits 130, it exited 2),
    and the closing line says to run the same mc sweep again (mc sweep has no --resume)."""

    from tests.campaign.test_sweep import _fake_nominal, _write

    from mc.campaign.sweep_run import run_sweep

    class CtrlC(FakeRunner):
        def __call__(self, case):
            raise KeyboardInterrupt

    sw = _write(tmp_path, n=20, values=[0.1, 0.5])
    m = run_sweep(sw, tmp_path / "out", runner=CtrlC(), nominal=_fake_nominal, progress="log")
    err = capsys.readouterr().err
    assert m["interrupted"] and m["status"] == "incomplete"
    assert "run the same mc sweep command again to continue" in err and "--resume" not in err, err


def test_mc_sweep_interrupted_before_a_points_first_chunk_exits_130(tmp_path, capsys, monkeypatch):
    """C.11 through the command line: a point interrupted before its first chunk leaves a campaign folder
    with a manifest and no summary (status incomplete, 0 done).  mc sweep exited 2 on it ("no
    summary/part-*.parquet"), and the report of a sweep without any run raised KeyError 'verdict'.  Now it
    exits 130, the table and the report say "(no runs yet)", and the same command then finishes the sweep."""
    import json

    from tests.campaign.test_sweep import _fake_nominal, _write

    import mc.campaign.sweep_run as sr
    from mc.cli import main

    class CtrlC(FakeRunner):
        def __call__(self, case):
            raise KeyboardInterrupt

    runner = {"now": CtrlC()}
    real = sr.run_sweep
    monkeypatch.setattr(
        sr, "run_sweep", lambda *a, **kw: real(*a, **{**kw, "runner": runner["now"], "nominal": _fake_nominal})
    )
    sw = _write(tmp_path, n=20, values=[0.1, 0.5])
    out = tmp_path / "out"
    for extra in ([], ["--no-report"]):
        capsys.readouterr()
        assert main(["sweep", str(sw), "--out", str(out), "--progress", "none", *extra]) == 130
        cap = capsys.readouterr()
        assert "error" not in cap.err and "T_min_N=0.1    0  (no runs yet)" in cap.out, cap
        pt = json.loads((out / "sweep.json").read_text())["points"][0]
        assert pt["status"] == "incomplete" and pt["counts"]["done"] == 0
    html = (out / "report" / "index.html").read_text()
    assert "INCOMPLETE SWEEP" in html and "No pair of neighbouring points with runs yet" in html
    runner["now"] = FakeRunner()
    assert main(["sweep", str(sw), "--out", str(out), "--progress", "none"]) in (0, 1)
    assert json.loads((out / "sweep.json").read_text())["status"] == "complete"


def test_ctrl_c_while_joblib_starts_its_workers_stays_an_interruption(monkeypatch):
    """C.11, the loky path: Ctrl-C while the loky executor is still starting makes joblib's abort fail in
    its turn (RuntimeError: cannot join thread before it is started), which replaced the interruption by a
    traceback and removed the point's campaign.  iter_chunk_results raises the interruption itself (the
    same object: SIGTERM's mc.errors.Terminated stays one)."""
    import joblib
    import pytest

    from mc.campaign import backends
    from mc.errors import Terminated

    for ki in (KeyboardInterrupt(), Terminated()):

        class Parallel:
            def __init__(self, **kw):
                pass

            def __call__(self, tasks, ki=ki):
                try:
                    raise ki
                except KeyboardInterrupt:
                    raise RuntimeError("cannot join thread before it is started") from None

        monkeypatch.setattr(joblib, "Parallel", Parallel)
        with pytest.raises(KeyboardInterrupt) as got:
            list(backends.iter_chunk_results(iter([]), jobs=2, backend="threads"))
        assert got.value is ki
    err = RuntimeError("unrelated")
    assert backends._interrupt_behind(err) is None and backends._interrupt_behind(ki) is ki


def test_lock_takeover_says_whether_its_holder_still_runs():
    """C.11: taking over a lock whose holder is a live process on this host no longer says that process
    "ended without releasing it"; a pid that is gone still does."""
    import json
    import os
    import socket
    import subprocess
    import sys

    from mc.campaign.dataset_store.lock import _takeover_text

    def raw(pid):
        return json.dumps({"pid": pid, "host": socket.gethostname()}).encode()

    assert "still running but no longer holds it" in _takeover_text(raw(os.getpid()))
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    assert "ended without releasing it" in _takeover_text(raw(int(gone.stdout)))
    assert "ended without releasing it" in _takeover_text(b"not json")
