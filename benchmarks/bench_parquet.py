"""Cost and size of a campaign's history part at other Parquet settings (zstd level, byte-stream split).

    $PY benchmarks/bench_parquet.py CAMPAIGN_DIR [--parts 2] [--repeat 3] [--levels 1,3,6,9]

Reads the first ``--parts`` history parts of a real campaign (as mc.campaign stores them) and writes
each again in memory with the settings of mc.campaign.dataset_store.write_parquet_atomic, the zstd level
varied, with and without byte-stream-split float columns.  Prints per setting the CPU time of the write
(process CPU, best of ``--repeat``; pyarrow may compress on its own threads) per run and the bytes per
run.  The bytes are what the dataset would hold; the values are the same (lossless).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

from mc.campaign import dataset_store as ds  # noqa: E402


def write(table: pa.Table, level: int, split: bool) -> int:
    buf = pa.BufferOutputStream()
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    pq.write_table(
        table,
        buf,
        compression="zstd",
        compression_level=level,
        use_byte_stream_split=(floats or False) if split else False,
        use_dictionary=[f.name for f in table.schema if f.name not in floats] or False,
    )
    return buf.getvalue().size


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--parts", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--levels", default="1,3,6,9")
    a = ap.parse_args(argv)
    parts = sorted((Path(a.campaign) / ds.HISTORY_DIR).glob("part-*.parquet"))[: a.parts]
    tables = [pq.read_table(p) for p in parts]
    n_runs = sum(len(set(t.column("run_id").to_pylist())) for t in tables)
    n_rows = sum(t.num_rows for t in tables)
    print(
        f"{len(tables)} history parts of {a.campaign}: {n_runs} runs, {n_rows} rows, "
        f"{sum(p.stat().st_size for p in parts) / n_runs / 1e3:.1f} KB per run on disk; "
        f"load average {os.getloadavg()[0]:.1f}; the current setting: zstd {ds.PARQUET_ZSTD_LEVEL}, split"
    )
    print(f"  {'zstd level':>10}{'split':>7}{'CPU ms/run':>12}{'KB/run':>9}")
    for split in (True, False):
        for level in (int(x) for x in a.levels.split(",")):
            best, size = None, 0
            for _ in range(a.repeat):
                c0 = time.process_time()
                size = sum(write(t, level, split) for t in tables)
                dt = time.process_time() - c0
                best = dt if best is None else min(best, dt)
            print(f"  {level:>10}{'yes' if split else 'no':>7}{best / n_runs * 1e3:>12.3f}{size / n_runs / 1e3:>9.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
