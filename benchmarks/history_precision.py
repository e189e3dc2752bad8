"""What float32 history channels would cost and save: per float64 channel of a campaign's history parts,
the largest absolute and relative error of storing it as float32, and the bytes per run of the parts
rewritten with every such channel as float32 (the same zstd level and byte-stream split as the writer).

    $PY benchmarks/history_precision.py runs/NAME [--parts 4]

The first --parts history parts are read; the errors are over every stored value of those runs.  Nothing
is written into the campaign (the rewritten parts go to memory).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mc.campaign.dataset_store.files import PARQUET_ZSTD_LEVEL  # noqa: E402


def _bytes(table: pa.Table) -> int:
    buf = pa.BufferOutputStream()
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    pq.write_table(
        table,
        buf,
        compression="zstd",
        compression_level=PARQUET_ZSTD_LEVEL,
        use_byte_stream_split=floats or False,
        use_dictionary=[f.name for f in table.schema if f.name not in floats] or False,
    )
    return buf.getvalue().size


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign")
    ap.add_argument("--parts", type=int, default=4)
    a = ap.parse_args()
    parts = sorted((Path(a.campaign) / "histories").glob("part-*.parquet"))[: a.parts]
    tabs = [pq.read_table(p) for p in parts]
    runs = sum(len(np.unique(t["run_id"].to_numpy())) for t in tabs)
    f64 = [f.name for f in tabs[0].schema if f.type == pa.float64()]
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in tabs[0].schema}
    print(f"{a.campaign}: {len(parts)} history parts, {runs} runs, {sum(len(t) for t in tabs)} rows")
    print(f"{'channel':<18}{'unit':>5}{'range':>24}{'max abs err':>14}{'max rel err':>13}")
    for c in f64:
        x = np.concatenate([t[c].to_numpy() for t in tabs])
        fin = np.isfinite(x)
        err = np.abs(x[fin].astype(np.float32).astype(np.float64) - x[fin])
        rel = err / np.maximum(np.abs(x[fin]), np.finfo(float).tiny)
        print(
            f"{c:<18}{units[c]:>5}{f'[{x[fin].min():.4g}, {x[fin].max():.4g}]':>24}{err.max():>14.3g}{rel.max():>13.3g}"
        )
    now = sum(p.stat().st_size for p in parts)
    same = sum(_bytes(t) for t in tabs)
    cast = sum(
        _bytes(t.cast(pa.schema([f.with_type(pa.float32()) if f.name in f64 else f for f in t.schema]))) for t in tabs
    )
    print(
        f"KB per run: stored {now / runs / 1e3:.1f}, rewritten as stored {same / runs / 1e3:.1f}, "
        f"with the {len(f64)} float64 channels as float32 {cast / runs / 1e3:.1f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
