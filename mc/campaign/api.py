"""Python API: :func:`run_campaign` and :func:`rerun`."""
from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mc.errors import SchedulerLost
from mc.model.case import Case, CaseError, case_from_dict
from mc.paths import check_output_dir, make_dirs, remove_created

from . import dataset_store as ds
from .execute import (CampaignError, ChunkResult, ChunkTask, HistoryPolicy, Progress, SimulatorRunner,
                      iter_chunk_results, normalise_backend, parse_history, run_one)
from .sampling import case_for_run, resolve_design, resolve_seed, sample, saltelli_problem
from .spec import Spec, case_to_dict, load_spec, parse_spec
from .types import NONDETERMINISTIC_COLUMNS, SUMMARY_KEYS

__all__ = ["run_campaign", "CampaignResult", "rerun", "default_chunk_size", "compare_rerun", "load_campaign_spec"]

log = logging.getLogger(__name__)

_MANIFEST_EVERY_S = 5.0


_BUDGET_FIELDS = ("max_rhs_evals", "max_events")
_BUDGET_KEYS = {"rhs": "max_rhs_evals", "events": "max_events", "max_rhs_evals": "max_rhs_evals",
                "max_events": "max_events"}


def parse_run_budget(budget) -> dict:
    """``--run-budget``: ``N`` (right-hand-side evaluations per run) or ``rhs=N,events=M``; a dict with
    case field names passes through.  Returns case fields -> int ({} for None)."""
    if budget is None or budget == "":
        return {}
    items = []
    if isinstance(budget, dict):
        items = list(budget.items())
    elif isinstance(budget, (int, float)) and not isinstance(budget, bool):
        items = [("rhs", budget)]
    elif isinstance(budget, str):
        for part in budget.split(","):
            k, sep, v = part.partition("=")
            items.append(("rhs", k) if not sep else (k.strip(), v))
    else:
        raise CampaignError(f"--run-budget: expected N or rhs=N,events=M, got {budget!r}")
    out = {}
    for k, v in items:
        field = _BUDGET_KEYS.get(str(k).strip())
        try:
            x = float(v)
            ok = math.isfinite(x) and x.is_integer() and x >= 1
        except (TypeError, ValueError):
            ok = False
        if field is None or not ok:
            raise CampaignError(f"--run-budget: {budget!r}: expected N or rhs=N,events=M with counts >= 1 "
                                f"(right-hand-side evaluations, located events per run)")
        out[field] = int(x)
    return out


@dataclass
class CampaignResult:
    """Outcome of :func:`mc.campaign.run_campaign`."""
    out_dir: Path
    n_runs: int
    n_done: int            # runs present in the dataset (complete chunks)
    n_failed: int          # of those, status != 0
    chunks_total: int
    chunks_run: int        # computed by this call
    chunks_skipped: int    # already complete (verified by checksum) and kept
    wall_s: float
    interrupted: bool = False
    stopped: bool = False   # stopped early by the sequential rule (run_campaign(stop=...))

    @property
    def complete(self) -> bool:
        return self.n_done == self.n_runs

    def summary(self):
        return ds.read_summary(self.out_dir)

    def histories(self, run_ids=None):
        return ds.read_histories(self.out_dir, run_ids)


def default_chunk_size(n_runs: int) -> int:
    """Up to 50 runs a chunk, aiming at >= ~32 chunks so that work spreads over the workers (>= 5 runs)."""
    return max(1, min(50, max(5, math.ceil(n_runs / 32))))


def _chunks(n_runs: int, size: int) -> list[tuple[int, int, int]]:
    return [(k, a, min(a + size, n_runs)) for k, a in enumerate(range(0, n_runs, size))]


def _identity(spec: Spec, seed: int, n: int, design: str, n_runs: int, chunk_size: int,
              policy: HistoryPolicy) -> dict:
    return {"format": ds.FORMAT, "spec_identity": spec.identity(), "seed": seed, "n": n, "design": design,
            "n_runs": n_runs, "chunk_size": chunk_size, "history": policy.canonical()}


MAX_SPEC_BYTES = 1 << 20
"""The largest dispersion spec accepted (1 MiB): its text is copied into the manifest, which is rewritten
during the campaign, and into the report; the specs of this project are a few kB."""


