"""Reading a campaign directory (manifest, summary, histories) tolerantly.

Only the summary (one row per run, a few dozen columns) is loaded whole; histories are
streamed by :mod:`mc.analysis.envelopes` through :func:`history_files`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from mc.campaign.dataset_store import CHUNK_RECORDS_KEY, history_schema, resume_command, stored_chunks
from mc.constants import MU_EARTH_M3PS2, R_EARTH_M
from mc.errors import DatasetError, PathError
from mc.outputs import HISTORY, SUMMARY

__all__ = [
    "Campaign",
    "open_campaign",
    "KNOWN_OUTPUTS",
    "META_COLUMNS",
    "HISTORY_CHANNELS",
    "omega_orb",
    "derived_columns",
]

META_COLUMNS = ("run_id", "seed", "status", "fail_reason")
KNOWN_OUTPUTS = tuple(o.name for o in SUMMARY if o.group != "meta") + ("side_spread",)
"""Outputs of the contract (mc/outputs.py) plus the report-derived ``side_spread`` (derived_columns)."""
HISTORY_CHANNELS = tuple(o.name for o in HISTORY if o.name != "t")


def omega_orb(altitude_m: float) -> float:
    """Orbital rate sqrt(mu / (R + h)^3) of a circular orbit (1.1068e-3 1/s at 500 km).

    Parameters
    ----------
    altitude_m : float
        Altitude above the Earth's equatorial radius, m.

    Returns
    -------
    float
        The rate, 1/s.
    """
    return math.sqrt(MU_EARTH_M3PS2 / (R_EARTH_M + altitude_m) ** 3)


def derived_columns(df: pd.DataFrame) -> pd.DataFrame:
    """Add the report-derived outputs in place: ``side_spread`` = max/min - 1 of the final sides.

    Parameters
    ----------
    df : pandas.DataFrame
        A campaign's summary (with ``side_final_1`` .. ``side_final_3``, m, for side_spread).

    Returns
    -------
    pandas.DataFrame
        ``df`` itself.
    """
    sides = [c for c in ("side_final_1", "side_final_2", "side_final_3") if c in df]
    if len(sides) == 3 and "side_spread" not in df:
        s = df[sides].to_numpy(dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            df["side_spread"] = s.max(axis=1) / s.min(axis=1) - 1.0
    return df


@dataclass
class Campaign:
    path: Path
    manifest: dict
    summary: pd.DataFrame
    input_columns: list[str]
    output_columns: list[str]
    history_files: list[Path] = field(default_factory=list)
    chunk_records: list[dict] = field(default_factory=list)  # the chunks' completion records, in chunk order

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def n(self) -> int:
        return len(self.summary)

    @property
    def completeness(self) -> tuple[int, int | None, str]:
        """(runs done, runs planned or None, manifest status): what the campaign holds vs. what it planned."""
        m = self.manifest
        planned = m.get("n_runs")
        planned = int(planned) if isinstance(planned, (int, float)) and not isinstance(planned, bool) else None
        return self.n, planned, str(m.get("status", "") or "")

    @property
    def incomplete(self) -> str:
        """One line when the campaign is incomplete (fewer runs than planned, or its manifest does not say
        complete: interrupted, or still running), else ''."""
        done, planned, status = self.completeness
        short = planned is not None and done < planned
        unfinished = status not in ("", "complete")
        if status == "stopped" and self.sequential.get("verdict") in ("PASS", "FAIL"):
            return ""  # stopped on purpose by `mc run --until-decided`: decided, not cut short
        if not (short or unfinished):
            return ""
        of = f"{done} of {planned} planned runs done" if planned is not None else f"{done} runs, planned unknown"
        return f"INCOMPLETE campaign: {of} (manifest status {status or '?'})"

    @property
    def sequential(self) -> dict:
        """The record of ``mc run --until-decided`` (OUT/sequential.json: looks, k, n, verdict), or {}."""
        try:
            d = json.loads((self.path / "sequential.json").read_text())
            return d if isinstance(d, dict) else {}
        except (OSError, ValueError):
            return {}

    @property
    def design(self) -> str:
        return str(self.manifest.get("design", "random"))

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of completed runs (status == 0)."""
        st = self.summary["status"] if "status" in self.summary else pd.Series(0, index=self.summary.index)
        return pd.to_numeric(st, errors="coerce").fillna(-1).to_numpy() == 0

    def altitude_m(self) -> float:
        """Altitude of the base case, m (from the manifest's resolved ``base_case``)."""
        base = self.manifest.get("base_case")
        if not isinstance(base, dict) or "altitude_m" not in base:
            raise DatasetError(f"{self.path}: manifest: base_case.altitude_m missing (not written by mc run)")
        return float(base["altitude_m"])

    def omega_orb(self) -> float:
        return omega_orb(self.altitude_m())

    def summary_table(self) -> pa.Table:
        """The summary (one row per run, sorted by run_id) as a pyarrow Table."""
        return pa.Table.from_pandas(self.summary, preserve_index=False)

    def histories_table(self, run_ids=None, columns=None) -> pa.Table:
        """Time histories (long table: run_id, t, channels) of the runs that kept them, as a pyarrow
        Table; ``run_ids`` and ``columns`` restrict what is read."""
        cols = None if columns is None else list(dict.fromkeys(["run_id", "t", *columns]))
        filt = None if run_ids is None else [("run_id", "in", [int(i) for i in run_ids])]
        tabs = [pq.read_table(f, columns=cols, filters=filt) for f in self.history_files]
        if not tabs:
            empty = history_schema().empty_table()
            return empty if cols is None else empty.select(cols)
        return pa.concat_tables(tabs)

    def histories(self, run_ids=None, columns=None) -> pd.DataFrame:
        """:meth:`histories_table` as a pandas DataFrame sorted by run_id and t."""
        df = self.histories_table(run_ids, columns).to_pandas()
        return df.sort_values(["run_id", "t"], kind="stable").reset_index(drop=True)


