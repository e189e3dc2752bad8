"""Writing a campaign's dataset under its folder's lock: the manifest, the chunks, the nominal flight.

:func:`_open_for_writing` re-reads the manifest under the lock, makes the folders and keeps the chunks a
previous writer completed (verified by checksum); :class:`_Writing` holds what is done and writes the
manifest (:func:`mc.campaign.dataset_store.build_manifest` from :func:`_manifest_head`);
:func:`_write_chunk` stores a computed chunk, its parts first and its completion record last;
:func:`_fly_nominal` stores the undispersed base case beside the runs.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from mc.jsonio import jsonable
from mc.model.case import Case
from mc.paths import make_dirs, remove_created

from . import dataset_store as ds
from . import given_rows
from .execute import CampaignError, ChunkResult, SimulatorRunner, run_one
from .numeric_stack import numeric_stack, stack_differences
from .plan import _BUDGET_FIELDS, CampaignPlan, _read_manifest_or_fail
from .sampling import saltelli_problem
from .spec import Spec, case_to_dict
from .types import NONDETERMINISTIC_COLUMNS, SUMMARY_KEYS

log = logging.getLogger(__name__)


def _rows_of(samples: pd.DataFrame, a: int, b: int) -> list[dict]:
    return samples.iloc[a:b].to_dict("records")


@dataclass
class _Writing:
    """A campaign being written, under its folder's lock: what is done, and what the manifest says."""

    plan: CampaignPlan
    head: ds.ManifestHead
    created: list[Path]  # folders this command made (removed if it fails before its first chunk)
    manifest_old: dict | None  # as read under the lock
    done: dict[int, dict]  # chunk index -> completion record
    skipped: int  # chunks already complete (verified by checksum) and kept
    created_utc: str
    prov: dict  # git revision of this code
    versions: dict  # software versions
    ran_on: dict = dataclasses.field(default_factory=dict)  # filled by iter_chunk_results
    nominal: dict | None = None
    ran: int = 0
    interrupted: bool = False
    stopped: bool = False
    looked: int = -1  # the last chunk boundary the sequential rule looked at (chunk index)
    t_manifest: float = 0.0
    stacks: dict = dataclasses.field(default_factory=dict)  # numeric stack id -> numeric_stack() (A.2)
    counts: dict = dataclasses.field(default_factory=lambda: dict(runs_done=0, runs_failed=0, chunks_done=0))

    def add_chunk(self, index: int, rec: dict) -> None:
        """A chunk done (its record is in ``chunks/``): counted, so that the manifest stays O(1) to write."""
        old = self.done.get(index)
        if old is not None:  # re-run in place of an earlier record
            self.counts["runs_done"] -= old["rows"]
            self.counts["runs_failed"] -= old["n_failed"]
            self.counts["chunks_done"] -= 1
        self.done[index] = rec
        self.counts["runs_done"] += rec["rows"]
        self.counts["runs_failed"] += rec["n_failed"]
        self.counts["chunks_done"] += 1

    def write_manifest(self, status: str) -> None:
        software = {**self.versions, "git_revision": self.prov["revision"], "git_dirty": self.prov["dirty"]}
        man = ds.build_manifest(
            self.head,
            status,
            created_utc=self.created_utc,
            software=software,
            ran_on=self.ran_on,
            counts=self.counts,
            nominal=self.nominal,
            stacks=self.stacks,
        )
        ds.write_json_atomic(man, self.plan.manifest_path)

    def note_stack(self, stack: dict | None, where: str) -> None:
        """Record the numeric stack a chunk was computed on; warn once per new stack when the campaign's
        chunks then come from more than one (a resume elsewhere, a cluster of differing hosts): their
        results agree to CROSS_STACK_TOLERANCE, not bit for bit (issue 29 A.2)."""
        if not stack or stack.get("id") in self.stacks:
            return
        if self.stacks:
            first = next(iter(self.stacks.values()))
            log.warning(
                "%s: %s is on another numeric stack than the campaign's first chunks (%s); results "
                "are bit-identical only on one stack, across stacks they agree to the tolerance of "
                "mc.campaign.numeric_stack.CROSS_STACK_TOLERANCE (README, Reproducibility)",
                self.plan.out,
                where,
                "; ".join(stack_differences(first, stack)),
            )
        self.stacks[stack["id"]] = stack