def check_spec_size(spec_path) -> None:
    """Refuse a spec file larger than :data:`MAX_SPEC_BYTES` before it is read (one line, exit 2)."""
    if isinstance(spec_path, Spec):
        return
    try:
        size = os.stat(spec_path).st_size
    except OSError:
        return      # missing or unreadable: the loader says so in its own words
    if size > MAX_SPEC_BYTES:
        raise CampaignError(f"{spec_path}: spec is {size / 2**20:.1f} MiB, the limit is {MAX_SPEC_BYTES // 2**20} MiB "
                            f"(a spec is a short TOML file; its text is copied into the manifest and the report)")


def _budget_text(d: dict) -> str:
    return f"rhs={d.get('max_rhs_evals')},events={d.get('max_events')}"


def _check_identity(out: Path, old: dict, new: dict, spec: Spec, manifest: dict) -> None:
    hint = "use the same options, or another --out"
    oid = manifest.get("identity", {})
    old_budget = {k: (manifest.get("base_case") or {}).get(k) for k in _BUDGET_FIELDS}
    new_budget = {k: getattr(spec.base, k) for k in _BUDGET_FIELDS}
    if old_budget != new_budget and all(v is not None for v in old_budget.values()):
        raise CampaignError(f"{out}: --run-budget: the campaign was made with --run-budget {_budget_text(old_budget)}, "
                            f"not {_budget_text(new_budget)}; a budget decides which runs fail, so chunks of two "
                            f"budgets cannot be mixed; resume with --run-budget {_budget_text(old_budget)}, "
                            f"or choose another --out")
    for key, opt in (("seed", "--seed"), ("n", "-n"), ("design", "--design"), ("chunk_size", "--chunk-size"),
                     ("history", "--history"), ("format", "format")):
        if oid.get(key) != new[key]:
            raise CampaignError(f"{out}: {key}: the campaign was made with {opt} {oid.get(key)!r}, "
                                f"not {new[key]!r}; {hint}")
    if oid.get("spec_identity") != new["spec_identity"]:
        what = "the spec"
        old_p = manifest.get("spec", {}).get("parsed", {}).get("params", {})
        new_p = spec.to_dict()["params"]
        diff = sorted(set(old_p) ^ set(new_p)) or [k for k in new_p if _jsonish(old_p.get(k)) != _jsonish(new_p[k])]
        if diff:
            what = f"params.{diff[0]}"
        elif manifest.get("base_case") != _jsonish(case_to_dict(spec.base)):
            what = "the base case"
        raise CampaignError(f"{out}: spec: differs from the campaign's spec ({what} changed); "
                            f"refusing to mix; {hint}")


def _jsonish(obj):
    import json
    return json.loads(json.dumps(obj, default=ds._json_default))


def _rows_of(samples: pd.DataFrame, a: int, b: int) -> list[dict]:
    return samples.iloc[a:b].to_dict("records")


