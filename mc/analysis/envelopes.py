"""Streaming envelopes of the histories: median, 50/90/99 % bands and min/max against time.

Method (exact percentiles, bounded memory).  The histories are a long table
(run_id, t, channels) spread over many parquet files.  We never load all channels of all
runs: the work is cut into *passes*, each covering a group of channels (or, for very large
campaigns, one channel and a block of time points) whose (runs x time points) float32
matrix fits ``memory_budget_mb``.  A pass streams every history file with
``ParquetFile.iter_batches`` reading only run_id, t and that pass's columns, scatters the
values into the matrix (row = completed run, column = index on the common time grid), then
takes exact quantiles per time point (``numpy.quantile``, linear interpolation, the numpy
default) in column blocks, and frees the matrix.

Why not a streaming quantile sketch (t-digest, P^2, KLL): a sketch per time point and
channel gives approximate tails, exactly where the 99 % band and min/max matter, and its
error is hard to state in a report.  Exact order statistics cost one float32 per run and
time point *for the channels of one pass only*: N = 100 000 runs x 401 points = 160 MB per
channel, so a 512 MB budget handles three channels per pass (13 channels -> 5 passes over
the files, each reading only its columns); beyond that one channel is split in time blocks.
The result is identical to numpy on the full data (tests/analysis/test_report_envelopes.py).

Completed runs (status == 0) make the bands; failed runs and any requested runs (e.g. the
worst ones) are kept aside as individual traces to be highlighted.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mc.campaign.dataset_store import NOMINAL, NOMINAL_RUN_ID
from mc.errors import DatasetError, PathError
from mc.outputs import HISTORY

from .dataset_reader import HISTORY_CHANNELS, Campaign

__all__ = ["Envelope", "compute_envelopes", "time_grid", "load_nominal", "QUANTILES", "BANDS", "plan_passes"]

# quantiles kept: 99 % band (0.5-99.5), 90 % band (5-95), 50 % band (25-75), median
QUANTILES = (0.005, 0.05, 0.25, 0.5, 0.75, 0.95, 0.995)
BANDS = ((0.99, 0.005, 0.995), (0.90, 0.05, 0.95), (0.50, 0.25, 0.75))
_BATCH = 1 << 18
_ITEM = 8


@dataclass
class Envelope:
    channel: str
    t: np.ndarray  # (n_t,) common time grid, s
    q: dict  # quantile -> (n_t,) float
    min: np.ndarray
    max: np.ndarray
    count: np.ndarray  # completed runs with a value at each time point
    traces: dict = field(default_factory=dict)  # run_id -> (n_t,) float32 (NaN where absent)
    nominal: np.ndarray | None = None  # (n_t,) or None
    unit: str = ""  # from the parquet schema metadata 'units' (else the documented one)

    @property
    def median(self) -> np.ndarray:
        return self.q[0.5]

    def band(self, level: float) -> tuple[np.ndarray, np.ndarray]:
        for lv, lo, hi in BANDS:
            if abs(lv - level) < 1e-9:
                return self.q[lo], self.q[hi]
        raise KeyError(level)


def _iter(f: Path, columns: list[str]):
    pf = pq.ParquetFile(f)
    for b in pf.iter_batches(batch_size=_BATCH, columns=columns):
        yield b


def time_grid(files: list[Path]) -> np.ndarray:
    """The common time grid: the sorted union of the time values of the history files.

    Parameters
    ----------
    files : list of Path
        The history parts.

    Returns
    -------
    ndarray
        The times, s (truncated runs are a subset); empty without files.
    """
    grid = None
    for f in files:
        for b in _iter(f, ["t"]):
            u = np.unique(b.column(0).to_numpy(zero_copy_only=False))
            grid = u if grid is None else np.union1d(grid, u)
    if grid is None:
        return np.zeros(0, np.float32)
    return grid


def _locate(grid: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of t on the grid, -1 where t is not a grid point."""
    j = np.searchsorted(grid, t)
    j = np.clip(j, 0, grid.size - 1)
    ok = grid[j] == t
    return np.where(ok, j, -1)


