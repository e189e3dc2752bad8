"""The dataset's names, its Parquet schemas (from the output contract, mc/outputs.py) and atomic writes.  Part of :mod:`mc.campaign.dataset_store`."""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mc.outputs import HISTORY, SUMMARY
from mc.paths import write_bytes_atomic

from ..types import HISTORY_UNITS

__all__ = [
    "FORMAT",
    "PARQUET_ZSTD_LEVEL",
    "MANIFEST",
    "SWEEP_MANIFEST",
    "REFLIGHTS_FILE",
    "REFLIGHTS_META",
    "FIDELITY_FILE",
    "FIDELITY_META",
    "FIDELITY_VARIANT",
    "FIDELITY_VARIANTS",
    "SUMMARY_DIR",
    "HISTORY_DIR",
    "CHUNK_DIR",
    "NOMINAL",
    "PROGRAM",
    "LOCK",
    "NOMINAL_RUN_ID",
    "utc_now",
    "summary_schema",
    "history_schema",
    "summary_table",
    "history_table",
    "write_parquet_atomic",
]


FORMAT = 1
PARQUET_ZSTD_LEVEL = 3
"""zstd level of the part files; with byte-stream-split float columns (their bytes grouped by significance)
the interval extremes' zeroed low mantissa bits cost next to nothing.  Level 3, not 9: on a real 5000-run
campaign's histories (benchmarks/bench_parquet.py) 0.61 against 1.62 ms of CPU per run written, for
91.9 against 90.3 KB per run (lossless either way; docs/PERFORMANCE.md)."""
MANIFEST = "manifest.json"
SWEEP_MANIFEST = "sweep.json"
"""A sweep folder's manifest (mc.campaign.sweep_run writes, mc.analysis.sweep_analysis reads)."""
REFLIGHTS_FILE = "reflights.parquet"
"""Re-flights of failing runs at tighter tolerances (mc.campaign.reflight writes, mc.analysis.tolerance reads)."""
REFLIGHTS_META = "reflights.json"
FIDELITY_FILE = "fidelity.parquet"
"""Re-flights of chosen runs with other case fields (``mc fidelity``: tether mass; mc.campaign.reflight writes,
mc.analysis.fidelity reads): ``run_id``, ``variant`` and the summary outputs of each run flown as it is and with
the overrides."""
FIDELITY_META = "fidelity.json"
"""The overrides, the runs re-flown (failing ones and a sample of the passing) and how they were chosen."""
FIDELITY_VARIANT = "variant"
"""The column of ``fidelity.parquet`` that says how a row was flown: one of :data:`FIDELITY_VARIANTS`."""
FIDELITY_VARIANTS = ("reference", "changed")
"""``reference``: the run's own case flown again by this code (the paired reference: a stored row computed by an
older revision may differ in its last digits, and near a stall boundary in its verdict); ``changed``: with the
``--set`` fields replaced."""
SUMMARY_DIR = "summary"
HISTORY_DIR = "histories"
CHUNK_DIR = "chunks"
NOMINAL = "nominal.parquet"
PROGRAM = "program.parquet"
LOCK = ".mc-lock"
"""The campaign folder's lock file (see :func:`campaign_lock`)."""
NOMINAL_RUN_ID = -1
"""run_id of the nominal run in ``nominal.parquet``."""

_ARROW = {
    "float64": pa.float64(),
    "float32": pa.float32(),
    "int64": pa.int64(),
    "int32": pa.int32(),
    "bool": pa.bool_(),
    "string": pa.string(),
}


def _field(name: str, dtype, unit: str, description: str = "") -> pa.Field:
    """A Parquet field carrying its SI unit (and description) in the field metadata."""
    md = {"unit": unit}
    if description:
        md["description"] = description
    return pa.field(name, dtype, metadata=md)


def utc_now() -> str:
    """The current UTC time as the manifests write it.

    Returns
    -------
    str
        ``YYYY-MM-DDTHH:MM:SSZ``.
    """
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