def run_campaign(spec_path, n: int, out_dir, seed: int | None = None, design: str | None = None, jobs: int = 1,
                 backend: str = "loky", scheduler: str | None = None, resume: bool = False,
                 chunk_size: int | None = None, history="all", runner=None, progress=None,
                 run_budget=None, base: str | Case | None = None,
                 chunk_watchdog_s: float | None = None, stop=None, on_start=None) -> CampaignResult:
    """Run (or resume) a Monte Carlo campaign and write the dataset ``out_dir``.

    spec_path: a dispersion spec file (or a parsed :class:`Spec`); base overrides its ``base``.
    n: number of runs (for design ``saltelli``: base samples, runs = n*(2G+2) or n*(G+2)).
    seed: campaign seed (default: the spec's ``seed``, else 0).  design: random | lhs | sobol | saltelli
    (default: the spec's, else random).  jobs, backend (loky | threads | dask), scheduler (dask address):
    where the chunks run.  resume: continue an existing identical campaign (False: refuse to touch one).
    chunk_size: runs per chunk (default: the campaign's, else :func:`default_chunk_size`).
    history: all | none | failed | first:K | ids:i,j (joined with '+') or a list of run ids.
    runner: callable(Case) -> RunOutput (default :class:`SimulatorRunner`: mc.model.simulate against the
    nominal program of the undispersed base case).  progress: None (tqdm on a
    TTY, log lines otherwise), 'tqdm', 'log', 'none'.  run_budget: deterministic per-run budgets inside
    the integrator, ``"N"`` (right-hand-side evaluations) or ``"rhs=N,events=M"`` (or a dict with
    ``max_rhs_evals`` / ``max_events``): they become fields of the base case, so they are part of the
    campaign's identity and ``mc rerun`` reproduces them.  chunk_watchdog_s: wall-clock watchdog of a
    chunk (the last resort, off by default): once expired, the chunk's remaining runs are recorded as
    not run (status 102 watchdog).
    stop: sequential stopping (``mc run --until-decided``): ``stop(out_dir, n_prefix) -> bool`` is called
    after each chunk with the number of runs in the longest completed prefix of chunks (runs 0..n_prefix-1;
    looks in run order, never in order of completion, so slow failing runs cannot be left out); True stops
    the campaign there (manifest status "stopped", ``CampaignResult.stopped``).
    on_start: called once, after every check and before the first chunk is dispatched (the CLI's note that
    numba compiles on first use).

    Ctrl-C stops cleanly: finished chunks are kept and ``interrupted`` is set in the result.
    Validation errors (:class:`mc.errors.InputError`) are raised before anything is written.
    """
    t_start = time.monotonic()
    check_spec_size(spec_path)
    spec = spec_path if isinstance(spec_path, Spec) else load_spec(spec_path, base=base)
    budget = parse_run_budget(run_budget)
    if budget:
        spec = dataclasses.replace(spec, base=spec.base.replace(**budget))
    design = resolve_design(spec, design)
    seed = resolve_seed(spec, seed)
    policy = parse_history(history)
    backend = normalise_backend(backend, scheduler)
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or (jobs < 1 and jobs != -1):
        raise CampaignError(f"--jobs: expected a positive integer (or -1: all cores), got {jobs!r}")
    jobs = (os.cpu_count() or 1) if jobs == -1 else int(jobs)
    if chunk_watchdog_s is not None and (isinstance(chunk_watchdog_s, bool) or not isinstance(
            chunk_watchdog_s, (int, float)) or not chunk_watchdog_s > 0 or not math.isfinite(chunk_watchdog_s)):
        raise CampaignError(f"--chunk-watchdog: expected seconds > 0, got {chunk_watchdog_s!r}")
    out = check_output_dir(out_dir)      # before the sampling and any run
    samples = sample(spec, seed, n, design)
    _check_sizes(spec, samples)          # before any allocation in a worker (exit 2, nothing written)
    n_runs = len(samples)
    if runner is None:
        runner = SimulatorRunner(spec.base, history=policy.any)

    manifest_path = out / ds.MANIFEST
    manifest_old = None
    if manifest_path.exists():
        try:
            manifest_old = ds.read_manifest(out)
        except (OSError, ValueError) as exc:
            raise CampaignError(f"{manifest_path}: unreadable manifest: {exc}") from None
        if not resume:
            raise CampaignError(f"{out}: already holds a campaign; pass --resume to continue it, "
                                f"or choose another --out")
    elif out.exists() and (not out.is_dir() or any(p.name != ds.LOCK for p in out.iterdir())):
        raise CampaignError(f"{out}: exists and is not a campaign (no {ds.MANIFEST}); choose another --out")
    if chunk_size is None:
        chunk_size = (manifest_old or {}).get("identity", {}).get("chunk_size") or default_chunk_size(n_runs)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise CampaignError(f"--chunk-size: expected a positive integer, got {chunk_size!r}")
    chunk_size = int(chunk_size)
    identity = _identity(spec, seed, n, design, n_runs, chunk_size, policy)
    if manifest_old is not None:
        _check_identity(out, manifest_old, identity, spec, manifest_old)

    # ---- from here on we write ------------------------------------------------------------------
    chunks = _chunks(n_runs, chunk_size)
    created = make_dirs(out)             # the folders this command made: removed again if it fails first
    try:
        lock = ds.campaign_lock(out)
        lock.__enter__()
    except BaseException:
        remove_created(created)
        raise
    try:
        return _locked_campaign(**{k: v for k, v in locals().items() if k in _LOCKED_ARGS})
    finally:
        lock.__exit__(None, None, None)


