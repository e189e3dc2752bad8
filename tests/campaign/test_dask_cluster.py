"""A real dask cluster, shared safely (issue 20).  Marked slow; CI runs it (.ci/run).

The two workers run where mc's process id means nothing: in their own PID namespaces
(``unshare --pid --fork``, as root), else with an ``os.kill`` that finds no foreign process (a
``--preload`` module): before issue 20 every worker polled mc's pid with ``os.kill(pid, 0)``, did not
find it and exited, and ``mc run --scheduler`` hung.  Checked here:

* ``mc run -n 40 --scheduler ...`` finishes and its dataset equals the same campaign on ``--jobs 2``;
  the manifest says the chunks ran on the cluster's workers;
* the workers are alive afterwards (same addresses: not restarted) and a second client's scattered,
  published data is intact;
* a worker SIGKILLed in the middle of a campaign is replaced by its nanny and its chunk rescheduled;
  a SIGKILLed scheduler ends ``mc run`` with one line naming the address and the chunks kept, exit 3
  (mc/errors.py), and ``--resume`` on another backend (loky) completes a dataset identical to the
  reference.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest

from mc.errors import EXIT_SCHEDULER_LOST

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "dispersions" / "default.toml"
BIN = Path(sys.executable).parent
N = 40

BLIND_KILL = '''"""Preloaded into a dask worker: os.kill(pid, 0) finds no process but its own (another host)."""
import os
_real_kill = os.kill
def _blind_kill(pid, sig):
    if sig == 0 and pid != os.getpid():
        raise ProcessLookupError(pid)
    return _real_kill(pid, sig)
os.kill = _blind_kill
'''


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pid_namespace_works() -> bool:
    if shutil.which("unshare") is None or os.geteuid() != 0:
        return False
    return subprocess.run(["unshare", "--pid", "--fork", "--kill-child", "true"], capture_output=True).returncode == 0


class Cluster:
    """A dask scheduler and 2 single-thread workers (with nannies), each in its own PID namespace."""

    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.namespaced = _pid_namespace_works()
        self.scheduler = None
        self.workers: list[subprocess.Popen] = []

    def start(self) -> "Cluster":
        log = open(self.tmp / "scheduler.log", "wb")
        self.scheduler = subprocess.Popen(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(self.port), "--no-dashboard"],
            stdout=log,
            stderr=log,
        )
        pre = self.tmp / "blind_kill.py"
        pre.write_text(BLIND_KILL)
        for i in range(2):
            cmd = [
                str(BIN / "dask"),
                "worker",
                self.address,
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--no-dashboard",
                "--death-timeout",
                "60",
            ]
            cmd = (
                ["unshare", "--pid", "--fork", "--kill-child"] + cmd
                if self.namespaced
                else cmd + ["--preload", str(pre)]
            )
            wlog = open(self.tmp / f"worker{i}.log", "wb")
            self.workers.append(subprocess.Popen(cmd, stdout=wlog, stderr=wlog))
        self.client().wait_for_workers(2, timeout=120)
        return self

    def client(self):
        from dask.distributed import Client

        if not hasattr(self, "_client"):
            self._client = Client(self.address, timeout="30s", set_as_default=False)
        return self._client

    def worker_addresses(self) -> list[str]:
        return sorted(self.client().nthreads())

    def worker_processes(self) -> list[psutil.Process]:
        """The worker processes proper (children of the nannies), not the nannies."""
        procs = []
        for w in self.workers:
            for p in psutil.Process(w.pid).children(recursive=True):
                try:
                    if "spawn_main" in " ".join(p.cmdline()) and "resource_tracker" not in " ".join(p.cmdline()):
                        procs.append(p)
                except psutil.NoSuchProcess:
                    pass
        return procs

    def stop(self) -> None:
        if hasattr(self, "_client"):
            try:
                self._client.close(timeout=5)
            except Exception:  # noqa: BLE001 - the scheduler may be gone already
                pass
        for p in self.workers + [self.scheduler]:
            if p is not None and p.poll() is None:
                p.terminate()
        for p in self.workers + [self.scheduler]:
            if p is not None:
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()


def _mc(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [str(BIN / "mc"), *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw
    )


def _summary(out: Path) -> pd.DataFrame:
    df = pd.read_parquet(out / "summary").sort_values("run_id").reset_index(drop=True)
    return df.drop(columns=["wall_s"])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "jobs2"
    p = _mc("run", SPEC, "-n", N, "--jobs", 2, "--out", out, "--progress", "none")
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    return out


def test_campaign_on_workers_that_cannot_see_mc_leaves_them_and_other_clients_alone(reference, tmp_path):
    cl = Cluster(tmp_path).start()
    try:
        before = cl.worker_addresses()
        assert len(before) == 2
        client = cl.client()
        theirs = client.scatter(list(range(1000)), broadcast=True)  # another user's data on the workers
        client.publish_dataset(theirs=theirs)
        out = tmp_path / "cluster"
        p = _mc("run", SPEC, "-n", N, "--scheduler", cl.address, "--out", out, "--progress", "none")
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
        pd.testing.assert_frame_equal(_summary(out), _summary(reference))
        ran = __import__("json").loads((out / "manifest.json").read_text())["execution"]["ran"]
        assert ran["runs_on"] == "the dask workers" and ran["threads_at_start"] == 2, ran
        time.sleep(3)  # what used to kill them: mc is gone now
        assert all(w.poll() is None for w in cl.workers), "a worker exited after the campaign"
        assert cl.worker_addresses() == before, "a worker was restarted"
        assert sum(client.gather(client.get_dataset("theirs"))) == sum(range(1000))
    finally:
        cl.stop()


def _wait_chunks(out: Path, k: int, proc: subprocess.Popen, limit_s: float = 300) -> None:
    t0 = time.monotonic()
    while len(list((out / "chunks").glob("chunk-*.json"))) < k if (out / "chunks").is_dir() else True:
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        assert time.monotonic() - t0 < limit_s, "no progress"
        time.sleep(0.1)


def test_killed_worker_is_replaced_and_lost_scheduler_is_one_line_then_resume_on_loky(reference, tmp_path):
    cl = Cluster(tmp_path).start()
    out = tmp_path / "lost"
    try:
        p = _mc("run", SPEC, "-n", N, "--scheduler", cl.address, "--out", out, "--progress", "none", "--chunk-size", 2)
        _wait_chunks(out, 1, p)
        victims = cl.worker_processes()
        assert victims, "no worker process found"
        victims[0].send_signal(signal.SIGKILL)  # a worker dies mid-campaign: its nanny restarts it
        _wait_chunks(out, 4, p)
        cl.scheduler.send_signal(signal.SIGKILL)  # then the scheduler goes
        _, err = p.communicate(timeout=180)
    finally:
        cl.stop()
    lines = [
        ln for ln in err.splitlines() if ln.strip() and not ln.startswith("[mc] compiling") and ": warning: " not in ln
    ]
    assert p.returncode == EXIT_SCHEDULER_LOST, err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"mc run: error: --scheduler {cl.address}: lost the scheduler"), lines[0]
    assert "chunks kept in" in lines[0] and "--resume" in lines[0], lines[0]
    man = __import__("json").loads((out / "manifest.json").read_text())
    assert man["status"] == "incomplete" and man["counts"]["chunks_done"] >= 4
    r = _mc("run", SPEC, "-n", N, "--out", out, "--resume", "--jobs", 2, "--progress", "none", "--chunk-size", 2)
    _, err = r.communicate(timeout=600)
    assert r.returncode == 0, err
    pd.testing.assert_frame_equal(_summary(out), _summary(reference))
