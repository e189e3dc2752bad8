"""The examples run as documented (README "From Python")."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_quickstart_runs(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "quickstart.py"), str(tmp_path)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert "campaign: 6 runs, 0 crashed" in r.stdout
    assert "verdict: not PASS (exit code 1)" in r.stdout  # 6 runs cannot show 1 % at 95 % confidence
    assert (tmp_path / "L_1.png").stat().st_size > 10_000
    assert (tmp_path / "campaign" / "nominal.parquet").is_file()