_LOCKED_ARGS = ("t_start", "spec", "design", "seed", "policy", "backend", "jobs", "scheduler", "chunk_watchdog_s",
                "out", "samples", "n", "n_runs", "runner", "manifest_path", "manifest_old", "chunk_size", "identity",
                "chunks", "created", "progress", "stop", "on_start")


def _locked_campaign(*, t_start, spec, design, seed, policy, backend, jobs, scheduler, chunk_watchdog_s, out, samples,
                     n, n_runs, runner, manifest_path, manifest_old, chunk_size, identity, chunks, created, progress,
                     stop, on_start) -> CampaignResult:
    """The writing half of :func:`run_campaign`, under the campaign folder's lock."""
    if manifest_old is None and manifest_path.exists():
        raise CampaignError(f"{out}: another writer started a campaign here meanwhile; choose another --out")
    if manifest_old is not None:     # read again under the lock: the last writer may have changed it
        try:
            manifest_old = ds.read_manifest(out)
        except (OSError, ValueError) as exc:
            raise CampaignError(f"{manifest_path}: unreadable manifest: {exc}") from None
    for d in (ds.SUMMARY_DIR, ds.CHUNK_DIR) + ((ds.HISTORY_DIR,) if policy.any else ()):
        created += make_dirs(out / d)
    ds.clean_temporaries(out)
    prov = ds.git_revision()
    versions = ds.software_versions()
    if manifest_old is not None:
        old_sw = manifest_old.get("software", {})
        if (old_sw.get("git_revision"), old_sw.get("mc")) != (prov["revision"], versions["mc"]):
            log.warning("resuming %s with code revision %s (mc %s); the campaign started with %s (mc %s); "
                        "each chunk records its own revision", out, prov["revision"], versions["mc"],
                        old_sw.get("git_revision"), old_sw.get("mc"))
    records = ds.load_chunk_records(out)
    done: dict[int, dict] = {}
    for k, a, b in chunks:
        rec = records.get(k)
        if rec is not None:
            problem = ds.chunk_problem(out, rec, a, b, policy.any)
            if problem is None:
                done[k] = rec
            else:
                log.warning("chunk %d: %s; re-running the chunk", k, problem)
                ds.chunk_record_path(out, k).unlink(missing_ok=True)
    skipped = len(done)

    created_utc = (manifest_old or {}).get("created_utc") or ds.utc_now()
    ran_on: dict = {}     # where the chunks really run (filled by iter_chunk_results)

    nominal = None

    def manifest(status: str) -> dict:
        recs = [done[k] for k in sorted(done)]
        return {
            "format": ds.FORMAT, "name": out.name, "status": status, "created_utc": created_utc,
            "updated_utc": ds.utc_now(), "identity": identity,
            "spec": {"origin": spec.origin, "name": spec.name, "base": spec.base_name, "text": spec.text,
                     "parsed": _jsonish(spec.to_dict())},
            "base_case": _jsonish(case_to_dict(spec.base)),
            "base_case_table": _base_case_table(spec.base),
            "seed": seed, "n": n, "n_runs": n_runs, "design": design, "chunk_size": chunk_size,
            "n_chunks": len(chunks), "history": policy.canonical(),
            "columns": {"inputs": spec.input_columns(), "outputs": list(SUMMARY_KEYS),
                        "unit_columns": [c for c, _ in spec.unit_columns()],
                        "nondeterministic": list(NONDETERMINISTIC_COLUMNS)},
            "units": _units(spec),
            "saltelli_problem": saltelli_problem(spec) if design == "saltelli" else None,
            "second_order": spec.second_order if design == "saltelli" else None,
            "software": {**versions, "git_revision": prov["revision"], "git_dirty": prov["dirty"]},
            "execution": {"backend": backend, "jobs": jobs, "scheduler": scheduler, "ran": dict(ran_on),
                          "run_budget": {k: getattr(spec.base, k) for k in _BUDGET_FIELDS},
                          "chunk_watchdog_s": chunk_watchdog_s},
            "counts": {"runs_done": sum(r["rows"] for r in recs), "runs_failed": sum(r["n_failed"] for r in recs),
                       "chunks_done": len(recs)},
            "chunks": recs,
            "nominal": nominal,
        }

    ds.write_json_atomic(manifest("running"), manifest_path)
    schema = ds.summary_schema(spec.input_columns(), spec.input_units())
    hschema = ds.history_schema()

    def tasks():
        for k, a, b in chunks:
            if k in done:
                continue
            cases = []
            for row in _rows_of(samples, a, b):
                try:
                    cases.append(case_for_run(spec, row))
                except CaseError as exc:
                    cases.append(str(exc))
            yield ChunkTask(index=k, run_ids=list(range(a, b)), cases=cases, runner=runner, history=policy,
                            watchdog_s=chunk_watchdog_s)

    prog = Progress(n_runs, initial=sum(r["rows"] for r in done.values()),
                    failed=sum(r["n_failed"] for r in done.values()), mode=progress)
    interrupted = False
    stopped = False
    ran = 0
    t_manifest = time.monotonic()
    nominal = (manifest_old or {}).get("nominal")
    results = None
    if on_start is not None and len(done) < len(chunks):
        on_start()
    try:
        results = iter_chunk_results(tasks(), jobs=jobs, backend=backend, scheduler=scheduler, info=ran_on)
        if stop is not None and _prefix_runs(done, chunks) and stop(out, _prefix_runs(done, chunks)):
            stopped = True
        for res in (() if stopped else results):
            k, a, b = chunks[res.index]
            done[k] = _write_chunk(out, res, a, b, samples, seed, schema, hschema, policy, prov, versions)
            ran += 1
            prog.update(len(res.records), res.n_failed)
            if time.monotonic() - t_manifest > _MANIFEST_EVERY_S:
                ds.write_json_atomic(manifest("running"), manifest_path)
                t_manifest = time.monotonic()
            if stop is not None and len(done) < len(chunks):
                m = _prefix_runs(done, chunks)
                if m and stop(out, m):
                    stopped = True
                    break
        _close_quietly(results)
        if (len(done) == len(chunks) or stopped) and (nominal is None or not (out / ds.NOMINAL).is_file()):
            nominal = _fly_nominal(out, spec, runner, hschema)  # once, when the campaign is complete or decided
    except KeyboardInterrupt:      # Ctrl-C, and SIGTERM (the CLI turns it into KeyboardInterrupt)
        interrupted = True
        _close_quietly(results)
    except SchedulerLost as exc:
        _close_quietly(results)
        prog.close(quiet=True)
        if manifest_old is None and not done:
            _remove_fresh(out, created)
            raise SchedulerLost(f"{exc}; no chunk had finished: nothing kept") from None
        ds.write_json_atomic(manifest("incomplete"), manifest_path)
        raise SchedulerLost(f"{exc}; {len(done)}/{len(chunks)} chunks kept in {out}; the same command with "
                            f"--resume continues (on any backend)") from None
    except BaseException:
        _close_quietly(results)    # before the error line: no pool warning may come after it
        if manifest_old is None and not done:  # failed before its first chunk: leave nothing behind
            prog.close("failed before the first chunk; nothing kept")
            _remove_fresh(out, created)
        else:
            prog.close(f"failed: {len(done)}/{len(chunks)} chunks kept in {out}")
            ds.write_json_atomic(manifest("incomplete"), manifest_path)
        raise
    complete = len(done) == len(chunks)
    n_done = sum(r["rows"] for r in done.values())
    n_failed = sum(r["n_failed"] for r in done.values())
    note = (f"interrupted: {len(done)}/{len(chunks)} chunks kept in {out}; run the same command with --resume to continue"
            if interrupted else f"{n_done} runs, {n_failed} failed -> {out}"
            + (" (stopped: decided)" if stopped else ""))
    prog.close(note)
    ds.write_json_atomic(manifest("complete" if complete else "interrupted" if interrupted
                                  else ("stopped" if stopped else "incomplete")), manifest_path)
    return CampaignResult(out_dir=out, n_runs=n_runs, n_done=n_done, n_failed=n_failed, chunks_total=len(chunks),
                          chunks_run=ran, chunks_skipped=skipped, wall_s=time.monotonic() - t_start,
                          interrupted=interrupted, stopped=stopped)