# --- schemas (from the output contract, mc/outputs.py) ----------------------------------------------
def summary_schema(input_columns: list[str], input_units: dict[str, str]) -> pa.Schema:
    """The summary parts' Parquet schema: run_id, seed, the meta outputs, the campaign's dispersed inputs,
    the outputs of the contract (mc/outputs.py), ``extra_json``; the SI unit of every column in its metadata.

    Parameters
    ----------
    input_columns : list of str
        The dispersed inputs' columns (the spec's ``input_columns()``), in order.
    input_units : dict
        Column -> SI unit of each of them.

    Returns
    -------
    pyarrow.Schema
        With metadata ``units`` (JSON column -> unit) and ``mc_format``.
    """
    meta = [o for o in SUMMARY if o.group == "meta"]
    fields = [
        _field("run_id", pa.int64(), "-", "index of the run in the campaign design"),
        _field("seed", pa.int64(), "-", "random seed of the run's draw"),
    ]
    fields += [_field(o.name, _ARROW[o.dtype], o.unit, o.description) for o in meta]
    fields += [_field(c, pa.float64(), input_units[c], "dispersed input") for c in input_columns]
    fields += [_field(o.name, _ARROW[o.dtype], o.unit, o.description) for o in SUMMARY if o.group != "meta"]
    fields.append(_field("extra_json", pa.string(), "-", "runner keys outside the output contract (test hooks)"))
    units = {f.name: f.metadata[b"unit"].decode() for f in fields}
    return pa.schema(fields, metadata={"units": json.dumps(units), "mc_format": str(FORMAT)})


def history_schema() -> pa.Schema:
    """The history parts' Parquet schema: run_id and the history channels of the output contract.

    Returns
    -------
    pyarrow.Schema
        With metadata ``units`` (JSON column -> unit) and ``mc_format``.
    """
    fields = [_field("run_id", pa.int32(), "-", "index of the run")]
    fields += [_field(o.name, _ARROW[o.dtype], o.unit, o.description) for o in HISTORY]
    return pa.schema(fields, metadata={"units": json.dumps(HISTORY_UNITS), "mc_format": str(FORMAT)})


def summary_table(rows: list[dict], schema: pa.Schema) -> pa.Table:
    """Rows (dicts holding every schema column; missing outputs -> null) in run_id order.

    Parameters
    ----------
    rows : list of dict
        One record per run (:func:`mc.campaign.execute.run_one`).
    schema : pyarrow.Schema
        :func:`summary_schema` of the campaign.

    Returns
    -------
    pyarrow.Table
        Sorted by run_id; a float column's None is NaN.
    """
    rows = sorted(rows, key=lambda r: r["run_id"])
    cols = {}
    for f in schema:
        vals = [r.get(f.name) for r in rows]
        if pa.types.is_floating(f.type):
            vals = [np.nan if v is None else float(v) for v in vals]
        cols[f.name] = pa.array(vals, type=f.type)
    return pa.table(cols, schema=schema)


def history_table(hist: dict[str, np.ndarray] | None, schema: pa.Schema) -> pa.Table:
    """A chunk's history arrays as a table of the history schema (empty when there are none).

    Parameters
    ----------
    hist : dict or None
        Channel -> array, the concatenated histories of the chunk's retained runs.
    schema : pyarrow.Schema
        :func:`history_schema`.

    Returns
    -------
    pyarrow.Table
    """
    if not hist:
        return schema.empty_table()
    return pa.table({f.name: pa.array(np.asarray(hist[f.name]), type=f.type) for f in schema}, schema=schema)


# --- atomic writes ----------------------------------------------------------------------------------
def _atomic_bytes(data: bytes, path: Path) -> None:
    write_bytes_atomic(data, path)


def write_parquet_atomic(table: pa.Table, path: Path) -> dict:
    """Write a parquet file atomically (a hidden temporary in the same folder, then ``os.replace``).

    zstd at :data:`PARQUET_ZSTD_LEVEL`, byte-stream split for the float columns, dictionaries for the others.

    Parameters
    ----------
    table : pyarrow.Table
        What to write.
    path : Path
        The final path.

    Returns
    -------
    dict
        ``{file, sha256, bytes, rows}`` (``file`` as ``<folder>/<name>``, relative to the campaign): the
        record of a part.
    """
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
    data = buf.getvalue().to_pybytes()
    _atomic_bytes(data, path)
    return {
        "file": f"{path.parent.name}/{path.name}",
        "sha256": hashlib.sha256(data).hexdigest(),
        "bytes": len(data),
        "rows": table.num_rows,
    }
