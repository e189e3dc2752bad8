"""Chunk parts and completion records: what counts as a stored chunk, and what a resume repairs.  Part of :mod:`mc.campaign.dataset_store`."""

from __future__ import annotations

import json
from pathlib import Path


from mc.paths import sha256_file

from .files import CHUNK_DIR
from .manifest import CHUNK_RECORDS_KEY, identity_digest

__all__ = [
    "part_name",
    "chunk_record_path",
    "load_chunk_records",
    "verify_chunk",
    "chunk_problem",
    "part_problem",
    "nominal_problem",
    "stored_chunks",
    "resume_command",
]


# --- chunks ---------------------------------------------------------------------------------------
def part_name(kind: str, index: int) -> str:
    """The relative path of a chunk's part.

    Parameters
    ----------
    kind : str
        :data:`SUMMARY_DIR` or :data:`HISTORY_DIR`.
    index : int
        The chunk's index.

    Returns
    -------
    str
        ``<kind>/part-NNNNN.parquet``.
    """
    return f"{kind}/part-{index:05d}.parquet"


def chunk_record_path(out: Path, index: int) -> Path:
    """Where a chunk's completion record lives.

    Parameters
    ----------
    out : Path
        The campaign folder.
    index : int
        The chunk's index.

    Returns
    -------
    Path
        ``<out>/chunks/chunk-NNNNN.json``.
    """
    return Path(out) / CHUNK_DIR / f"chunk-{index:05d}.json"


def load_chunk_records(out: Path) -> dict[int, dict]:
    """The completion records in ``<out>/chunks/`` (an unreadable one is skipped: its chunk is recomputed).

    Parameters
    ----------
    out : Path
        The campaign folder.

    Returns
    -------
    dict
        Chunk index -> its record.
    """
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
    """True when the chunk's record matches the expected run range and its parts' checksums.

    Parameters
    ----------
    out : Path
        The campaign folder.
    rec : dict
        The chunk's completion record.
    run_start, run_stop : int
        The run range the chunk must hold (``run_stop`` exclusive).
    want_history : bool
        Whether its history part must be there too.

    Returns
    -------
    bool
    """
    return chunk_problem(out, rec, run_start, run_stop, want_history) is None


def chunk_problem(out: Path, rec: dict, run_start: int, run_stop: int, want_history: bool) -> str | None:
    """Why a chunk's record cannot be trusted (its parts missing, truncated or corrupted), or None.

    Parameters
    ----------
    out : Path
        The campaign folder.
    rec : dict
        The chunk's completion record.
    run_start, run_stop : int
        The run range the chunk must hold (``run_stop`` exclusive).
    want_history : bool
        Whether its history part must be there too.

    Returns
    -------
    str or None
        The reason, in words.
    """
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
    the one check of chunk parts, ``nominal.parquet`` and ``program.parquet`` (resume, check, report).

    Parameters
    ----------
    out : Path
        The campaign folder.
    part : dict
        The file's record ``{file, bytes, sha256}`` (``file`` relative to ``out``).

    Returns
    -------
    str or None
        The reason (missing, truncated, corrupted, a malformed record).
    """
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

    A program recorded by name only (manifests before issue 29) must be a non-empty regular file.

    Parameters
    ----------
    out : Path
        The campaign folder.
    nominal : dict or None
        The manifest's ``nominal`` record.

    Returns
    -------
    str or None
        The reason.
    """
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

    The records are the completion records of ``chunks/`` (the manifest names that folder,
    :data:`CHUNK_RECORDS_KEY`).  An older manifest holds them itself as the list ``chunks``: then its
    list, with the records of ``chunks/`` that a killed writer left beyond it.  A problem is the first
    of: a record whose parts are missing, truncated or corrupted (:func:`chunk_problem`, as ``--resume``
    checks them); records that are not this campaign's (a completion record whose checksum differs from
    an older manifest's list; one whose ``campaign``, :func:`identity_digest`, is not the manifest's
    identity's, or whose run range is not the one the manifest's chunk size gives; fewer chunks or runs
    than the manifest counts); the nominal's side files (:func:`nominal_problem`).  A part that no
    record holds (a writer killed between the part and its record) is not a chunk: readers skip it, as
    ``--resume`` recomputes it.

    Parameters
    ----------
    out : Path
        The campaign folder.
    manifest : dict
        Its manifest.

    Returns
    -------
    tuple
        ``(records, problem)``: chunk index -> record, and the first problem found or None.
    """
    out = Path(out)
    if "chunks" not in manifest and manifest.get(CHUNK_RECORDS_KEY) == CHUNK_DIR:
        return _logged_chunks(out, manifest)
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


def _logged_chunks(out: Path, manifest: dict) -> tuple[dict[int, dict], str | None]:
    """:func:`stored_chunks` of a manifest that points at ``chunks/`` (no list of its own)."""
    recs = load_chunk_records(out)
    size = manifest.get("chunk_size")
    digest = identity_digest(manifest.get("identity") or {})
    for k in sorted(recs):
        rec = recs[k]
        if rec.get("campaign", digest) != digest or (isinstance(size, int) and rec.get("run_start") != k * size):
            return (
                recs,
                f"manifest.json: chunk {k} differs from {CHUNK_DIR}/chunk-{k:05d}.json (another campaign's manifest?)",
            )
        problem = chunk_problem(out, rec, rec.get("run_start"), rec.get("run_stop"), rec.get("history") is not None)
        if problem:
            return recs, f"chunk {k}: {problem}"
    counts = manifest.get("counts") or {}
    have = {"chunks_done": len(recs), "runs_done": sum(int(r.get("rows", 0)) for r in recs.values())}
    for key, n in have.items():
        if isinstance(counts.get(key), int) and n < counts[key]:
            return recs, f"manifest.json: counts {key} {counts[key]} but {CHUNK_DIR}/ holds {n} (records lost?)"
    return recs, nominal_problem(out, manifest.get("nominal"))


def resume_command(out: Path, manifest: dict) -> str:
    """The ``mc run ... --resume`` that re-runs the damaged chunks of the campaign ``out`` (from its manifest).

    Parameters
    ----------
    out : Path
        The campaign folder.
    manifest : dict
        Its manifest (spec origin and identity).

    Returns
    -------
    str
        The command line.
    """
    ident = manifest.get("identity") or {}
    spec = (manifest.get("spec") or {}).get("origin", "SPEC")
    cmd = f"mc run {spec} -n {ident.get('n', manifest.get('n'))} --seed {ident.get('seed', manifest.get('seed'))}"
    if ident.get("design", "random") != "random":
        cmd += f" --design {ident['design']}"
    return cmd + f" --chunk-size {ident.get('chunk_size')} --history {ident.get('history')} --out {out} --resume"