def _read_manifest(path: Path) -> dict:
    mf = path / "manifest.json"
    if not mf.is_file():
        raise DatasetError(f"{path}: no manifest.json (not a campaign written by mc run)")
    try:
        data = json.loads(mf.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{mf}: unreadable manifest: {exc}") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{mf}: manifest is not a JSON object")
    return data


MANIFEST_KEYS = (
    "status",
    "n",
    "n_runs",
    "design",
    "seed",
    "chunk_size",
    "base_case",
    "spec",
    "software",
    "columns",
)
"""Keys of ``manifest.json`` (written by :func:`mc.campaign.run_campaign`) that the analysis reads; and the
chunks' records, ``chunk_records`` (the folder ``chunks/``) or, in a manifest written before it, ``chunks``."""


def open_campaign(path: str | Path) -> Campaign:
    """Open a campaign dataset (manifest, summary as pandas; histories on demand, pandas or pyarrow).

    Parameters
    ----------
    path : str or Path
        The campaign folder (``runs/NAME``).

    Returns
    -------
    Campaign
        The manifest, the summary (one row per run, sorted by run_id) and readers of the histories.

    Raises
    ------
    mc.errors.PathError
        The folder is missing.
    mc.errors.DatasetError
        It holds no readable summary (one line).
    """
    p = Path(path)
    if not p.is_dir():
        raise PathError(f"{p}: campaign directory not found")
    manifest = _read_manifest(p)
    missing = [k for k in MANIFEST_KEYS if k not in manifest]
    missing += [] if "chunks" in manifest or CHUNK_RECORDS_KEY in manifest else ["chunks"]
    if missing:
        raise DatasetError(f"{p / 'manifest.json'}: {missing[0]}: missing (not a campaign written by mc run)")
    records = _verified_records(p, manifest)
    files = [p / records[k]["summary"]["file"] for k in sorted(records)]
    if not files:
        raise DatasetError(f"{p}: no summary/part-*.parquet (not a campaign, or nothing run yet)")
    try:
        frames = [pq.read_table(f).to_pandas() for f in files]
    except Exception as exc:  # pyarrow raises several types
        raise DatasetError(f"{p}: unreadable summary: {exc}".splitlines()[0]) from None
    df = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
    if "run_id" not in df:
        raise DatasetError(f"{p}: summary: column run_id missing")
    df = df.sort_values("run_id", kind="stable").drop_duplicates("run_id", keep="last")
    df = df.reset_index(drop=True)
    if "status" not in df:
        df["status"] = 0
    derived_columns(df)
    inputs = [c for c in manifest["columns"]["inputs"] if c in df.columns]
    outputs = [c for c in df.columns if c in KNOWN_OUTPUTS]
    return Campaign(
        path=p,
        manifest=manifest,
        summary=df,
        input_columns=list(inputs),
        output_columns=outputs,
        history_files=[p / records[k]["history"]["file"] for k in sorted(records) if records[k].get("history")],
        chunk_records=[records[k] for k in sorted(records)],
    )


def _verified_records(p: Path, manifest: dict) -> dict[int, dict]:
    """The chunk records of the campaign ``p`` whose parts match their checksums, as ``--resume`` checks
    them (:func:`mc.campaign.dataset_store.stored_chunks`, one source of truth); a mismatch anywhere (a
    part swapped in or corrupted, another campaign's manifest, a damaged nominal.parquet or
    program.parquet) is one line naming the command that repairs it (DatasetError: exit 2)."""
    records, problem = stored_chunks(p, manifest)
    if problem is None:
        return records
    if problem.startswith("manifest.json"):
        fix = "restore the campaign's own manifest.json, or run the campaign again into another --out"
    else:
        fix = f"repair it: {resume_command(p, manifest)}"
    raise DatasetError(f"{p}: {problem}; the data cannot be trusted; {fix}")