def _prefix_runs(done: dict, chunks: list) -> int:
    """Runs in the longest prefix of complete chunks (0, 1, ... without a gap)."""
    m = 0
    for k, _a, b in chunks:
        if k not in done:
            break
        m = b
    return m


def _fly_nominal(out: Path, spec: Spec, runner, hschema) -> dict:
    """Fly the undispersed base case with the campaign's runner (after the last chunk, so that a resumed
    campaign writes its chunks exactly as an uninterrupted one) and store it in the dataset (history as
    ``nominal.parquet``, run_id -1; the real simulator's program as ``program.parquet``), so that the
    analysis overlays the nominal without running the simulator.  Returns the manifest's record."""
    if isinstance(runner, SimulatorRunner) and not runner.history:   # stored whatever the runs' policy
        runner = dataclasses.replace(runner, history=True)
    rec, hist, _ = run_one(runner, spec.base, ds.NOMINAL_RUN_ID, want_history=True)
    info = {"status": rec["status"], "fail_reason": rec["fail_reason"], "history": None, "program": None,
            "summary": _jsonish({k: rec.get(k) for k in SUMMARY_KEYS})}   # the report's nominal markers
    if hist is not None:
        n = hist["t"].size
        cols = {"run_id": np.full(n, ds.NOMINAL_RUN_ID, dtype=np.int32), **hist}  # cast by the schema
        info["history"] = {**ds.write_parquet_atomic(ds.history_table(cols, hschema), out / ds.NOMINAL),
                           "file": ds.NOMINAL}  # relative to the campaign folder
    if isinstance(runner, SimulatorRunner):
        runner.program().write_parquet(out / ds.PROGRAM)
        info["program"] = ds.PROGRAM
    return info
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
        rows.append({"name": f.name, "value": mine.get(f.name), "unit": f.metadata.get("unit", ""), "source": src,
                     "paper": paper.get(f.name) if in_paper else None, "in_paper": in_paper})
    return _jsonish(rows)


