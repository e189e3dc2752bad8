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

The package's modules: ``files`` (names, schemas, atomic writes), ``lock`` (the writer's lock), ``chunks``
(parts, completion records, what a resume keeps), ``manifest``, ``reading``, ``provenance``.  Everything
is re-exported here: ``from mc.campaign import dataset_store as ds`` is the one import (the analysis
layer's only door into the campaign layer, tests/test_layers.py).
"""

from mc.paths import sha256_file, write_json_atomic

from .files import (
    FORMAT,
    PARQUET_ZSTD_LEVEL,
    MANIFEST,
    SWEEP_MANIFEST,
    REFLIGHTS_FILE,
    REFLIGHTS_META,
    FIDELITY_FILE,
    FIDELITY_META,
    FIDELITY_VARIANT,
    FIDELITY_VARIANTS,
    SUMMARY_DIR,
    HISTORY_DIR,
    CHUNK_DIR,
    NOMINAL,
    PROGRAM,
    LOCK,
    NOMINAL_RUN_ID,
    utc_now,
    summary_schema,
    history_schema,
    summary_table,
    history_table,
    write_parquet_atomic,
)
from .lock import CampaignLocked, campaign_lock, release_and_remove_lock, clean_temporaries
from .chunks import (
    part_name,
    chunk_record_path,
    load_chunk_records,
    verify_chunk,
    chunk_problem,
    part_problem,
    nominal_problem,
    stored_chunks,
    resume_command,
)
from .manifest import CHUNK_RECORDS_KEY, ManifestHead, build_manifest, identity_digest
from .reading import read_manifest, read_summary, read_histories, units_of, read_reflights, read_fidelity
from .provenance import git_revision, software_versions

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
    "FIDELITY_FILE",
    "FIDELITY_META",
    "FIDELITY_VARIANT",
    "FIDELITY_VARIANTS",
    "read_fidelity",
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
    "CHUNK_RECORDS_KEY",
    "identity_digest",
    "PARQUET_ZSTD_LEVEL",
    "LOCK",
    "CampaignLocked",
    "campaign_lock",
    "release_and_remove_lock",
    "clean_temporaries",
    "chunk_problem",
    "units_of",
]
