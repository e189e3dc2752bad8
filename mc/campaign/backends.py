"""Where the chunks of a campaign run (mc.campaign.execute runs one): in this process, on loky processes, on
threads, or on a dask cluster (local or at a scheduler's address), with the one-line errors of a lost
scheduler or worker and a clean Ctrl-C on every backend."""

from __future__ import annotations

import dataclasses
import os
import socket
import sys
from contextlib import contextmanager
from typing import Iterable, Iterator

from mc.errors import SchedulerLost
from mc.paths import os_reason

from .execute import BACKENDS, CampaignError, ChunkResult, ChunkTask, _BACKEND_ALIASES, execute_chunk, one_line

__all__ = [
    "normalise_backend",
    "check_scheduler_address",
    "probe_scheduler",
    "dask_allowed_failures",
    "iter_chunk_results",
    "DASK_PROBE_S",
    "DASK_CONNECT_S",
]


def normalise_backend(backend: str | None, scheduler: str | None) -> str:
    """The backend a campaign runs on, checked: aliases resolved, ``--scheduler`` implies dask.

    Parameters
    ----------
    backend : str or None
        ``loky`` (default), ``threads``, ``dask`` or an alias (``processes``, ``threading``, ...).
    scheduler : str or None
        A dask scheduler's address (``tcp://host:port``), or None for a local backend.

    Returns
    -------
    str
        One of :data:`mc.campaign.execute.BACKENDS`.

    Raises
    ------
    CampaignError
        An unknown backend, a scheduler with a non-dask backend, or a malformed address (one line).
    """
    b = _BACKEND_ALIASES.get(backend or "loky", backend or "loky")
    if scheduler:
        if backend not in (None, "dask", "loky"):
            raise CampaignError(f"--scheduler: needs --backend dask, got --backend {backend}")
        b = "dask"
    if b not in BACKENDS:
        raise CampaignError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if scheduler:
        check_scheduler_address(scheduler)
    return b


def check_scheduler_address(address: str) -> None:
    """A dask scheduler address must read ``tcp://host:port`` (or ``host:port``); checked before anything
    is written.  Other protocols are refused in one line (issue 29 C.10: ``tls://`` died of a TypeError, as
    mc configures no certificates; ``inproc://`` exists only inside one Python process, and its failed
    client hung 40 s on exit).

    Parameters
    ----------
    address : str
        The ``--scheduler`` value.

    Raises
    ------
    CampaignError
        Not ``tcp://host:port`` or ``host:port`` (one line naming the reason).
    """
    import re

    parts = str(address).split("/")
    if str(address).startswith("inproc://") and len(parts) == 5 and parts[3] == str(os.getpid()):
        return  # a scheduler of this very process (LocalCluster(processes=False): tests, notebooks)
    m = re.fullmatch(r"(?:([a-z]+)://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):(\d{1,5})", str(address))
    proto = m.group(1) if m else (str(address).split("://")[0] if "://" in str(address) else None)
    if proto not in (None, "tcp"):
        why = {
            "tls": "it needs TLS certificates, which mc does not configure (use tcp://, e.g. through an SSH tunnel)",
            "inproc": "an in-process scheduler exists only inside the Python process that started it",
        }.get(proto, "mc connects to tcp:// schedulers only")
        raise CampaignError(f"--scheduler: {address!r}: {proto}:// is not supported: {why}")
    if not m or not 0 < int(m.group(3)) < 65536:
        raise CampaignError(f"--scheduler: {address!r}: expected an address tcp://host:port")


DASK_PROBE_S = 3.0
"""How long mc waits for the scheduler's port to answer before dask's own connect (a refused or dead
address is one line in a few seconds, not after DASK_CONNECT_S)."""


def probe_scheduler(address: str) -> None:
    """Open and close a TCP connection to the scheduler's port; one line when nothing answers.

    Parameters
    ----------
    address : str
        The scheduler's address (``tcp://host:port``), checked by :func:`check_scheduler_address`.

    Raises
    ------
    CampaignError
        Nothing answers within :data:`DASK_PROBE_S` seconds.
    """
    if address.startswith("inproc://"):
        return
    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=DASK_PROBE_S).close()
    except OSError as exc:
        reason = "no answer within %g s" % DASK_PROBE_S if isinstance(exc, TimeoutError) else os_reason(exc)
        raise CampaignError(f"--scheduler: cannot connect to {address}: {reason}") from None


