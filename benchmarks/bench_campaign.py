"""Campaign throughput: wall time of N runs, runs/s per core, and the jobs=2 vs jobs=1 speed-up.

    .venv/bin/python benchmarks/bench_campaign.py --n 64
    .venv/bin/python benchmarks/bench_campaign.py --n 200 --fake --busy-ms 20   # engine overhead only
    .venv/bin/python benchmarks/bench_campaign.py --n 500 --project 5000       # `make dispersion N=5000`
    .venv/bin/python benchmarks/bench_campaign.py --synthetic 5000,20000,100000 --kill-at 0.5 [--report 5000,20000]

--synthetic N,N,...: synthetic campaigns (no simulation) of each size, written by a fresh interpreter:
wall and CPU time, peak RSS, KB per run, the manifest's size; --kill-at F: the largest again, SIGKILLed
at F of its chunks, resumed and compared with the uninterrupted one; --report N,...: `mc report` on those sizes
(benchmarks/synthetic_scale.py).

--project N: one jobs=2 campaign of --n runs (after a warm-up campaign: worker start, JIT cache load),
projected linearly to N runs, as `make dispersion N=...` runs them (mc pipeline: the run stage; the report
and check stages are not included).  The load average is printed before and after: on a shared machine
the figure is only as good as the machine was idle.

Uses the real simulator (mc.model.simulate, against the base case's nominal program) when it imports and
runs one case; otherwise the deterministic fake runner (mc.campaign.fake.FakeRunner), burning
--busy-ms of CPU per run so that the speed-up is measurable.  Each measurement writes a fresh
campaign into a temporary directory; jobs=2 is warmed up first (worker start-up, JIT) and the
warm-up is reported separately.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mc.model.case import builtin_case_names  # noqa: E402
from mc.campaign import load_spec, read_summary, run_campaign  # noqa: E402
from mc.campaign.execute import SimulatorRunner  # noqa: E402
from mc.campaign.fake import FakeRunner  # noqa: E402
from mc.campaign.sampling import case_for_run, sample  # noqa: E402


def pick_runner(spec, force_fake: bool, busy_s: float):
    if not force_fake:
        try:
            r = SimulatorRunner(spec.base, history=True)
            t0 = time.perf_counter()
            case = case_for_run(spec, sample(spec, 0, 1).iloc[0])
            out = r(case)
            dt = time.perf_counter() - t0
            return (
                r,
                f"real simulator (mc.model.simulate; first run incl. JIT/program {dt:.2f} s, status "
                f"{out.summary.get('status')})",
            )
        except Exception as exc:  # noqa: BLE001
            why = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            print(f"real simulator unavailable ({why}); using the fake runner", file=sys.stderr)
    return FakeRunner(busy_s=busy_s), f"fake runner (busy {busy_s * 1e3:.0f} ms/run)"


def measure(spec, n, jobs, backend, runner, chunk, tmp: Path, tag: str):
    out = tmp / tag
    t0 = time.perf_counter()
    res = run_campaign(
        spec, n, out, jobs=jobs, backend=backend, runner=runner, chunk_size=chunk, progress="none", history="all"
    )
    wall = time.perf_counter() - t0
    s = read_summary(out)
    return wall, res, float(s["wall_s"].median())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64, help="runs per measurement (default 64)")
    ap.add_argument("--spec", default=str(ROOT / "dispersions" / "default.toml"))
    ap.add_argument("--backend", default="loky", choices=("loky", "threads", "dask"))
    ap.add_argument("--chunk-size", type=int, default=None, help="default: n/16, at least 1")
    ap.add_argument("--fake", action="store_true", help="force the fake runner")
    ap.add_argument("--busy-ms", type=float, default=20.0, help="fake runner CPU per run (ms)")
    ap.add_argument(
        "--project", type=int, default=None, metavar="N", help="one jobs=2 campaign of --n runs, projected to N runs"
    )
    ap.add_argument("--seed", type=int, default=None, help="campaign seed (default: the spec's)")
    ap.add_argument("--synthetic", default=None, metavar="N,N,...", help="synthetic campaigns of these sizes")
    ap.add_argument("--kill-at", type=float, default=None, help="--synthetic: SIGKILL the largest at this share")
    ap.add_argument("--report", default="", metavar="N,N,...", help="--synthetic: time mc report on these sizes")
    ap.add_argument("--keep", default=None, help="--synthetic: write the campaigns here and keep them")
    a = ap.parse_args(argv)
    if a.synthetic:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from synthetic_scale import run as synthetic

        sizes = [int(x) for x in a.synthetic.split(",")]
        reports = {int(x) for x in a.report.split(",") if x}
        return synthetic(sizes, a.chunk_size or 1000, a.kill_at, a.keep, reports)
    base = None if "nominal" in builtin_case_names() else "paper_table"
    spec = load_spec(a.spec, base=base)
    runner, what = pick_runner(spec, a.fake, a.busy_ms / 1e3)
    chunk = a.chunk_size or max(1, a.n // 16)
    print(f"spec {a.spec} (base {spec.base.name}), {what}")
    print(f"N = {a.n}, chunk size {chunk}, backend {a.backend}, {os.cpu_count()} CPUs visible")
    if a.project:
        return project(spec, a, runner, a.chunk_size)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        w1, r1, med1 = measure(spec, a.n, 1, a.backend, runner, chunk, tmp, "j1")
        ww, _, _ = measure(spec, max(4, 2 * chunk), 2, a.backend, runner, chunk, tmp, "warm")
        w2, r2, med2 = measure(spec, a.n, 2, a.backend, runner, chunk, tmp, "j2")
    print(
        f"jobs=1: {w1:8.2f} s for {a.n} runs  {a.n / w1:8.2f} runs/s  ({a.n / w1:.2f} runs/s per core), "
        f"median run {med1 * 1e3:.1f} ms, {r1.n_failed} failed"
    )
    print(
        f"jobs=2: {w2:8.2f} s for {a.n} runs  {a.n / w2:8.2f} runs/s  ({a.n / w2 / 2:.2f} runs/s per core), "
        f"median run {med2 * 1e3:.1f} ms, {r2.n_failed} failed  (warm-up {ww:.2f} s not counted)"
    )
    print(f"speed-up jobs=2 vs jobs=1: {w1 / w2:.2f}x")
    return 0


def project(spec, a, runner, chunk) -> int:
    """--project: the jobs=2 campaign of a.n runs and its linear projection to a.project runs."""
    import mc

    print(f"package {Path(mc.__file__).resolve().parent}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        ww, _, _ = measure(spec, 8, 2, a.backend, runner, None, tmp, "warm")
        out = tmp / "j2"
        t0 = time.perf_counter()
        res = run_campaign(
            spec,
            a.n,
            out,
            jobs=2,
            backend=a.backend,
            runner=runner,
            chunk_size=chunk,
            progress="none",
            history="all",
            **({} if a.seed is None else dict(seed=a.seed)),
        )
        wall = time.perf_counter() - t0
        s = read_summary(out)
    load = os.getloadavg()
    per_run = s["wall_s"].to_numpy(float)
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in load)}")
    print(
        f"jobs=2: {wall:.1f} s for {a.n} runs ({a.n / wall:.2f} runs/s), {res.n_failed} failed; warm-up "
        f"{ww:.1f} s not counted"
    )
    print(
        f"  integrator time per run: median {np.median(per_run):.3f} s, mean {per_run.mean():.3f} s, "
        f"max {per_run.max():.3f} s; sum / 2 jobs = {per_run.sum() / 2:.1f} s "
        f"({100 * per_run.sum() / 2 / wall:.0f} % of the campaign wall time)"
    )
    print(f"PROJECTED N = {a.project}: {wall * a.project / a.n / 60:.1f} min on 2 jobs (target <= 12 min, aim 6)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
