"""The on-disk campaign dataset ``runs/<name>/``.

Layout::

    manifest.json                      spec (verbatim + parsed), seed, n, design, chunking, versions,
                                       chunk list with row counts and sha256 checksums
    summary/part-00000.parquet ...     one row per run (run_id, seed, status, fail_reason, inputs, outputs)
    histories/part-00000.parquet ...   float32 long table (run_id, t, alpha_1..3, ...), if retained
    chunks/chunk-00000.json ...        completion record of each chunk (the truth used by --resume)
    nominal.parquet                    the undispersed base case flown by the campaign's runner (history
                                       table, run_id -1): the report's nominal overlay
    program.parquet                    the nominal program every run flies (real simulator only)
    .mc-lock                           the writer's lock (fcntl.flock; holds the pid and host of the
                                       writer while it runs, empty after a clean exit)

Every file is written under a hidden temporary name in its final folder and then ``os.replace``d,
so a reader (or a resume after SIGKILL) never sees a half-written part.  Part files hold the SI unit
of every column in the parquet schema metadata (key ``units``, a JSON object column -> unit).  A
chunk counts as done only when its record exists and the checksums of its parts match.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import socket
import stat
import subprocess
import sys
import time
from dataclasses import dataclass
from importlib import metadata as _md
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from mc.outputs import HISTORY, SUMMARY
from mc.errors import InputError, PathError
from mc.paths import is_temporary, os_reason, sha256_file, write_bytes_atomic, write_json_atomic

from ..version import __version__
from .types import HISTORY_UNITS

__all__ = [
    "SWEEP_MANIFEST",
    "FORMAT",
    "MANIFEST",
    "SUMMARY_DIR",
    "HISTORY_DIR",
    "CHUNK_DIR",
    "NOMINAL",
    "PROGRAM",
    "NOMINAL_RUN_ID",
    "REFLIGHTS_FILE",
    "REFLIGHTS_META",
    "read_reflights",
    "summary_schema",
    "history_schema",
    "summary_table",
    "history_table",
    "write_parquet_atomic",
    "write_json_atomic",
    "sha256_file",
    "part_name",
    "chunk_record_path",
    "load_chunk_records",
    "verify_chunk",
    "part_problem",
    "nominal_problem",
    "stored_chunks",
    "resume_command",
    "read_manifest",
    "read_summary",
    "read_histories",
    "git_revision",
    "software_versions",
    "utc_now",
    "ManifestHead",
    "build_manifest",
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
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


# --- schemas (from the output contract, mc/outputs.py) ----------------------------------------------
def summary_schema(input_columns: list[str], input_units: dict[str, str]) -> pa.Schema:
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
    fields = [_field("run_id", pa.int32(), "-", "index of the run")]
    fields += [_field(o.name, _ARROW[o.dtype], o.unit, o.description) for o in HISTORY]
    return pa.schema(fields, metadata={"units": json.dumps(HISTORY_UNITS), "mc_format": str(FORMAT)})


def summary_table(rows: list[dict], schema: pa.Schema) -> pa.Table:
    """Rows (dicts holding every schema column; missing outputs -> null) in run_id order."""
    rows = sorted(rows, key=lambda r: r["run_id"])
    cols = {}
    for f in schema:
        vals = [r.get(f.name) for r in rows]
        if pa.types.is_floating(f.type):
            vals = [np.nan if v is None else float(v) for v in vals]
        cols[f.name] = pa.array(vals, type=f.type)
    return pa.table(cols, schema=schema)


def history_table(hist: dict[str, np.ndarray] | None, schema: pa.Schema) -> pa.Table:
    if not hist:
        return schema.empty_table()
    return pa.table({f.name: pa.array(np.asarray(hist[f.name]), type=f.type) for f in schema}, schema=schema)


# --- atomic writes ----------------------------------------------------------------------------------
def _atomic_bytes(data: bytes, path: Path) -> None:
    write_bytes_atomic(data, path)


def write_parquet_atomic(table: pa.Table, path: Path) -> dict:
    """Write a parquet file atomically; returns {file, sha256, bytes, rows}."""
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


class CampaignLocked(InputError):
    """Another live process writes the campaign folder (one line naming it; exit 2, nothing written)."""


_HELD: dict[str, int] = {}
"""Campaign folders whose lock this process holds (realpath -> file descriptor); re-entrant."""


def _holder_text(raw: bytes) -> str:
    try:
        h = json.loads(raw.decode())
        return f"pid {h['pid']} on host {h['host']}, {h.get('command', 'mc')} since {h.get('since_utc', '?')}"
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        return "a process that did not say who it is"


def _read_fd(fd: int) -> bytes:
    try:
        return os.pread(fd, 4096, 0)
    except OSError:
        return b""


@contextlib.contextmanager
def campaign_lock(out: Path, command: str = "mc run"):
    """Hold the lock of a campaign folder (which must exist) while writing it.

    ``fcntl.flock`` on ``<out>/.mc-lock``: a second writer (another process, or another open of the same
    folder) is refused at once with one line naming the holder's pid and host, so that it neither computes
    the same chunks nor deletes the live writer's temporaries.  The kernel releases the lock when its
    holder dies, SIGKILL included: the next writer takes it over and logs whose it was.  A clean exit
    leaves the file empty.  Re-entrant within one process.  (Over NFS, Linux maps flock onto the server's
    byte-range locks, so writers on two hosts exclude each other too.)
    """
    out = Path(out)
    key = os.path.realpath(out)
    if key in _HELD:
        yield
        return
    path = out / LOCK
    fd = _open_lock_file(path)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        raw = _read_fd(fd)
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise CampaignLocked(
                f"{out}: locked by another writer ({_holder_text(raw)}); wait for it to end, or choose another --out"
            ) from None
        raise PathError(f"{path}: cannot lock: {os_reason(exc)}") from None
    stale = _read_fd(fd)
    if stale.strip():
        import logging

        logging.getLogger(__name__).warning("%s: took over the lock of %s", out, _takeover_text(stale))
    me = json.dumps(
        {"pid": os.getpid(), "host": socket.gethostname(), "command": command, "since_utc": utc_now()}
    ).encode()
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, me, 0)
    except OSError:
        pass  # a full disk: the lock holds all the same, only its holder's name is missing
    _HELD[key] = fd
    try:
        yield
    finally:
        _HELD.pop(key, None)
        try:
            os.ftruncate(fd, 0)
        except OSError:
            pass
        os.close(fd)


def _open_lock_file(path: Path) -> int:
    """Open (or create) the lock file ``path`` for :func:`campaign_lock`, refusing anything but a regular file.

    O_NOFOLLOW: a symbolic link named ``.mc-lock`` is refused, never followed, so a link to a user's file
    cannot truncate it and a dangling link cannot create its target outside the folder (issue 29, B.4).
    O_NONBLOCK keeps a FIFO of that name from blocking the open; fstat then refuses it, a device or a
    folder alike, before anything is written.
    """
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise PathError(f"{path}: the campaign's lock is a symbolic link; remove it (rm {path})") from None
        raise PathError(f"{path}: cannot open the campaign's lock: {os_reason(exc)}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise PathError(f"{path}: the campaign's lock is not a regular file; remove it (rm {path})")
    return fd


def _takeover_text(raw: bytes) -> str:
    """Whose lock :func:`campaign_lock` took over, and whether that process is gone or only let go of it
    (a live pid on this host is not said to have ended: issue 29, C.11)."""
    who = _holder_text(raw)
    try:
        holder = json.loads(raw.decode())
        pid, host = int(holder["pid"]), holder.get("host")
    except (ValueError, TypeError, KeyError, UnicodeDecodeError):
        return f"{who}, which ended without releasing it (killed?)"
    if host == socket.gethostname() and pid > 0:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return f"{who}, which ended without releasing it (killed?)"
        except OSError:
            pass  # EPERM: it exists, owned by someone else
        return f"{who}, which is still running but no longer holds it"
    return f"{who}, which ended without releasing it (killed?)"


def release_and_remove_lock(out: Path) -> None:
    """For a campaign that failed before its first chunk: delete the lock file while it is still held
    (its folder is then removed); the lock itself is released when :func:`campaign_lock` exits."""
    try:
        (Path(out) / LOCK).unlink()
    except OSError:
        pass


def clean_temporaries(out: Path) -> None:
    """Delete the temporaries a killed writer left behind (only names of :func:`mc.paths.is_temporary`);
    called only under :func:`campaign_lock`, so no live writer's temporary is touched."""
    for d in (out, out / SUMMARY_DIR, out / HISTORY_DIR, out / CHUNK_DIR):
        if d.is_dir():
            for p in d.glob(".*.tmp-*"):
                if not is_temporary(p.name) or not p.is_file():
                    continue
                try:
                    p.unlink()
                except OSError:
                    pass