DASK_CONNECT_S = 20.0
"""How long mc waits to connect to a dask scheduler, and to reconnect after losing it."""

_DASK_LOST = None


def _dask_lost_types() -> tuple:
    """Exceptions that mean the scheduler (not a run) went away."""
    global _DASK_LOST
    if _DASK_LOST is None:
        from concurrent.futures import CancelledError
        from distributed.comm.core import CommClosedError

        _DASK_LOST = (CommClosedError, CancelledError, OSError, TimeoutError)
    return _DASK_LOST


@contextmanager
def _quiet_dask_logs():
    """distributed logs every reconnect attempt with tracebacks on stderr; mc says what happened in one
    line instead.  Its loggers are raised to CRITICAL for the campaign and restored after."""
    import logging

    names = (
        "distributed",
        "distributed.client",
        "distributed.core",
        "distributed.comm",
        "distributed.batched",
        "distributed.worker",
        "distributed.scheduler",
        "distributed.nanny",
        "tornado",
        "asyncio",
    )
    old = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for n, lvl in old.items():
            logging.getLogger(n).setLevel(lvl)


@contextmanager
def _dask_client(scheduler: str | None, jobs: int):
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        probe_scheduler(scheduler)
        try:
            client = Client(scheduler, timeout=f"{DASK_CONNECT_S:g}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise CampaignError(f"--scheduler: cannot connect to {scheduler}: {one_line(exc)}") from None
    else:
        cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster, set_as_default=False)
    try:
        yield client
    finally:
        try:
            client.close(timeout=5)
        except Exception:  # noqa: BLE001 - a lost scheduler: nothing left to close
            pass
        if cluster is not None:
            cluster.close()


def dask_allowed_failures() -> int:
    """How many workers a task may kill before dask gives up on it (distributed.scheduler.allowed-failures).

    Returns
    -------
    int
        dask's ``allowed-failures`` + 1 (its default 3 gives 4): a chunk that kills that many workers is
        lost.
    """
    import dask

    return int(dask.config.get("distributed.scheduler.allowed-failures", 3)) + 1


def _lost_reason(exc: BaseException) -> str:
    from concurrent.futures import CancelledError

    if isinstance(exc, CancelledError):  # at once, not after a wait (issue 29 C.11)
        return "the connection to it broke and this campaign's futures were cancelled"
    return one_line(exc)


def _iter_dask(tasks: Iterable[ChunkTask], jobs: int, scheduler: str | None, info: dict) -> Iterator[ChunkResult]:
    """Chunks submitted to a dask cluster (about two per worker thread in flight).  Only this campaign's
    futures are touched: on any exit they are cancelled and the client is closed; the workers and other
    clients' data stay.  A lost scheduler raises :class:`mc.errors.SchedulerLost`."""
    import uuid
    from dask.distributed import as_completed

    where = scheduler or "a LocalCluster"
    token = uuid.uuid4().hex[:8]
    with _quiet_dask_logs(), _dask_client(scheduler, jobs) as client:
        lost = _dask_lost_types()
        try:
            nthreads = sum(client.nthreads().values())
        except lost as exc:
            raise SchedulerLost(
                f"--scheduler {where}: lost the scheduler before the first chunk ({_lost_reason(exc)})"
            ) from None
        info.update(
            scheduler=scheduler,
            cluster="external" if scheduler else "local",
            workers_at_start=len(client.nthreads()),
            threads_at_start=nthreads,
            runs_on="the dask workers",
        )
        if scheduler and nthreads == 0:
            print(f"[mc run] {scheduler}: no workers yet; the chunks wait for one", file=sys.stderr, flush=True)
        from distributed import KilledWorker

        it = iter(tasks)
        ac = as_completed(loop=client.loop)
        pending: dict = {}

        def submit() -> bool:
            t = next(it, None)
            if t is None:
                return False
            t = dataclasses.replace(t, parent_pid=None)  # a dask worker never watches mc's process
            fut = client.submit(execute_chunk, t, pure=False, key=f"mc-chunk-{t.index}-{token}")
            pending[fut.key] = fut
            ac.add(fut)
            return True

        try:
            for _ in range(max(2, 2 * nthreads)):
                if not submit():
                    break
            for fut in ac:
                try:
                    res = fut.result()
                except lost as exc:
                    raise SchedulerLost(f"--scheduler {where}: lost the scheduler ({_lost_reason(exc)})") from None
                except KilledWorker as exc:  # issue 29 C.10: a chunk whose runs kill their process (a traceback)
                    index = fut.key.split("-")[2]
                    raise SchedulerLost(  # exit 3, as a cluster that cannot go on; the finished chunks are kept
                        f"--backend dask: chunk {index} killed every dask worker that ran it ({dask_allowed_failures()}"
                        f" tries; {type(exc).__name__}): one of its runs ends its process (out of memory, a crash "
                        f"in a library); mc rerun its runs one by one to find it"
                    ) from None
                pending.pop(fut.key, None)
                fut.release()
                submit()
                yield res
        finally:
            if pending:
                try:
                    client.cancel(list(pending.values()))
                except Exception:  # noqa: BLE001 - the scheduler is gone: nothing to cancel
                    pass


