"""Running a campaign: :func:`run_campaign` (run or resume) and its :class:`CampaignResult`.

A campaign runs in stages: :func:`mc.campaign.plan.plan_campaign` checks every input and draws the
samples into a frozen :class:`~mc.campaign.plan.CampaignPlan` before anything is written;
:func:`run_campaign` then makes the folder and takes its lock, keeps the chunks a previous writer
completed (verified by checksum, :mod:`mc.campaign.writing`), runs the missing ones and writes the
manifest (:func:`mc.campaign.dataset_store.build_manifest`) as it goes and at the end.
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from mc.errors import SchedulerLost
from mc.model.case import CaseError
from mc.paths import make_dirs, remove_created

from . import dataset_store as ds
from .backends import iter_chunk_results
from .execute import ChunkTask, Progress
from .plan import CampaignOptions, CampaignPlan, _options, plan_campaign
from .sampling import case_for_run
from .writing import _fly_nominal, _open_for_writing, _remove_fresh, _rows_of, _write_chunk, _Writing

__all__ = ["run_campaign", "CampaignResult"]

log = logging.getLogger(__name__)

_MANIFEST_EVERY_S = 5.0


@dataclass
class CampaignResult:
    """Outcome of :func:`mc.campaign.run_campaign`.

    Parameters
    ----------
    out_dir : Path
        The campaign folder.
    n_runs : int
        Runs of the campaign's design.
    n_done : int
        Runs present in the dataset (complete chunks).
    n_failed : int
        Of those, the runs with status != 0.
    chunks_total : int
        Chunks of the campaign.
    chunks_run : int
        Chunks computed by this call.
    chunks_skipped : int
        Chunks already complete (verified by checksum) and kept.
    wall_s : float
        Wall time of the call in s.
    interrupted : bool
        Stopped by Ctrl-C (or SIGTERM); the finished chunks are kept.
    stopped : bool
        Stopped early by the sequential rule (``run_campaign(stop=...)``).
    """

    out_dir: Path
    n_runs: int
    n_done: int  # runs present in the dataset (complete chunks)
    n_failed: int  # of those, status != 0
    chunks_total: int
    chunks_run: int  # computed by this call
    chunks_skipped: int  # already complete (verified by checksum) and kept
    wall_s: float
    interrupted: bool = False
    stopped: bool = False  # stopped early by the sequential rule (run_campaign(stop=...))

    @property
    def complete(self) -> bool:
        return self.n_done == self.n_runs

    def summary(self):
        return ds.read_summary(self.out_dir)

    def histories(self, run_ids=None):
        return ds.read_histories(self.out_dir, run_ids)


def run_campaign(
    spec_path,
    n: int,
    out_dir,
    options: CampaignOptions | None = None,
    *,
    runner=None,
    progress=None,
    stop=None,
    on_start=None,
    **option_kw,
) -> CampaignResult:
    """Run (or resume) a Monte Carlo campaign and write the dataset ``out_dir``.

    The stages: :func:`plan_campaign` checks every input (nothing is written on bad input), the folder
    is made and locked, the chunks a previous writer completed are verified and kept, the missing
    chunks run, and the manifest records the outcome.

    Parameters
    ----------
    spec_path : str, Path or Spec
        A dispersion spec file (or a parsed :class:`Spec`).
    n : int
        Number of runs (for design ``saltelli``: base samples, runs = n*(2G+2) or n*(G+2)).
    out_dir : str or Path
        The campaign folder (``runs/NAME``).
    options : CampaignOptions, optional
        How the campaign is drawn and where it runs; keyword arguments named as its fields (``seed``,
        ``design``, ``jobs``, ``backend``, ``scheduler``, ``resume``, ``chunk_size``, ``history``,
        ``run_budget``, ``base``, ``chunk_watchdog_s``) override it.
    runner : callable, optional
        ``runner(Case) -> RunOutput`` (default :class:`SimulatorRunner`: mc.model.simulate against the
        nominal program of the undispersed base case).
    progress : str, optional
        None (tqdm on a TTY, log lines otherwise), 'tqdm', 'log', 'none'.
    stop : callable, optional
        Sequential stopping (``mc run --until-decided``): ``stop(out_dir, n_prefix) -> bool`` is called
        at every chunk boundary but the last, in run-id order, once chunks 0..i are all complete, with
        n_prefix the runs of those chunks (never in order of completion, so slow failing runs cannot be
        left out, and the looks are the same whatever the jobs, backend, load or resume); True stops the
        campaign there (manifest status "stopped", ``CampaignResult.stopped``) and drops the chunks
        beyond that boundary.  The caller takes the last look (all runs) itself.
    on_start : callable, optional
        Called once, after every check and before the first chunk is dispatched (the CLI's note that
        numba compiles on first use).
    **option_kw
        Fields of :class:`CampaignOptions`.

    Returns
    -------
    CampaignResult
        Counts of runs and chunks, the folder, and whether the campaign was interrupted or stopped.

    Ctrl-C stops cleanly: finished chunks are kept and ``interrupted`` is set in the result.
    Validation errors (:class:`mc.errors.InputError`) are raised before anything is written.
    """
    plan = plan_campaign(spec_path, n, out_dir, _options(options, option_kw), runner)
    created = make_dirs(plan.out)  # the folders this command made: removed again if it fails first
    try:
        lock = ds.campaign_lock(plan.out)
        lock.__enter__()
    except BaseException:
        remove_created(created)
        raise
    try:
        try:
            state = _open_for_writing(plan, created)
        except BaseException:  # Ctrl-C (or a failure) before a fresh campaign's first manifest: leave nothing
            if plan.manifest_old is None and not plan.manifest_path.exists():
                _remove_fresh(plan.out, created)
            raise
        return _run(plan, state, progress, stop, on_start)
    finally:
        lock.__exit__(None, None, None)


def _tasks(plan: CampaignPlan, done: dict[int, dict]):
    """The chunks not yet done, as tasks (a case that cannot be built travels as its error text)."""
    for k, a, b in plan.chunks:
        if k in done:
            continue
        cases = []
        for row in _rows_of(plan.samples, a, b):
            try:
                cases.append(case_for_run(plan.spec, row))
            except CaseError as exc:
                cases.append(str(exc))
        yield ChunkTask(
            index=k,
            run_ids=list(range(a, b)),
            cases=cases,
            runner=plan.runner,
            history=plan.policy,
            watchdog_s=plan.chunk_watchdog_s,
        )


def _run(plan: CampaignPlan, w: _Writing, progress, stop, on_start) -> CampaignResult:
    """Run the missing chunks and write the final manifest."""
    w.write_manifest("running")
    schemas = (ds.summary_schema(plan.spec.input_columns(), plan.spec.input_units()), ds.history_schema())
    prog = Progress(
        plan.n_runs,
        initial=sum(r["rows"] for r in w.done.values()),
        failed=sum(r["n_failed"] for r in w.done.values()),
        mode=progress,
    )
    w.t_manifest = time.monotonic()
    w.nominal = (w.manifest_old or {}).get("nominal")
    if on_start is not None and len(w.done) < len(plan.chunks):
        on_start()
    _run_chunks(plan, w, prog, stop, schemas)
    return _finish(plan, w, prog)


def _run_chunks(plan: CampaignPlan, w: _Writing, prog: Progress, stop, schemas: tuple) -> None:
    """Compute the missing chunks, then fly the nominal; on a failure keep what is done (or nothing,
    before the first chunk of a new campaign) and say so."""
    out, results = plan.out, None
    try:
        results = iter_chunk_results(
            _tasks(plan, w.done), jobs=plan.jobs, backend=plan.backend, scheduler=plan.scheduler, info=w.ran_on
        )
        _chunk_loop(plan, w, prog, stop, results, schemas)
        _close_quietly(results)
        side = ds.nominal_problem(out, w.nominal)
        if side:
            log.warning("%s: %s; flying the nominal again", out, side)
        if (
            plan.nominal
            and (len(w.done) == len(plan.chunks) or w.stopped)
            and (w.nominal is None or side or not (out / ds.NOMINAL).is_file())
        ):
            w.nominal = _fly_nominal(out, plan.spec, plan.runner, schemas[1])  # once: complete or decided
    except KeyboardInterrupt:  # Ctrl-C, and SIGTERM (the CLI turns it into KeyboardInterrupt)
        w.interrupted = True
        _close_quietly(results)
    except SchedulerLost as exc:
        _close_quietly(results)
        prog.close(quiet=True)
        if w.manifest_old is None and not w.done:
            _remove_fresh(out, w.created)
            raise SchedulerLost(f"{exc}; no chunk had finished: nothing kept") from None
        w.write_manifest("incomplete")
        raise SchedulerLost(
            f"{exc}; {len(w.done)}/{len(plan.chunks)} chunks kept in {out}; the same command "
            f"with --resume continues (on any backend)"
        ) from None
    except BaseException:
        _close_quietly(results)  # before the error line: no pool warning may come after it
        if w.manifest_old is None and not w.done:  # failed before its first chunk: leave nothing behind
            prog.close("failed before the first chunk; nothing kept")
            _remove_fresh(out, w.created)
        else:
            prog.close(f"failed: {len(w.done)}/{len(plan.chunks)} chunks kept in {out}")
            w.write_manifest("incomplete")
        raise


def _chunk_loop(plan: CampaignPlan, w: _Writing, prog: Progress, stop, results, schemas: tuple) -> None:
    """Store each chunk as it arrives; look at the sequential rule after each one."""
    if stop is not None and _sequential_looks(plan, w, stop):
        return
    for res in results:
        w.add_chunk(res.index, _write_chunk(plan, w, res, *schemas))
        w.ran += 1
        prog.update(len(res.records), res.n_failed)
        if time.monotonic() - w.t_manifest > _MANIFEST_EVERY_S:
            w.write_manifest("running")
            w.t_manifest = time.monotonic()
        if stop is not None and _sequential_looks(plan, w, stop):
            break


def _sequential_looks(plan: CampaignPlan, w: _Writing, stop) -> bool:
    """Take the sequential looks that are due, in run-id order at fixed boundaries: after chunk i for every
    i whose chunks 0..i are all complete and that was not looked at yet, whatever order the chunks
    finished in (jobs, backend, resume).  The first decided look stops the campaign: the chunks beyond
    its boundary (finished by other workers meanwhile) are dropped, so that the stopping point, the
    verdict and the stored runs are the same on every run, machine load and resume (issue 29, A.3).  The
    last boundary (all runs) is the caller's final look."""
    chunks = plan.chunks
    while w.looked + 1 < len(chunks) - 1 and (w.looked + 1) in w.done:
        w.looked += 1
        if stop(plan.out, chunks[w.looked][2]):
            w.stopped = True
            _drop_chunks_beyond(plan, w, w.looked)
            return True
    return False


