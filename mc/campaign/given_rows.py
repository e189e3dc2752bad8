"""Campaigns of explicit input rows (design ``given``): the points a rare-event method chose to fly.

A reliability method (``mc rare``) decides which inputs to fly next; each batch is an ordinary campaign
whose sample table is given rather than drawn.  The rows are stored in the campaign folder as
``inputs.parquet`` (float64, the spec's input columns in order) and their sha256 is part of the
campaign's identity, so a resume refuses other rows and :func:`mc.campaign.rerun` reads run i's inputs
from the file (bit for bit) instead of regenerating them from (seed, n, design).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .execute import CampaignError
from .spec import Spec

__all__ = ["GIVEN", "INPUTS", "given_samples", "rows_sha256", "write_inputs", "read_inputs"]

GIVEN = "given"
"""The design name of a campaign of explicit rows."""
INPUTS = "inputs.parquet"
"""The file of a given-rows campaign that holds its input rows."""


def rows_sha256(samples: pd.DataFrame, columns: list[str]) -> str:
    """sha256 of the column names and the float64 bytes of each input column, in order.

    Parameters
    ----------
    samples : pandas.DataFrame
        The input rows.
    columns : list of str
        The input columns hashed.

    Returns
    -------
    str
        The hex digest (part of a given-rows campaign's identity).
    """
    h = hashlib.sha256()
    for c in columns:
        h.update(c.encode() + b"\0")
        h.update(np.ascontiguousarray(samples[c].to_numpy(dtype=np.float64)).tobytes())
    return h.hexdigest()


def given_samples(spec: Spec, rows) -> tuple[pd.DataFrame, str]:
    """The sample table of explicit rows (``run_id`` 0..n-1 then the spec's input columns) and its sha256.

    Parameters
    ----------
    spec : Spec
        The campaign's spec: the rows must hold exactly its input columns (extra columns are dropped).
    rows : pandas.DataFrame or mapping of column -> array
        The input values, one row per run.

    Returns
    -------
    tuple of (pandas.DataFrame, str)

    Raises
    ------
    CampaignError
        No rows, a missing column, or a non-finite value (one line).
    """
    df = pd.DataFrame(rows)
    cols = spec.input_columns()
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise CampaignError(f"{spec.origin}: given rows lack the input column {missing[0]!r}")
    if len(df) < 1:
        raise CampaignError(f"{spec.origin}: given rows: expected at least one row")
    out = {"run_id": np.arange(len(df), dtype=np.int64)}
    for c in cols:
        v = np.ascontiguousarray(df[c].to_numpy(dtype=np.float64))
        if not np.isfinite(v).all():
            i = int(np.flatnonzero(~np.isfinite(v))[0])
            raise CampaignError(f"{spec.origin}: given rows: {c} of row {i} is {v[i]!r}, not a finite number")
        out[c] = v
    samples = pd.DataFrame(out)
    return samples, rows_sha256(samples, cols)


def write_inputs(out: Path, samples: pd.DataFrame, sha: str) -> None:
    """Write ``out/inputs.parquet``, or on a resume check that it holds the same rows.

    Parameters
    ----------
    out : Path
        The campaign folder.
    samples : pandas.DataFrame
        The rows (``run_id`` and the input columns).
    sha : str
        Their :func:`rows_sha256`.

    Raises
    ------
    CampaignError
        The folder holds other rows (one line).
    """
    from .dataset_store import write_parquet_atomic

    path = Path(out) / INPUTS
    if path.is_file():
        old = pq.read_table(path).to_pandas()
        cols = [c for c in samples.columns if c != "run_id"]
        if list(old.columns) == list(samples.columns) and rows_sha256(old, cols) == sha:
            return
        raise CampaignError(f"{path}: holds other input rows than this campaign's; choose another --out")
    write_parquet_atomic(pa.Table.from_pandas(samples, preserve_index=False), path)


def read_inputs(out: Path, sha: str | None, columns: list[str]) -> pd.DataFrame:
    """The stored rows of a given-rows campaign, checked against the manifest's sha256.

    Parameters
    ----------
    out : Path
        The campaign folder.
    sha : str or None
        The manifest's ``rows_sha256`` (None: not checked).
    columns : list of str
        The input columns hashed.

    Returns
    -------
    pandas.DataFrame
        The rows as written.

    Raises
    ------
    CampaignError
        No ``inputs.parquet``, or rows that differ from the manifest's sha256.
    """
    path = Path(out) / INPUTS
    if not path.is_file():
        raise CampaignError(f"{out}: a campaign of given rows without its {INPUTS}")
    df = pq.read_table(path).to_pandas()
    if sha is not None and rows_sha256(df, columns) != sha:
        raise CampaignError(f"{path}: input rows differ from the manifest's sha256 (modified after the campaign)")
    return df