def iter_chunk_results(
    tasks: Iterable[ChunkTask],
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    info: dict | None = None,
) -> Iterator[ChunkResult]:
    """Yield chunk results as they complete (unordered).  ``info`` (a dict) receives where the chunks
    actually run (the manifest's ``execution.ran``).

    Parameters
    ----------
    tasks : iterable of ChunkTask
        The chunks to run, in order of submission.
    jobs : int, optional
        Parallel workers (1: in this process).
    backend : str, optional
        ``loky``, ``threads`` or ``dask`` (see :func:`normalise_backend`).
    scheduler : str, optional
        A dask scheduler's address (implies ``dask``); None for a local cluster or backend.
    info : dict, optional
        Receives where the chunks actually run.

    Yields
    ------
    ChunkResult
        One per chunk, as it completes.

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C or SIGTERM (``Terminated``), re-raised as itself even where joblib's abort masks it.
    SchedulerLost
        The dask scheduler or too many workers were lost (one line).
    """
    backend = normalise_backend(backend, scheduler)
    info = {} if info is None else info
    if backend == "dask":
        yield from _iter_dask(tasks, jobs, scheduler, info)
        return
    if jobs == 1:
        info.update(runs_on="the mc process (jobs 1: sequential)")
        for t in tasks:
            yield execute_chunk(t)
        return
    from joblib import Parallel, delayed

    info.update(runs_on=f"{jobs} local {'threads' if backend == 'threads' else 'loky processes'}")
    par = Parallel(
        n_jobs=jobs,
        backend="threading" if backend == "threads" else "loky",
        batch_size=1,
        pre_dispatch="2*n_jobs",
        return_as="generator_unordered",
    )
    gen, finished = None, False
    try:
        gen = par(delayed(execute_chunk)(t) for t in tasks)  # starts the workers: Ctrl-C may land in here
        yield from gen
        finished = True
    except BaseException as exc:
        ki = _interrupt_behind(exc)
        if ki is not None and ki is not exc:  # joblib's abort after Ctrl-C failed in its turn: still Ctrl-C
            raise ki from None
        raise
    finally:
        if gen is not None:
            gen.close()
        if not finished and backend == "loky":
            _shutdown_loky()


def _interrupt_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C (or SIGTERM, mc.errors.Terminated) that ``exc`` was raised while handling, if any.

    joblib aborts its workers when a KeyboardInterrupt reaches it; a Ctrl-C while the loky executor is
    still starting makes that abort fail with its own error (``RuntimeError: cannot join thread before it
    is started``), which would replace the interruption by a traceback and the removal of the campaign."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__context__
    return None


def _shutdown_loky() -> None:
    """After a campaign stopped early (an error, Ctrl-C): stop the loky workers and wait for them, so that
    loky's resource tracker finds nothing leaked when mc exits and prints no warning after the error line."""
    try:
        from joblib.externals.loky import reusable_executor

        executor = reusable_executor._executor  # the one joblib used (None: nothing to stop)
        if executor is not None:
            executor.shutdown(wait=True, kill_workers=True)
    except Exception:  # noqa: BLE001 - best effort on the way out
        pass