# --- chunks ---------------------------------------------------------------------------------------
def part_name(kind: str, index: int) -> str:
    return f"{kind}/part-{index:05d}.parquet"


def chunk_record_path(out: Path, index: int) -> Path:
    return Path(out) / CHUNK_DIR / f"chunk-{index:05d}.json"


def load_chunk_records(out: Path) -> dict[int, dict]:
    recs = {}
    d = Path(out) / CHUNK_DIR
    if not d.is_dir():
        return recs
    for p in sorted(d.glob("chunk-*.json")):
        try:
            rec = json.loads(p.read_text())
            recs[int(rec["index"])] = rec
        except (OSError, ValueError, KeyError, TypeError):
            continue  # unreadable record: the chunk is recomputed
    return recs


def verify_chunk(out: Path, rec: dict, run_start: int, run_stop: int, want_history: bool) -> bool:
    """True when the chunk's record matches the expected run range and its parts' checksums."""
    return chunk_problem(out, rec, run_start, run_stop, want_history) is None


def chunk_problem(out: Path, rec: dict, run_start: int, run_stop: int, want_history: bool) -> str | None:
    """Why a chunk's record cannot be trusted (its parts missing, truncated or corrupted), or None."""
    out = Path(out)
    try:
        if (rec["run_start"], rec["run_stop"]) != (run_start, run_stop):
            return f"record covers runs {rec['run_start']}..{rec['run_stop'] - 1}, expected {run_start}..{run_stop - 1}"
        if rec["summary"]["rows"] != run_stop - run_start:
            return f"summary holds {rec['summary']['rows']} rows, expected {run_stop - run_start}"
        parts = [rec["summary"]] + ([rec["history"]] if want_history else [])
        for part in parts:
            if part is None:
                return "record lacks a part"
            problem = part_problem(out, part)
            if problem:
                return problem
        return None
    except (KeyError, TypeError) as exc:
        return f"malformed record ({type(exc).__name__}: {exc})"


