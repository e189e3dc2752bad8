"""Wall time and peak memory of `mc report` on a synthetic campaign (default N = 5000 runs,
1116 time points: the default output grid of `nominal`, 0.5 s to t_settle = 481 s and 10 s after, with
every history channel of the output contract) written in a temporary directory.

    .venv/bin/python benchmarks/bench_report.py [-n 5000] [--n-t 1116] [--memory-mb 512] [--keep DIR]

The report runs in a child process (``python -m mc report ...``, the same handler as
``mc report``); its peak resident memory is ``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss``.
"""
from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from _make_fake_campaign import make_fake_campaign  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=5000)
    ap.add_argument("--n-t", type=int, default=1116)
    ap.add_argument("--memory-mb", type=float, default=512.0)
    ap.add_argument("--n-boot", type=int, default=100)
    ap.add_argument("--keep", default=None, help="write the campaign and report here instead of a temp dir")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(a.keep) if a.keep else Path(tmp)
        camp, out = base / "runs" / "bench", base / "reports" / "bench"
        t0 = time.perf_counter()
        n_fail = max(1, a.n // 500)
        make_fake_campaign(camp, a.n, n_t=a.n_t, chunk_size=1000,
                           violate={"failed": list(range(7, 7 + 37 * n_fail, 37)), "spin": [5]})
        t_gen = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in camp.rglob("*.parquet")) / 2 ** 20
        cmd = [sys.executable, "-m", "mc", "report", str(camp), "--out", str(out), "--nominal",
               str(camp / "nominal.parquet"), "--memory-mb", str(a.memory_mb), "--n-boot", str(a.n_boot)]
        t0 = time.perf_counter()
        rc = subprocess.call(cmd, cwd=ROOT, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # Linux: KiB
        print(f"campaign: N={a.n} runs x {a.n_t} time points, {size:.0f} MiB of parquet "
              f"({size * 2 ** 20 / a.n / 1e3:.0f} kB per run; synthetic values, not rounded like the real "
              f"dataset's extremes), written in {t_gen:.1f} s")
        print(f"mc report: exit {rc}, wall {wall:.1f} s, peak RSS {peak_mb:.0f} MiB "
              f"(envelope memory budget {a.memory_mb:g} MB)")
        return rc


if __name__ == "__main__":
    sys.exit(main())