def _open_for_writing(plan: CampaignPlan, created: list[Path]) -> _Writing:
    """Under the lock: re-read the manifest, make the folders, keep the verified chunks of a resume."""
    out = plan.out
    manifest_old = plan.manifest_old
    if manifest_old is None and plan.manifest_path.exists():
        raise CampaignError(f"{out}: another writer started a campaign here meanwhile; choose another --out")
    if manifest_old is not None:  # read again under the lock: the last writer may have changed it
        manifest_old = _read_manifest_or_fail(out)
    for d in (ds.SUMMARY_DIR, ds.CHUNK_DIR) + ((ds.HISTORY_DIR,) if plan.policy.any else ()):
        created += make_dirs(out / d)
    ds.clean_temporaries(out)
    if plan.rows_sha is not None:
        given_rows.write_inputs(out, plan.samples, plan.rows_sha)
    prov = ds.git_revision()
    versions = ds.software_versions()
    if manifest_old is not None:
        old_sw = manifest_old.get("software", {})
        if (old_sw.get("git_revision"), old_sw.get("mc")) != (prov["revision"], versions["mc"]):
            log.warning(
                "resuming %s with code revision %s (mc %s); the campaign started with %s (mc %s); "
                "each chunk records its own revision",
                out,
                prov["revision"],
                versions["mc"],
                old_sw.get("git_revision"),
                old_sw.get("mc"),
            )
    done = _verified_chunks(plan)
    w = _Writing(
        plan=plan,
        head=_manifest_head(plan),
        created=created,
        manifest_old=manifest_old,
        done={},
        skipped=len(done),
        created_utc=(manifest_old or {}).get("created_utc") or ds.utc_now(),
        prov=prov,
        versions=versions,
    )
    for k in sorted(done):
        w.add_chunk(k, done[k])
    old_stacks = (manifest_old or {}).get("numeric_stacks") or {}
    for k in sorted(done):  # the kept chunks' stacks, then this process's: a resume on another stack warns
        w.note_stack(old_stacks.get(done[k].get("stack")), f"chunk {k}")
    if done:
        w.note_stack(numeric_stack(), "this resume's process")
    return w


def _verified_chunks(plan: CampaignPlan) -> dict[int, dict]:
    """Records of the chunks whose parts match their checksums; the others' records are deleted."""
    records = ds.load_chunk_records(plan.out)
    done: dict[int, dict] = {}
    for k, a, b in plan.chunks:
        rec = records.get(k)
        if rec is not None:
            problem = ds.chunk_problem(plan.out, rec, a, b, plan.policy.any)
            if problem is None:
                done[k] = rec
            else:
                log.warning("chunk %d: %s; re-running the chunk", k, problem)
                ds.chunk_record_path(plan.out, k).unlink(missing_ok=True)
    return done


def _manifest_head(plan: CampaignPlan) -> ds.ManifestHead:
    """What the manifest says of the campaign itself (fixed while it runs)."""
    spec, salt = plan.spec, plan.design == "saltelli"
    return ds.ManifestHead(
        name=plan.out.name,
        identity=plan.identity,
        spec={
            "origin": spec.origin,
            "name": spec.name,
            "base": spec.base_name,
            "text": spec.text,
            "parsed": jsonable(spec.to_dict()),
        },
        base_case=jsonable(case_to_dict(spec.base)),
        base_case_table=_base_case_table(spec.base),
        seed=plan.seed,
        n=plan.n,
        n_runs=plan.n_runs,
        design=plan.design,
        chunk_size=plan.chunk_size,
        n_chunks=len(plan.chunks),
        history=plan.policy.canonical(),
        columns={
            "inputs": spec.input_columns(),
            "outputs": list(SUMMARY_KEYS),
            "unit_columns": [c for c, _ in spec.unit_columns()],
            "nondeterministic": list(NONDETERMINISTIC_COLUMNS),
        },
        units=_units(spec),
        saltelli_problem=saltelli_problem(spec) if salt else None,
        second_order=spec.second_order if salt else None,
        execution={
            "backend": plan.backend,
            "jobs": plan.jobs,
            "scheduler": plan.scheduler,
            "run_budget": {k: getattr(spec.base, k) for k in _BUDGET_FIELDS},
            "chunk_watchdog_s": plan.chunk_watchdog_s,
        },
    )


PAPER_CASE = "paper_table"
"""The built-in case that holds the paper's Tables 1-2 as read in docs/MODEL.md."""


def _base_case_table(base: Case) -> list[dict]:
    """Rows (name, value, unit, source, paper) of the base case for the report: ``paper`` is the value of
    Tables 1-2 (case paper_table) for the parameters those tables give, else None."""
    import dataclasses

    from mc.model.case import load_case

    paper = case_to_dict(load_case(PAPER_CASE))
    mine = case_to_dict(base)
    rows = []
    for f in dataclasses.fields(type(base)):
        src = str(f.metadata.get("source", ""))
        in_paper = "Table 1" in src or "Table 2" in src
        rows.append(
            {
                "name": f.name,
                "value": mine.get(f.name),
                "unit": f.metadata.get("unit", ""),
                "source": src,
                "paper": paper.get(f.name) if in_paper else None,
                "in_paper": in_paper,
            }
        )
    return jsonable(rows)