def plan_passes(
    n_rows: int, n_t: int, channels: list[str], memory_budget_mb: float
) -> list[tuple[list[str], int, int]]:
    """The passes of :func:`compute_envelopes` whose matrices fit the memory budget.

    Each pass holds an (n_rows x (j1 - j0) x len(channels)) matrix, planned at 8 bytes a value (the
    interval extremes are float64 so that envelopes of peaks are exact).

    Parameters
    ----------
    n_rows : int
        Runs read (completed and traced).
    n_t : int
        Points of the time grid.
    channels : list of str
        The channels.
    memory_budget_mb : float
        The budget in MiB.

    Returns
    -------
    list of tuple of (list of str, int, int)
        (channels, j0, j1) per pass: whole channels grouped when one fits, else time slices of one channel.
    """
    budget = max(memory_budget_mb, 1.0) * 2**20
    per_ch = max(n_rows, 1) * n_t * _ITEM
    if per_ch <= budget:
        g = max(1, int(budget // per_ch))
        return [(channels[i : i + g], 0, n_t) for i in range(0, len(channels), g)]
    nb = max(1, int(budget // (max(n_rows, 1) * _ITEM)))
    return [([c], j0, min(n_t, j0 + nb)) for c in channels for j0 in range(0, n_t, nb)]


def _lerp(a, b, t):
    """numpy's linear interpolation of np.quantile (method 'linear'), bit for bit."""
    d = b - a
    return np.where(t >= 0.5, b - d * (1 - t), a + d * t)


def _quantiles(mat: np.ndarray, qs, block: int = 64):
    """Exact quantiles (numpy's 'linear' method, NaN ignored), min, max and count per column of ``mat`` (runs
    x time points).  Each block of columns is transposed to contiguous rows and sorted once (NaN last); the
    quantiles are read off the sorted rows.  One sort per time point is ~4x faster than np.nanquantile's
    partitions for seven quantiles (0.27 s against 1.2 s for 5000 runs x 1116 points)."""
    n_t = mat.shape[1]
    qs = np.asarray(qs, float)
    out = np.full((len(qs), n_t), np.nan)
    mn = np.full(n_t, np.nan)
    mx = np.full(n_t, np.nan)
    cnt = np.zeros(n_t, np.int64)
    for j0 in range(0, n_t, block):
        srt = np.sort(mat[:, j0 : j0 + block].T, axis=1)  # (time points, runs), NaN last
        if srt.shape[1] == 0:
            continue
        c = (~np.isnan(srt)).sum(axis=1)
        j1 = j0 + srt.shape[0]
        cnt[j0:j1] = c
        have = c > 0
        if not have.any():
            continue
        s_, c_ = srt[have], c[have]
        rows = np.arange(s_.shape[0])[:, None]
        v = qs[None, :] * (c_[:, None] - 1)
        lo = np.floor(v).astype(np.int64)
        hi = np.minimum(lo + 1, c_[:, None] - 1)
        q = _lerp(s_[rows, lo], s_[rows, hi], v - lo)
        idx = np.flatnonzero(have) + j0
        out[:, idx] = q.T
        mn[idx] = s_[:, 0]
        mx[idx] = s_[rows[:, 0], c_ - 1]
    return out, mn, mx, cnt


def compute_envelopes(
    campaign: Campaign,
    channels=None,
    *,
    memory_budget_mb: float = 512.0,
    highlight_ids=None,
    max_failed_traces: int = 20,
    nominal=None,
    quantiles=QUANTILES,
) -> dict[str, Envelope]:
    """Exact per-time-point quantiles of each channel over the completed runs, streamed.

    The histories are read in passes that fit ``memory_budget_mb`` (:func:`plan_passes`); no run's
    history is held whole.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    channels : sequence of str, optional
        History channels (default: every channel of the contract present in the files).
    memory_budget_mb : float
        Memory budget of one pass in MiB.
    highlight_ids : sequence of int, optional
        Extra run ids whose traces are returned (e.g. the worst runs).
    max_failed_traces : int
        Failed runs (status != 0) are returned as traces too, at most this many.
    nominal : pandas.DataFrame, optional
        The nominal history (t and channels) to interpolate onto the grid.
    quantiles : sequence of float
        The quantile levels (default :data:`QUANTILES`).

    Returns
    -------
    dict
        Channel -> :class:`Envelope` on the common time grid; empty when the campaign kept no histories.
    """
    files = list(campaign.history_files)
    if not files:
        return {}
    schema = pq.ParquetFile(files[0]).schema_arrow
    present = set(schema.names)
    units = history_units(schema)
    channels = [c for c in (channels or HISTORY_CHANNELS) if c in present]
    if not channels:
        return {}
    df = campaign.summary
    ok_mask = campaign.ok
    ok_ids = np.sort(df["run_id"].to_numpy()[ok_mask].astype(np.int64))
    failed_ids = df["run_id"].to_numpy()[~ok_mask].astype(np.int64)[:max_failed_traces]
    hl = np.unique(
        np.concatenate([failed_ids, np.asarray([] if highlight_ids is None else list(highlight_ids), np.int64)])
    )
    grid = time_grid(files)
    n_t, n_ok, n_hl = grid.size, ok_ids.size, hl.size
    res = {
        c: dict(
            q=np.full((len(quantiles), n_t), np.nan),
            mn=np.full(n_t, np.nan),
            mx=np.full(n_t, np.nan),
            cnt=np.zeros(n_t, np.int64),
            tr=np.full((n_hl, n_t), np.nan),
        )
        for c in channels
    }
    for chans, j0, j1 in plan_passes(n_ok, n_t, channels, memory_budget_mb):
        width = j1 - j0
        mats = {
            c: np.full((n_ok, width), np.nan, np.float64 if schema.field(c).type == pa.float64() else np.float32)
            for c in chans
        }
        for f in files:
            for b in _iter(f, ["run_id", "t", *chans]):
                rid = b.column(0).to_numpy(zero_copy_only=False).astype(np.int64, copy=False)
                col = _locate(grid, b.column(1).to_numpy(zero_copy_only=False)) - j0
                incol = (col >= 0) & (col < width)
                if n_ok:
                    row = np.clip(np.searchsorted(ok_ids, rid), 0, n_ok - 1)
                    sel = incol & (ok_ids[row] == rid)
                    r, cc = row[sel], col[sel]
                else:
                    sel = None
                if n_hl:
                    hrow = np.clip(np.searchsorted(hl, rid), 0, n_hl - 1)
                    hsel = incol & (hl[hrow] == rid)
                for k, c in enumerate(chans):
                    v = b.column(2 + k).to_numpy(zero_copy_only=False)
                    if n_ok:
                        mats[c][r, cc] = v[sel]
                    if n_hl and hsel.any():
                        res[c]["tr"][hrow[hsel], col[hsel] + j0] = v[hsel]
        for c in chans:
            qv, mn, mx, cnt = _quantiles(mats[c], quantiles)
            res[c]["q"][:, j0:j1] = qv
            res[c]["mn"][j0:j1] = mn
            res[c]["mx"][j0:j1] = mx
            res[c]["cnt"][j0:j1] = cnt
        del mats
    nom = _nominal_on_grid(nominal, grid, channels)
    out = {}
    for c in channels:
        d = res[c]
        out[c] = Envelope(
            channel=c,
            t=grid.astype(float),
            q={q: d["q"][i] for i, q in enumerate(quantiles)},
            min=d["mn"],
            max=d["mx"],
            count=d["cnt"],
            traces={int(rid): d["tr"][i] for i, rid in enumerate(hl)},
            nominal=None if nom is None else nom.get(c),
            unit=units.get(c, ""),
        )
    return out


DOCUMENTED_UNITS = {"t": "s", **{o.name: o.unit for o in HISTORY}}
"""Units of the history channels (the output contract), used when a file's metadata lacks them."""


def history_units(schema) -> dict:
    """Units of the history columns: the schema metadata ``units`` (JSON) when present, else the
    contract's (angles in degrees)."""
    raw = (schema.metadata or {}).get(b"units")
    return {**DOCUMENTED_UNITS, **({k: str(v) for k, v in json.loads(raw).items()} if raw else {})}


def _nominal_on_grid(nominal, grid, channels):
    if nominal is None or len(grid) == 0:
        return None
    t = np.asarray(nominal["t"], float)
    order = np.argsort(t)
    return {
        c: np.interp(grid.astype(float), t[order], np.asarray(nominal[c], float)[order], left=np.nan, right=np.nan)
        for c in channels
        if c in nominal
    }


def load_nominal(path=None, campaign: Campaign | None = None):
    """The nominal history and a note saying where it came from.

    From ``path`` when given, else from the campaign's ``nominal.parquet`` (the undispersed base case,
    flown by the campaign's runner and stored with run_id -1).  The report never runs the simulator: a
    campaign without a stored nominal gets no overlay, and the note says so.

    Parameters
    ----------
    path : str or Path, optional
        A nominal history parquet.
    campaign : Campaign, optional
        The campaign whose stored nominal is used without ``path``.

    Returns
    -------
    tuple of (pandas.DataFrame or None, str)
        The history (t and channels) or None, and the note.
    """
    if path is None and campaign is None:
        return None, "no nominal overlay"
    p = Path(path) if path is not None else campaign.path / NOMINAL
    if not p.is_file():
        if path is not None:
            raise PathError(f"{p}: nominal history not found")
        return None, f"no nominal overlay: the campaign stored no {NOMINAL}"
    df = pq.read_table(p).to_pandas()
    if "run_id" in df:
        df = df[df["run_id"] == NOMINAL_RUN_ID]
    if "t" not in df or df.empty:
        raise DatasetError(f"{p}: no nominal history (run_id {NOMINAL_RUN_ID}, column t)")
    return df.reset_index(drop=True), f"nominal from {p}"
