"""Where a campaign run's time goes outside the integrator, piece by piece, in one process.

    $PY benchmarks/bench_overhead.py [--n 24] [--repeat 3]

Flies ``--n`` runs of ``dispersions/default.toml`` (seed 99) as a campaign worker does
(:func:`mc.campaign.execute.execute_chunk` with the real simulator and every history kept), then writes
the chunk's parts as the campaign's main process does (history and summary Parquet parts, atomically,
checksummed).  Each piece is timed by the CPU time of the calling thread (``time.thread_time``, robust
to other processes on a shared machine), summed over the runs; the chunk is computed ``--repeat`` times
and the fastest repeat of each piece is kept.  Printed: ms per run of each piece and its share of the
integrator's time.

Note that a run's ``wall_s`` (the summary column) is the wall time of ``integrate`` alone
(mc.outputs: source ``integrator:wall``): a campaign's ``wall_s`` larger than this script's integrator
CPU is the machine's contention (two workers and the main process on two cores, other users), not
work outside the integrator.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

import mc.campaign.dataset_store as ds  # noqa: E402
import mc.campaign.execute as ex  # noqa: E402
import mc.model.simulate as sim  # noqa: E402
from mc.campaign import case_for_run, load_spec, sample  # noqa: E402

PIECES = [
    (sim, "build_setup", "build_setup (params, program table, grid)"),
    (sim, "integrate", "integrate (the integrator)"),
    (sim, "derived_channels", "derived_channels (grid_channels)"),
    (sim, "_fold_samples", "_fold_samples"),
    (sim, "_summary_values", "_summary_values"),
    (sim, "_history_values", "_history_values (interval extremes)"),
    (ex, "_normalise_summary", "_normalise_summary"),
    (ex, "_history_arrays", "_history_arrays"),
    (ex, "_stored", "_stored (dtype, outward rounding)"),
    (ex, "numeric_stack", "numeric_stack"),
]


def timed(acc, key, fn):
    def wrapper(*args, **kw):
        c0 = time.thread_time()
        try:
            return fn(*args, **kw)
        finally:
            acc[key] += time.thread_time() - c0

    return wrapper


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=24, help="runs in the chunk (default 24)")
    ap.add_argument("--repeat", type=int, default=3, help="repeats of the chunk, fastest piece kept")
    a = ap.parse_args(argv)
    spec = load_spec(str(ROOT / "dispersions" / "default.toml"))
    df = sample(spec, 99, a.n)
    cases = [case_for_run(spec, df.iloc[i]) for i in range(a.n)]
    runner = ex.SimulatorRunner(spec.base, history=True)
    runner(cases[0])  # JIT cache load, the nominal program
    task = ex.ChunkTask(index=0, run_ids=list(range(a.n)), cases=cases, runner=runner, parent_pid=None)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    best: dict[str, float] = {}
    for _ in range(a.repeat):
        acc: dict[str, float] = defaultdict(float)
        saved = [(m, name, getattr(m, name)) for m, name, _ in PIECES]
        for m, name, fn in saved:
            setattr(m, name, timed(acc, name, fn))
        try:
            c0 = time.thread_time()
            res = ex.execute_chunk(task)
            acc["execute_chunk"] = time.thread_time() - c0
        finally:
            for m, name, fn in saved:
                setattr(m, name, fn)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp)
            (out / ds.HISTORY_DIR).mkdir()
            (out / ds.SUMMARY_DIR).mkdir()
            c0 = time.thread_time()
            ds.write_parquet_atomic(ds.history_table(res.history, ds.history_schema()), out / "history/p.parquet")
            acc["write history part"] = time.thread_time() - c0
            schema = ds.summary_schema(list(df.columns), {c: "-" for c in df.columns})
            rows = [{**df.iloc[r["run_id"]].to_dict(), **r, "seed": 99} for r in res.records]
            c0 = time.thread_time()
            ds.write_parquet_atomic(ds.summary_table(rows, schema), out / "summary/p.parquet")
            acc["write summary part"] = time.thread_time() - c0
        for k, v in acc.items():
            best[k] = min(best.get(k, v), v)
    n = a.n
    integ = best["integrate"]
    print(f"{n} runs of dispersions/default.toml (seed 99), every history kept; CPU ms per run, best of {a.repeat}")
    print(f"  {'piece':<44}{'ms/run':>9}{'x integrate':>13}")
    labels = {name: lab for _, name, lab in PIECES}
    outside = 0.0
    for key in [name for _, name, _ in PIECES] + ["write history part", "write summary part"]:
        v = best.get(key, 0.0)
        if key != "integrate":
            outside += v
        print(f"  {labels.get(key, key):<44}{v / n * 1e3:>9.3f}{v / integ:>13.3f}")
    rest = best["execute_chunk"] - sum(best.get(name, 0.0) for _, name, _ in PIECES)
    print(f"  {'execute_chunk, the rest':<44}{rest / n * 1e3:>9.3f}{rest / integ:>13.3f}")
    total = best["execute_chunk"] + best["write history part"] + best["write summary part"]
    print(
        f"  {'execute_chunk in all':<44}{best['execute_chunk'] / n * 1e3:>9.3f}{best['execute_chunk'] / integ:>13.3f}"
    )
    print(f"  {'a run in all (chunk + its parts written)':<44}{total / n * 1e3:>9.3f}{total / integ:>13.3f}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
