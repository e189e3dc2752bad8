"""Two campaign folders hold the same results: a refactoring's bit-identity check of a whole campaign.

    .venv/bin/mc run dispersions/default.toml -n 24 --seed 5 --jobs 1 --out ../cmp/new
    (cd ../cmp && PYTHONPATH=OLD_CHECKOUT OLD_CHECKOUT/.venv/bin/mc run ... --out old)
    .venv/bin/python benchmarks/compare_campaigns.py ../cmp/old ../cmp/new

(Run the old tree's ``mc`` from a folder outside this checkout: ``python -c`` in the checkout puts it first
on ``sys.path``, before PYTHONPATH.)  Compared exactly (pandas ``assert_frame_equal``, NaN == NaN, dtypes
included): the summary tables less the columns that legitimately differ between two executions
(:data:`mc.campaign.types.NONDETERMINISTIC_COLUMNS`: ``wall_s``), the history tables, ``nominal.parquet``
and ``program.parquet``; and the manifests less their timestamps, software provenance (versions, git
revision, dirty flag), the nominal run's ``wall_s`` and the per-chunk wall time, host, finish time,
revision and part records (their checksums: the summary part holds ``wall_s``).  Prints one line per item and exits 1 at the first difference.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd
from pandas.testing import assert_frame_equal

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mc.campaign import dataset_store as ds  # noqa: E402
from mc.campaign.types import NONDETERMINISTIC_COLUMNS  # noqa: E402

MANIFEST_SKIP = ("created_utc", "updated_utc", "software")
CHUNK_SKIP = ("wall_s", "host", "finished_utc", "git_revision", "summary", "history")


def _manifest(path: Path) -> dict:
    man = ds.read_manifest(path)
    for k in MANIFEST_SKIP:
        man.pop(k, None)
    man["name"] = None  # the folders' names differ
    recs = ds.load_chunk_records(path) if "chunks" not in man else {r["index"]: r for r in man["chunks"]}
    man.pop(ds.CHUNK_RECORDS_KEY, None)
    man["chunks"] = [{k: v for k, v in recs[i].items() if k not in CHUNK_SKIP} for i in sorted(recs)]
    nominal = man.get("nominal") or {}
    for k in NONDETERMINISTIC_COLUMNS:
        (nominal.get("summary") or {}).pop(k, None)
    return man


def _text(obj) -> str:
    """Canonical JSON text (NaN written as NaN, so that NaN == NaN)."""
    return json.dumps(obj, sort_keys=True)


def compare(old: Path, new: Path):
    """Yield a line per item found equal; raise AssertionError at the first difference."""
    a, b = ds.read_summary(old), ds.read_summary(new)
    drop = [c for c in NONDETERMINISTIC_COLUMNS if c in a.columns]
    assert_frame_equal(a.drop(columns=drop), b.drop(columns=drop), check_exact=True)
    yield f"summary: {len(a)} rows x {a.shape[1] - len(drop)} columns equal (excluded: {', '.join(drop)})"
    ha, hb = ds.read_histories(old), ds.read_histories(new)
    assert_frame_equal(ha, hb, check_exact=True)
    yield f"histories: {len(ha)} rows x {ha.shape[1]} columns equal"
    for name in (ds.NOMINAL, ds.PROGRAM):
        pa_, pb = old / name, new / name
        if pa_.is_file() or pb.is_file():
            assert_frame_equal(pd.read_parquet(pa_), pd.read_parquet(pb), check_exact=True)
            yield f"{name}: equal"
    ma, mb = _manifest(old), _manifest(new)
    if _text(ma) != _text(mb):
        keys = sorted(k for k in set(ma) | set(mb) if _text(ma.get(k)) != _text(mb.get(k)))
        raise AssertionError(f"manifest differs in: {', '.join(keys)}")
    yield (
        f"manifest: equal less {', '.join(MANIFEST_SKIP)}, name, nominal wall_s and the chunks' {', '.join(CHUNK_SKIP)}"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    a = ap.parse_args()
    try:
        for line in compare(a.old, a.new):
            print(line)
    except AssertionError as exc:
        print(f"DIFFERENT: {exc}")
        return 1
    print("campaigns equal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