def _remove_fresh(out: Path, created: list[Path]) -> None:
    """Undo a campaign that failed before its first chunk: its manifest, its temporaries, its lock file
    and the folders it created (each only when empty); nothing else is touched."""
    (out / ds.MANIFEST).unlink(missing_ok=True)
    ds.clean_temporaries(out)
    ds.release_and_remove_lock(out)
    remove_created(created)


def _close_quietly(results) -> None:
    """Close the chunk generator (the pool or the dask futures) now, its warnings silenced, so that
    nothing of it is printed after the command's own last line."""
    if results is None:
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            results.close()
        except Exception:  # noqa: BLE001 - closing after a failure: the failure is what counts
            pass


def _check_sizes(spec: Spec, samples: pd.DataFrame) -> None:
    """Bounds before allocation: the base case and the extremes of the drawn time spans and output steps
    must give tables that fit the limits of :func:`mc.model.nominal.check_sizes` (exit 2, nothing written)."""
    from mc.model.nominal import check_sizes
    check_sizes(spec.base)
    worst = {}
    for col, pick in (("t_end_s", max), ("dt_out_deploy_s", min), ("dt_out_settled_s", min)):
        if col in samples.columns and len(samples):
            worst[col] = float(pick(samples[col]))
    if worst:
        try:
            case = spec.base.replace(**worst)
        except (CaseError, ValueError, TypeError):
            return   # not a valid case on its own: each run's case is validated when it is built
        check_sizes(case, what=f"{spec.origin}: the drawn extremes ({', '.join(f'{k} = {v:g}' for k, v in worst.items())})")


def _units(spec: Spec) -> dict:
    from .types import HISTORY_UNITS, OUTPUT_UNITS
    return {"summary": {**spec.input_units(), **OUTPUT_UNITS}, "histories": HISTORY_UNITS}


def _write_chunk(out: Path, res: ChunkResult, a: int, b: int, samples: pd.DataFrame, seed: int, schema,
                 hschema, policy: HistoryPolicy, prov: dict, versions: dict) -> dict:
    ids = [r["run_id"] for r in res.records]
    if sorted(ids) != list(range(a, b)):  # pragma: no cover - a worker bug, never a run's
        raise RuntimeError(f"chunk {res.index}: got run ids {ids[:5]}..., expected {a}..{b - 1}")
    inputs = {r["run_id"]: r for r in _rows_of(samples, a, b)}
    rows = [{**inputs[r["run_id"]], **r, "seed": seed} for r in res.records]
    hist_part = None
    if policy.any:
        hist_part = ds.write_parquet_atomic(ds.history_table(res.history, hschema),
                                            out / ds.part_name(ds.HISTORY_DIR, res.index))
    sum_part = ds.write_parquet_atomic(ds.summary_table(rows, schema), out / ds.part_name(ds.SUMMARY_DIR, res.index))
    rec = {"index": res.index, "run_start": a, "run_stop": b, "rows": b - a, "n_failed": res.n_failed,
           "summary": sum_part, "history": hist_part, "wall_s": round(res.wall_s, 6), "host": res.host,
           "finished_utc": ds.utc_now(), "git_revision": prov["revision"], "mc": versions["mc"]}
    ds.write_json_atomic(rec, ds.chunk_record_path(out, res.index))
    return rec