def _units(spec: Spec) -> dict:
    from .types import HISTORY_UNITS, OUTPUT_UNITS

    return {"summary": {**spec.input_units(), **OUTPUT_UNITS}, "histories": HISTORY_UNITS}


def _write_chunk(plan: CampaignPlan, w: _Writing, res: ChunkResult, schema, hschema) -> dict:
    """Write a computed chunk's parts and then its completion record (the truth of --resume)."""
    out = plan.out
    _k, a, b = plan.chunks[res.index]
    ids = [r["run_id"] for r in res.records]
    if sorted(ids) != list(range(a, b)):  # pragma: no cover - a worker bug, never a run's
        raise RuntimeError(f"chunk {res.index}: got run ids {ids[:5]}..., expected {a}..{b - 1}")
    inputs = {r["run_id"]: r for r in _rows_of(plan.samples, a, b)}
    rows = [{**inputs[r["run_id"]], **r, "seed": plan.seed} for r in res.records]
    hist_part = None
    if plan.policy.any:
        hist_part = ds.write_parquet_atomic(
            ds.history_table(res.history, hschema), out / ds.part_name(ds.HISTORY_DIR, res.index)
        )
    sum_part = ds.write_parquet_atomic(ds.summary_table(rows, schema), out / ds.part_name(ds.SUMMARY_DIR, res.index))
    rec = {
        "index": res.index,
        "run_start": a,
        "run_stop": b,
        "rows": b - a,
        "n_failed": res.n_failed,
        "summary": sum_part,
        "history": hist_part,
        "wall_s": round(res.wall_s, 6),
        "host": res.host,
        "stack": (res.stack or {}).get("id"),
        "finished_utc": ds.utc_now(),
        "git_revision": w.prov["revision"],
        "mc": w.versions["mc"],
        "campaign": ds.identity_digest(w.head.identity),
    }
    ds.write_json_atomic(rec, ds.chunk_record_path(out, res.index))
    w.note_stack(res.stack, f"chunk {res.index} (on {res.host})")
    return rec


def _fly_nominal(out: Path, spec: Spec, runner, hschema) -> dict:
    """Fly the undispersed base case with the campaign's runner (after the last chunk, so that a resumed
    campaign writes its chunks exactly as an uninterrupted one) and store it in the dataset (history as
    ``nominal.parquet``, run_id -1; the real simulator's program as ``program.parquet``), so that the
    analysis overlays the nominal without running the simulator.  Returns the manifest's record."""
    if isinstance(runner, SimulatorRunner) and not runner.history:  # stored whatever the runs' policy
        runner = dataclasses.replace(runner, history=True)
    rec, hist, _ = run_one(runner, spec.base, ds.NOMINAL_RUN_ID, want_history=True)
    info = {
        "status": rec["status"],
        "fail_reason": rec["fail_reason"],
        "history": None,
        "program": None,
        "summary": jsonable({k: rec.get(k) for k in SUMMARY_KEYS}),
    }  # the report's nominal markers
    if hist is not None:
        n = hist["t"].size
        cols = {"run_id": np.full(n, ds.NOMINAL_RUN_ID, dtype=np.int32), **hist}  # cast by the schema
        info["history"] = {
            **ds.write_parquet_atomic(ds.history_table(cols, hschema), out / ds.NOMINAL),
            "file": ds.NOMINAL,
        }  # relative to the campaign folder
    if isinstance(runner, SimulatorRunner):
        runner.program().write_parquet(out / ds.PROGRAM)
        f = out / ds.PROGRAM
        info["program"] = {"file": ds.PROGRAM, "sha256": ds.sha256_file(f), "bytes": f.stat().st_size}
    summary_of = getattr(runner, "program_summary", None)
    if callable(summary_of):  # what requirements' nominal.X name (mc.analysis.requirements)
        info["program_summary"] = jsonable(summary_of(spec.base))
    return info


def _remove_fresh(out: Path, created: list[Path]) -> None:
    """Undo a campaign that failed before its first chunk: its manifest, its temporaries, its lock file
    and the folders it created (each only when empty); nothing else is touched."""
    (out / ds.MANIFEST).unlink(missing_ok=True)
    ds.clean_temporaries(out)
    ds.release_and_remove_lock(out)
    remove_created(created)