def part_problem(out: Path, part: dict) -> str | None:
    """Why a stored file ``{file, bytes, sha256}`` of a campaign folder differs from its record, or None:
    the one check of chunk parts, ``nominal.parquet`` and ``program.parquet`` (resume, check, report)."""
    try:
        p = Path(out) / part["file"]
        if not p.is_file():
            return f"{part['file']} is missing"
        if p.stat().st_size != part["bytes"]:
            return f"{part['file']} has {p.stat().st_size} bytes, the record says {part['bytes']} (truncated?)"
        if sha256_file(p) != part["sha256"]:
            return f"{part['file']}: sha256 checksum mismatch (corrupted)"
        return None
    except (KeyError, TypeError) as exc:
        return f"malformed record of a part ({type(exc).__name__}: {exc})"
    except OSError as exc:
        return f"unreadable part ({exc.strerror or exc})"


def nominal_problem(out: Path, nominal: dict | None) -> str | None:
    """Why the nominal's side files (``nominal.parquet``, ``program.parquet``) differ from the manifest's
    record ``nominal``, or None (also when there is no record yet: the campaign has not flown it).

    A program recorded by name only (manifests before issue 29) must be a non-empty regular file."""
    if not isinstance(nominal, dict):
        return None
    for key in ("history", "program"):
        part = nominal.get(key)
        if part is None:
            continue
        if isinstance(part, str):  # an older manifest: the name only
            p = Path(out) / part
            if not p.is_file() or p.stat().st_size == 0:
                return f"{part} is missing or empty"
            continue
        problem = part_problem(out, part)
        if problem:
            return problem
    return None


