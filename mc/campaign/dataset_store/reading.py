"""Reading a campaign: the manifest, the summary and histories, units, re-flights.  Part of :mod:`mc.campaign.dataset_store`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq


from .files import (
    FIDELITY_FILE,
    FIDELITY_META,
    HISTORY_DIR,
    MANIFEST,
    REFLIGHTS_FILE,
    REFLIGHTS_META,
    SUMMARY_DIR,
    history_schema,
)

__all__ = ["read_manifest", "read_summary", "read_histories", "units_of", "read_reflights", "read_fidelity"]


# --- reading ----------------------------------------------------------------------------------------
def read_manifest(out: Path) -> dict:
    """The campaign's manifest.

    Parameters
    ----------
    out : Path
        The campaign folder.

    Returns
    -------
    dict
        ``manifest.json`` parsed.
    """
    return json.loads((Path(out) / MANIFEST).read_text())


def _parts(out: Path, kind: str) -> list[Path]:
    return sorted((Path(out) / kind).glob("part-*.parquet"))


def read_summary(out: Path, columns: list[str] | None = None) -> pd.DataFrame:
    """All summary rows of a campaign, sorted by run_id (complete chunks only).

    Parameters
    ----------
    out : Path
        The campaign folder.
    columns : list of str, optional
        Only these columns (Parquet column projection); default all.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    FileNotFoundError
        The campaign has no summary part yet.
    """
    parts = _parts(out, SUMMARY_DIR)
    if not parts:
        raise FileNotFoundError(f"{out}: no summary parts")
    tab = pa.concat_tables([pq.read_table(p, columns=columns) for p in parts])
    return tab.to_pandas().sort_values("run_id", kind="stable").reset_index(drop=True)


def read_histories(out: Path, run_ids: Iterable[int] | None = None) -> pd.DataFrame:
    """The retained time histories of a campaign, sorted by run_id and t (complete chunks only).

    Parameters
    ----------
    out : Path
        The campaign folder.
    run_ids : iterable of int, optional
        Only these runs (a Parquet filter); default all.

    Returns
    -------
    pandas.DataFrame
        Long table of the history schema (empty with its columns when none are retained).
    """
    parts = _parts(out, HISTORY_DIR)
    if not parts:
        return history_schema().empty_table().to_pandas()
    filt = None
    if run_ids is not None:
        filt = [("run_id", "in", [int(i) for i in run_ids])]
    tab = pa.concat_tables([pq.read_table(p, filters=filt) for p in parts])
    return tab.to_pandas().sort_values(["run_id", "t"], kind="stable").reset_index(drop=True)


def units_of(path: Path) -> dict[str, str]:
    """Column -> SI unit from a part file's schema metadata.

    Parameters
    ----------
    path : Path
        A part file.

    Returns
    -------
    dict
        Column -> unit (empty when the file records none).
    """
    md = pq.read_schema(path).metadata or {}
    return json.loads(md.get(b"units", b"{}"))


def read_reflights(campaign_dir) -> tuple[pd.DataFrame | None, dict]:
    """(rows, meta) of a campaign's re-flights (:mod:`mc.campaign.reflight`), or (None, {}) when it has none.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.

    Returns
    -------
    tuple
        ``(rows, meta)``: the re-flights' table and ``reflights.json``.
    """
    return _rows_and_meta(campaign_dir, REFLIGHTS_FILE, REFLIGHTS_META)


def read_fidelity(campaign_dir) -> tuple[pd.DataFrame | None, dict]:
    """(rows, meta) of a campaign's fidelity re-flights (``mc fidelity``), or (None, {}) when it has none.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.

    Returns
    -------
    tuple
        ``(rows, meta)``: ``fidelity.parquet`` (run_id and the summary outputs flown with the overrides) and
        ``fidelity.json`` (the overrides, the runs and how they were chosen).
    """
    return _rows_and_meta(campaign_dir, FIDELITY_FILE, FIDELITY_META)


def _rows_and_meta(campaign_dir, rows_name: str, meta_name: str) -> tuple[pd.DataFrame | None, dict]:
    out = Path(campaign_dir)
    p, m = out / rows_name, out / meta_name
    if not p.is_file() or not m.is_file():
        return None, {}
    return pd.read_parquet(p), json.loads(m.read_text())
