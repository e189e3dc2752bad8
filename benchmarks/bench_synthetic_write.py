"""Time to write a synthetic campaign (no simulation: the bookkeeping, the histories and their parts),
in several checkouts alternated, as bench_report.py makes its campaign.

    $PY benchmarks/bench_synthetic_write.py --trees OLD,. -n 2000 [--rounds 2]

For each round and checkout, a fresh interpreter (PYTHONPATH = that checkout, its
tests/helpers/fake_campaign.py) writes an N-run synthetic campaign (1116 time points, chunks of 1000,
LHS, in-process) into a temporary folder.  Printed per checkout: wall and process CPU seconds per round
(CPU: robust to the other users of a shared machine), the median CPU, its ratio to the first checkout,
the peak RSS and the dataset's KB per run.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def child(n: int, n_t: int) -> None:
    sys.path.insert(0, str(Path(os.environ["PYTHONPATH"]) / "tests"))
    from tests.helpers.fake_campaign import make_fake_campaign

    with tempfile.TemporaryDirectory() as tmp:
        camp = Path(tmp) / "c"
        t0, c0 = time.perf_counter(), time.process_time()
        make_fake_campaign(camp, n, n_t=n_t, chunk_size=1000, design="lhs", violate={"failed": [7], "spin": [5]})
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        size = sum(f.stat().st_size for f in camp.rglob("*") if f.is_file())
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("RESULT " + json.dumps({"wall": wall, "cpu": cpu, "kb_per_run": size / n / 1e3, "rss_mib": rss}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trees", default=".")
    ap.add_argument("-n", type=int, default=2000)
    ap.add_argument("--n-t", type=int, default=1116)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        child(a.n, a.n_t)
        return 0
    trees = [str(Path(t).resolve()) for t in a.trees.split(",")]
    print(f"N = {a.n} x {a.n_t} points; load average before {os.getloadavg()[0]:.2f}")
    res: dict[str, list[dict]] = {t: [] for t in trees}
    for _ in range(a.rounds):
        for t in trees:
            cmd = [sys.executable, __file__, "--child", "-n", str(a.n), "--n-t", str(a.n_t)]
            p = subprocess.run(cmd, env=dict(os.environ, PYTHONPATH=t), capture_output=True, text=True, check=False)
            line = [s for s in p.stdout.splitlines() if s.startswith("RESULT ")]
            if not line:
                print(p.stdout[-2000:], p.stderr[-3000:])
                return 1
            res[t].append(json.loads(line[0][7:]))
    cpu0 = float(np.median([r["cpu"] for r in res[trees[0]]]))
    for t in trees:
        rs = res[t]
        cpu = float(np.median([r["cpu"] for r in rs]))
        walls = " ".join(f"{r['wall']:.1f}" for r in rs)
        cpus = " ".join(f"{r['cpu']:.1f}" for r in rs)
        print(
            f"  {Path(t).name:<14} wall s {walls}  CPU s {cpus}  median CPU {cpu:.1f} (x{cpu / cpu0:.2f})  "
            f"peak RSS {max(r['rss_mib'] for r in rs):.0f} MiB  {rs[0]['kb_per_run']:.1f} KB/run"
        )
    print(f"load average after {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