def stored_chunks(out: Path, manifest: dict) -> tuple[dict[int, dict], str | None]:
    """The chunk records a reader trusts, and why the folder cannot be trusted (or None).

    The records are the manifest's chunk list, with the completion records of ``chunks/`` that a killed
    writer left beyond it.  A problem is the first of: a record whose parts are missing, truncated or
    corrupted (:func:`chunk_problem`, as ``--resume`` checks them); a completion record whose checksum
    differs from the manifest's (the manifest of another campaign); the nominal's side files
    (:func:`nominal_problem`).  A part that no record holds (a writer killed between the part and its
    record) is not a chunk: readers skip it, as ``--resume`` recomputes it.
    """
    out = Path(out)
    listed = manifest.get("chunks")
    if not isinstance(listed, list):
        return {}, "manifest.json: chunks: not a list"
    recs: dict[int, dict] = {}
    for rec in listed:
        if not isinstance(rec, dict) or not isinstance(rec.get("index"), int):
            return {}, "manifest.json: chunks: a malformed record"
        recs[rec["index"]] = rec
    for k, rec in load_chunk_records(out).items():
        m = recs.get(k)
        if m is None:
            recs[k] = rec
        elif (m.get("summary") or {}).get("sha256") != (rec.get("summary") or {}).get("sha256"):
            return (
                recs,
                f"manifest.json: chunk {k} differs from {CHUNK_DIR}/chunk-{k:05d}.json (another campaign's manifest?)",
            )
    for k in sorted(recs):
        rec = recs[k]
        problem = chunk_problem(out, rec, rec.get("run_start"), rec.get("run_stop"), rec.get("history") is not None)
        if problem:
            return recs, f"chunk {k}: {problem}"
    problem = nominal_problem(out, manifest.get("nominal"))
    return recs, problem


def resume_command(out: Path, manifest: dict) -> str:
    """The ``mc run ... --resume`` that re-runs the damaged chunks of the campaign ``out`` (from its manifest)."""
    ident = manifest.get("identity") or {}
    spec = (manifest.get("spec") or {}).get("origin", "SPEC")
    cmd = f"mc run {spec} -n {ident.get('n', manifest.get('n'))} --seed {ident.get('seed', manifest.get('seed'))}"
    if ident.get("design", "random") != "random":
        cmd += f" --design {ident['design']}"
    return cmd + f" --chunk-size {ident.get('chunk_size')} --history {ident.get('history')} --out {out} --resume"


# --- the manifest ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class ManifestHead:
    """What ``manifest.json`` says of a campaign itself: fixed from its plan while it runs.

    Parameters
    ----------
    name : str
        The campaign folder's name.
    identity : dict
        What a resume must match: format, spec_identity (sha256), seed, n, design, n_runs, chunk_size,
        history.
    spec : dict
        The spec: origin, name, base, text (verbatim) and parsed (canonical form).
    base_case : dict
        The resolved base case (every Case field, SI units).
    base_case_table : list of dict
        Rows (name, value, unit, source, paper, in_paper) of the base case for the report.
    seed : int
        Campaign seed.
    n : int
        Runs asked for (saltelli: base samples).
    n_runs : int
        Runs of the design.
    design : str
        Sampling design.
    chunk_size : int
        Runs per chunk.
    n_chunks : int
        Chunks of the campaign.
    history : str
        Canonical history policy.
    columns : dict
        inputs, outputs, unit_columns and nondeterministic column names.
    units : dict
        SI unit of every summary and history column.
    saltelli_problem : dict or None
        The SALib problem of a saltelli design.
    second_order : bool or None
        Saltelli designs: whether second-order indices are drawn.
    execution : dict
        backend, jobs, scheduler, run_budget and chunk_watchdog_s (s); :func:`build_manifest` adds
        where the chunks ran.
    """

    name: str
    identity: dict
    spec: dict
    base_case: dict
    base_case_table: list
    seed: int
    n: int
    n_runs: int
    design: str
    chunk_size: int
    n_chunks: int
    history: str
    columns: dict
    units: dict
    saltelli_problem: dict | None
    second_order: bool | None
    execution: dict


