"""The campaign manifest (``manifest.json``): its head and the whole record.  Part of :mod:`mc.campaign.dataset_store`."""

from __future__ import annotations

from dataclasses import dataclass


from .files import CHUNK_DIR, FORMAT, utc_now

__all__ = ["ManifestHead", "build_manifest", "CHUNK_RECORDS_KEY", "identity_digest"]

CHUNK_RECORDS_KEY = "chunk_records"
"""The manifest's pointer to its chunks' completion records: the folder ``chunks/`` (one file per chunk,
written once, atomically, when the chunk's parts are stored: an append-only log).  Manifests written before
it held the records themselves as the list ``chunks``, which grew with every chunk and was rewritten whole
every few seconds; readers take either (:func:`mc.campaign.dataset_store.stored_chunks`)."""


def identity_digest(identity: dict) -> str:
    """The first 16 hex digits of the sha256 of a campaign's identity (canonical JSON): each chunk record
    carries it (``campaign``), so that a reader sees a manifest of another campaign copied over this one.

    Parameters
    ----------
    identity : dict
        The manifest's ``identity``.

    Returns
    -------
    str
        16 hex digits.
    """
    import hashlib
    import json

    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:16]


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
    counts: dict,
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
    counts : dict
        runs_done, runs_failed and chunks_done: the sums over the chunks done (their records are the
        files of ``chunks/``, :data:`CHUNK_RECORDS_KEY`; the manifest's size does not grow with them).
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
        "counts": {k: int(counts[k]) for k in ("runs_done", "runs_failed", "chunks_done")},
        CHUNK_RECORDS_KEY: CHUNK_DIR,
        "numeric_stacks": dict(stacks or {}),
        "nominal": nominal,
    }