# --- rerun ------------------------------------------------------------------------------------------
def load_campaign_spec(campaign_dir) -> tuple[dict, Spec]:
    """(manifest, Spec) of a campaign, rebuilt from the manifest alone (spec text + resolved base case)."""
    out = Path(campaign_dir)
    mp = out / ds.MANIFEST
    if not mp.is_file():
        raise CampaignError(f"{out}: not a campaign (no {ds.MANIFEST})")
    try:
        man = ds.read_manifest(out)
        base = case_from_dict(man["base_case"], f"{mp}: base_case")
        spec = parse_spec(man["spec"]["text"], man["spec"]["origin"], base=base)
    except (ValueError, KeyError) as exc:
        if isinstance(exc, CaseError):
            raise
        raise CampaignError(f"{mp}: unreadable manifest: {exc}") from None
    if spec.identity() != man["identity"]["spec_identity"]:
        raise CampaignError(f"{mp}: spec: this version of mc parses the campaign's spec differently "
                            f"(identity mismatch); rerun with the revision {man['software'].get('git_revision')}")
    return man, spec


def rerun(campaign_dir, run_id: int, runner=None, full: bool = False) -> tuple[dict, Any]:
    """Reproduce run ``run_id`` of a campaign from its manifest.

    Returns (row, output): row is the stored summary row (inputs and outputs) when the run's chunk is
    complete, else the sampled inputs (with run_id); output is what the runner returned.  The inputs
    are regenerated from the manifest (spec text, seed, n, design) and checked against the stored row.
    Exceptions of the runner propagate (this is a debugging tool).
    """
    man, spec = load_campaign_spec(campaign_dir)
    n_runs = man["n_runs"]
    if isinstance(run_id, bool) or not isinstance(run_id, (int, np.integer)) or not 0 <= run_id < n_runs:
        raise CampaignError(f"{campaign_dir}: --run: expected a run id in 0..{n_runs - 1}, got {run_id!r}")
    run_id = int(run_id)
    samples = sample(spec, man["seed"], man["n"], man["design"])
    inputs = {k: _py(v) for k, v in samples.iloc[run_id].to_dict().items()}
    inputs["run_id"] = run_id
    row = dict(inputs)
    k = run_id // man["chunk_size"]
    part = Path(campaign_dir) / ds.part_name(ds.SUMMARY_DIR, k)
    if part.is_file():
        import pyarrow.parquet as pq
        tab = pq.read_table(part, filters=[("run_id", "=", run_id)]).to_pylist()
        if tab:
            row = tab[0]
            bad = [c for c in spec.input_columns() if row[c] != inputs[c]]
            if bad:
                raise CampaignError(f"{part}: {bad[0]}: stored input {row[bad[0]]!r} differs from the value "
                                    f"regenerated from the manifest {inputs[bad[0]]!r}")
    case = case_for_run(spec, inputs)
    if runner is None:
        runner = SimulatorRunner(spec.base, history=True, full=full)
    out = runner(case)
    return row, out


def _py(v):
    return v.item() if isinstance(v, np.generic) else v


def compare_rerun(row: dict, output) -> list[str]:
    """Summary keys whose rerun value differs from the stored row (NaN == NaN; wall_s ignored)."""
    diffs = []
    summ = getattr(output, "summary", {}) or {}
    for k in ["status", "fail_reason", *SUMMARY_KEYS]:
        if k in NONDETERMINISTIC_COLUMNS or k not in row:
            continue
        a, b = row[k], _py(summ.get(k))
        if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
            if not (a == b or (math.isnan(a) and math.isnan(float(b)))):
                diffs.append(k)
        elif a != b and not (a is None and b is None):
            diffs.append(k)
    return diffs