def build_manifest(
    head: ManifestHead,
    status: str,
    *,
    created_utc: str,
    software: dict,
    ran_on: dict,
    records: list[dict],
    nominal: dict | None,
    stacks: dict | None = None,
) -> dict:
    """The ``manifest.json`` document of a campaign (rewritten while it runs).

    Parameters
    ----------
    head : ManifestHead
        What is fixed for the campaign.
    status : str
        running | complete | interrupted | stopped | incomplete.
    created_utc : str
        When the campaign was first started (ISO 8601, UTC).
    software : dict
        Versions of mc and its libraries, git_revision and git_dirty of this code.
    ran_on : dict
        Where the chunks really run (filled by the executor).
    records : list of dict
        Completion records of the chunks done, in chunk order.
    nominal : dict or None
        The record of the nominal run stored in the dataset (None until it is flown).
    stacks : dict or None
        The numeric stacks the chunks were computed on (id -> :func:`mc.campaign.numeric_stack.numeric_stack`;
        each chunk record names its ``stack`` id): equal stacks give bit-identical results.

    Returns
    -------
    dict
        The manifest, JSON-able, in the key order of the file.
    """
    ex = head.execution
    return {
        "format": FORMAT,
        "name": head.name,
        "status": status,
        "created_utc": created_utc,
        "updated_utc": utc_now(),
        "identity": head.identity,
        "spec": head.spec,
        "base_case": head.base_case,
        "base_case_table": head.base_case_table,
        "seed": head.seed,
        "n": head.n,
        "n_runs": head.n_runs,
        "design": head.design,
        "chunk_size": head.chunk_size,
        "n_chunks": head.n_chunks,
        "history": head.history,
        "columns": head.columns,
        "units": head.units,
        "saltelli_problem": head.saltelli_problem,
        "second_order": head.second_order,
        "software": software,
        "execution": {
            "backend": ex["backend"],
            "jobs": ex["jobs"],
            "scheduler": ex["scheduler"],
            "ran": dict(ran_on),
            "run_budget": ex["run_budget"],
            "chunk_watchdog_s": ex["chunk_watchdog_s"],
        },
        "counts": {
            "runs_done": sum(r["rows"] for r in records),
            "runs_failed": sum(r["n_failed"] for r in records),
            "chunks_done": len(records),
        },
        "chunks": records,
        "numeric_stacks": dict(stacks or {}),
        "nominal": nominal,
    }


# --- reading ----------------------------------------------------------------------------------------
def read_manifest(out: Path) -> dict:
    return json.loads((Path(out) / MANIFEST).read_text())


def _parts(out: Path, kind: str) -> list[Path]:
    return sorted((Path(out) / kind).glob("part-*.parquet"))


def read_summary(out: Path, columns: list[str] | None = None) -> pd.DataFrame:
    """All summary rows of a campaign, sorted by run_id (complete chunks only)."""
    parts = _parts(out, SUMMARY_DIR)
    if not parts:
        raise FileNotFoundError(f"{out}: no summary parts")
    tab = pa.concat_tables([pq.read_table(p, columns=columns) for p in parts])
    return tab.to_pandas().sort_values("run_id", kind="stable").reset_index(drop=True)


def read_histories(out: Path, run_ids: Iterable[int] | None = None) -> pd.DataFrame:
    parts = _parts(out, HISTORY_DIR)
    if not parts:
        return history_schema().empty_table().to_pandas()
    filt = None
    if run_ids is not None:
        filt = [("run_id", "in", [int(i) for i in run_ids])]
    tab = pa.concat_tables([pq.read_table(p, filters=filt) for p in parts])
    return tab.to_pandas().sort_values(["run_id", "t"], kind="stable").reset_index(drop=True)


def units_of(path: Path) -> dict[str, str]:
    """Column -> SI unit from a part file's schema metadata."""
    md = pq.read_schema(path).metadata or {}
    return json.loads(md.get(b"units", b"{}"))


# --- provenance -------------------------------------------------------------------------------------
def git_revision() -> dict:
    """{'revision': sha or None, 'dirty': bool or None} of the checkout holding the mc package."""
    here = Path(__file__).resolve().parent
    try:
        rev = (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
            ).stdout.strip()
            or None
        )
        if rev is None:
            return {"revision": None, "dirty": None}
        st = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return {"revision": rev, "dirty": bool(st.stdout.strip()) if st.returncode == 0 else None}
    except (OSError, subprocess.SubprocessError):
        return {"revision": None, "dirty": None}


def software_versions() -> dict:
    v = {"mc": __version__, "python": sys.version.split()[0]}
    for dist in ("numpy", "numba", "scipy", "pandas", "pyarrow", "joblib", "dask", "distributed", "SALib"):
        try:
            v[dist] = _md.version(dist)
        except _md.PackageNotFoundError:
            v[dist] = None
    return v


def read_reflights(campaign_dir) -> tuple[pd.DataFrame | None, dict]:
    """(rows, meta) of a campaign's re-flights (:mod:`mc.campaign.reflight`), or (None, {}) when it has none."""
    out = Path(campaign_dir)
    p, m = out / REFLIGHTS_FILE, out / REFLIGHTS_META
    if not p.is_file() or not m.is_file():
        return None, {}
    return pd.read_parquet(p), json.loads(m.read_text())