def _drop_chunks_beyond(plan: CampaignPlan, w: _Writing, last: int) -> None:
    """Delete the chunks after chunk ``last`` (records first, then their parts): not part of a decided
    sequential campaign."""
    for k in sorted(i for i in w.done if i > last):
        rec = w.done.pop(k)
        ds.chunk_record_path(plan.out, k).unlink(missing_ok=True)
        for part in (rec.get("summary"), rec.get("history")):
            if part:
                (plan.out / part["file"]).unlink(missing_ok=True)


def _finish(plan: CampaignPlan, w: _Writing, prog: Progress) -> CampaignResult:
    """The closing line, the final manifest and the result."""
    n_chunks = len(plan.chunks)
    complete = len(w.done) == n_chunks
    n_done = sum(r["rows"] for r in w.done.values())
    n_failed = sum(r["n_failed"] for r in w.done.values())
    note = (
        f"interrupted: {len(w.done)}/{n_chunks} chunks kept in {plan.out}; {plan.resume_hint}"
        if w.interrupted
        else f"{n_done} runs, {n_failed} crashed -> {plan.out}" + (" (stopped: decided)" if w.stopped else "")
    )
    prog.close(note)
    w.write_manifest(
        "complete" if complete else "interrupted" if w.interrupted else ("stopped" if w.stopped else "incomplete")
    )
    return CampaignResult(
        out_dir=plan.out,
        n_runs=plan.n_runs,
        n_done=n_done,
        n_failed=n_failed,
        chunks_total=n_chunks,
        chunks_run=w.ran,
        chunks_skipped=w.skipped,
        wall_s=time.monotonic() - plan.t_start,
        interrupted=w.interrupted,
        stopped=w.stopped,
    )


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
