"""A SIGKILL of a campaign's main process takes its loky workers (and their resource trackers) with it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

SCRIPT = """
import sys
from mc.campaign import run_campaign
from mc.campaign.fake import FakeRunner
run_campaign(sys.argv[1], 400, sys.argv[2], seed=1, chunk_size=2, jobs=2, runner=FakeRunner(sleep_s=0.2),
             progress="none")
"""


def test_workers_exit_when_the_main_process_is_killed(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('base = "nominal"\n[params]\nt_e_s = { dist = "uniform", half_width = 1 }\n')
    script = tmp_path / "camp.py"
    script.write_text(SCRIPT)
    out = tmp_path / "c"
    proc = subprocess.Popen(
        [sys.executable, str(script), str(spec), str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    kids = []
    try:
        t0 = time.monotonic()
        while not (out / "chunks").is_dir() or len(list((out / "chunks").glob("chunk-*.json"))) < 2:
            assert proc.poll() is None and time.monotonic() - t0 < 90, "campaign made no progress"
            time.sleep(0.05)
        kids = psutil.Process(proc.pid).children(recursive=True)
        assert len(kids) >= 2, kids  # two loky workers (plus resource trackers)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        gone, alive = psutil.wait_procs(kids, timeout=10)
        assert not alive, f"still alive 10 s after the parent's SIGKILL: {[p.pid for p in alive]}"
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in kids:  # do not leave our own leftovers behind when the test fails
            try:
                p.kill()
            except psutil.NoSuchProcess:
                pass


DASK_SCRIPT = """
import sys
from mc.campaign import run_campaign
from mc.campaign.fake import FakeRunner
if __name__ == "__main__":      # the LocalCluster's workers are spawned: they import this file
    run_campaign(sys.argv[1], 400, sys.argv[2], seed=1, chunk_size=2, jobs=2, backend="dask",
                 runner=FakeRunner(sleep_s=0.2), progress="none")
"""


@pytest.mark.slow
def test_local_dask_workers_exit_when_the_main_process_is_killed(tmp_path):
    """The workers of the LocalCluster mc starts itself do not watch mc's pid (no dask worker does, issue 20):
    they end with it through distributed's own parent pipe."""
    spec = tmp_path / "spec.toml"
    spec.write_text('base = "nominal"\n[params]\nt_e_s = { dist = "uniform", half_width = 1 }\n')
    script = tmp_path / "camp.py"
    script.write_text(DASK_SCRIPT)
    out = tmp_path / "c"
    proc = subprocess.Popen(
        [sys.executable, str(script), str(spec), str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    kids = []
    try:
        t0 = time.monotonic()
        while not (out / "chunks").is_dir() or len(list((out / "chunks").glob("chunk-*.json"))) < 2:
            assert proc.poll() is None and time.monotonic() - t0 < 120, "campaign made no progress"
            time.sleep(0.05)
        kids = psutil.Process(proc.pid).children(recursive=True)
        assert len(kids) >= 2, kids
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        gone, alive = psutil.wait_procs(kids, timeout=20)
        assert not alive, f"still alive 20 s after the parent's SIGKILL: {[p.pid for p in alive]}"
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in kids:
            try:
                p.kill()
            except psutil.NoSuchProcess:
                pass
