"""Every printing command is safe in a pipe that closes early (`mc ... | head`): no traceback, exit 141."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from mc.campaign import run_campaign
from mc.campaign.fake import FakeRunner


@pytest.fixture(scope="module")
def camp(tmp_path_factory):
    d = tmp_path_factory.mktemp("pipe")
    (d / "spec.toml").write_text('base = "nominal"\n[params]\nt_e_s = { dist = "uniform", half_width = 1 }\n')
    run_campaign(d / "spec.toml", 8, d / "camp", seed=1, chunk_size=4, runner=FakeRunner(), progress="none")
    return d / "camp"


@pytest.mark.parametrize(
    "args", [["params"], ["--help"], ["check", "{camp}", "--json"], ["sensitivity", "{camp}", "--n-boot", "10"]]
)
def test_closed_stdout_is_quiet(camp, args):
    r, w = os.pipe()
    os.close(r)  # the reader is gone before the first byte: every write hits EPIPE
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "mc", *[a.format(camp=camp) for a in args]],
            stdout=w,
            stderr=subprocess.PIPE,
            timeout=120,
        )
    finally:
        os.close(w)
    err = proc.stderr.decode()
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    # argparse's --help swallows the closed pipe itself and exits 0; the commands exit 141 (128 + SIGPIPE)
    assert proc.returncode == (0 if "--help" in args else 141), (proc.returncode, err)
