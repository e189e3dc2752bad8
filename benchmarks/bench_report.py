"""Wall time and peak memory of `mc report` on a synthetic campaign (default N = 5000 runs x 1116 time
points, every history channel of the output contract), optionally side by side with an older checkout.

    .venv/bin/python benchmarks/bench_report.py [-n 5000] [--n-t 1116] [--n-boot 200] [--repeat 1]
        [--old OTHER_CHECKOUT] [--campaign DIR] [--keep DIR]

The campaign is made once by tests/helpers/fake_campaign.py (mc.campaign.run_campaign with the synthetic
runner, no simulation; Latin hypercube like dispersions/default.toml) unless ``--campaign`` names an
existing one.  Each report runs in a child process (``python -m mc report ...``, the handler of
``mc report``); with ``--old`` the old checkout's report runs on the same campaign (PYTHONPATH=OLD, cwd OLD),
new and old alternating, so both see the same machine load.  Peak resident memory of a child:
``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` read through ``os.wait4``.

Prints per side the wall time and peak memory of each report, and with ``--old`` the old / new ratio of
the median wall times.  The measured figures: docs/PERFORMANCE.md, "Current figures".
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.helpers.fake_campaign import make_fake_campaign  # noqa: E402


def run_report(cwd: Path, camp: Path, out: Path, n_boot: int, memory_mb: float) -> tuple[int, float, float, float]:
    """(exit code, wall s, peak RSS MiB, CPU s) of one `python -m mc report` in ``cwd`` (its own package
    first).  CPU: user + system of the report and of the worker processes it waited for."""
    env = {**os.environ, "PYTHONPATH": str(cwd)}
    cmd = [
        sys.executable,
        "-m",
        "mc",
        "report",
        str(camp),
        "--out",
        str(out),
        "--nominal",
        str(camp / "nominal.parquet"),
        "--memory-mb",
        str(memory_mb),
        "--n-boot",
        str(n_boot),
    ]
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    err = p.stderr.read().decode(errors="replace") if p.stderr else ""
    if p.returncode != 0:
        print(f"  {cwd}: exit {p.returncode}: {err.strip().splitlines()[-1] if err.strip() else ''}")
    return p.returncode, wall, ru.ru_maxrss / 1024, ru.ru_utime + ru.ru_stime  # Linux: KiB


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=5000)
    ap.add_argument("--n-t", type=int, default=1116)
    ap.add_argument("--memory-mb", type=float, default=512.0)
    ap.add_argument("--n-boot", type=int, default=200, help="resamples for both sides (default 200, the pipeline's)")
    ap.add_argument("--repeat", type=int, default=1, help="reports per side (alternating new, old)")
    ap.add_argument("--old", default=None, help="an older checkout (git worktree) to run side by side")
    ap.add_argument("--campaign", default=None, help="use this campaign instead of making one")
    ap.add_argument("--keep", default=None, help="write the campaign and reports here instead of a temp dir")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(a.keep) if a.keep else Path(tmp)
        camp = Path(a.campaign) if a.campaign else base / "runs" / "bench"
        if not a.campaign:
            t0 = time.perf_counter()
            n_fail = max(1, a.n // 500)
            make_fake_campaign(
                camp,
                a.n,
                n_t=a.n_t,
                chunk_size=1000,
                design="lhs",
                violate={"failed": list(range(7, 7 + 37 * n_fail, 37)), "spin": [5]},
            )
            print(
                f"campaign: synthetic, N={a.n} runs x {a.n_t} time points, design lhs, written in "
                f"{time.perf_counter() - t0:.1f} s"
            )
        size = sum(f.stat().st_size for f in camp.rglob("*.parquet")) / 2**20
        print(
            f"campaign {camp}: {size:.0f} MiB of parquet; {os.cpu_count()} CPUs, load average "
            f"{os.getloadavg()[0]:.1f} at the start"
        )
        sides = {"new": ROOT} | ({"old": Path(a.old).resolve()} if a.old else {})
        res: dict = {k: [] for k in sides}
        for i in range(a.repeat):
            for name, cwd in sides.items():
                rc, wall, rss, cpu = run_report(cwd, camp, base / "reports" / f"{name}-{i}", a.n_boot, a.memory_mb)
                res[name].append((rc, wall, rss))
                print(
                    f"  run {i + 1} {name:>3}: exit {rc}, wall {wall:6.1f} s, CPU {cpu:6.1f} s, peak RSS {rss:5.0f} MiB "
                    f"(load average {os.getloadavg()[0]:.1f})"
                )
        print(f"mc report, N={a.n}, --n-boot {a.n_boot}, envelope budget {a.memory_mb:g} MB:")
        print(f"  {'side':<6}{'checkout':<40}{'wall s (median)':>16}{'peak RSS MiB':>14}")
        for name, cwd in sides.items():
            walls = [w for _, w, _ in res[name]]
            rsss = [r for _, _, r in res[name]]
            print(f"  {name:<6}{str(cwd):<40}{statistics.median(walls):>16.1f}{max(rsss):>14.0f}")
        if a.old:
            ratio = statistics.median(w for _, w, _ in res["old"]) / statistics.median(w for _, w, _ in res["new"])
            print(f"  old / new wall: {ratio:.2f}x")
        return max(rc for v in res.values() for rc, _, _ in v)


if __name__ == "__main__":
    sys.exit(main())
