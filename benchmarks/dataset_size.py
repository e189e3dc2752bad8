"""Bytes per run of a campaign dataset (summary and histories part files) and the extrapolation to
N = 5000 runs (issue: < 500 MB).

    python benchmarks/dataset_size.py runs/NAME

Summary part files carry a per-file overhead that shrinks with the chunk size (N = 5000: 50 runs a
chunk); the line 'summary, concatenated' rewrites them as one file to show the per-run cost without it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from mc.campaign.dataset_store import write_parquet_atomic


def main(path: str) -> int:
    d = Path(path)
    n = json.loads((d / "manifest.json").read_text())["counts"]["runs_done"]
    h = sum(p.stat().st_size for p in (d / "histories").glob("part-*.parquet"))
    s = sum(p.stat().st_size for p in (d / "summary").glob("part-*.parquet"))
    tab = pa.concat_tables([pq.read_table(p) for p in sorted((d / "summary").glob("part-*.parquet"))])
    tmp = d.parent / f".{d.name}-summary-concat.parquet"
    rec = write_parquet_atomic(tab, tmp)
    tmp.unlink()
    s1 = rec["bytes"]
    print(
        f"{d}: {n} runs; histories {h / n / 1e3:.1f} kB/run; summary {s / n / 1e3:.1f} kB/run as written "
        f"({len(list((d / 'summary').glob('part-*.parquet')))} files), {s1 / n / 1e3:.2f} kB/run concatenated"
    )
    print(f"N = 5000: about {(h / n + s1 / n) * 5000 / 1e6:.0f} MB (histories + concatenated summary)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
