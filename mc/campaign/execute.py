"""Chunked execution of runs: fault isolation, history retention, backends and progress.

A chunk (default up to 50 runs) is one task.  Tasks are dispatched one at a time to whichever worker
is free (joblib ``batch_size=1``; on dask, about two chunks per worker thread in flight), so a chunk
holding a rare slow run does not idle the other workers.  Backends: sequential (jobs=1, in the mc
process), ``loky`` processes, ``threads`` (the real simulator is a nogil numba kernel), ``dask`` (a
dask.distributed Client: a LocalCluster of ``jobs`` workers, or ``scheduler="tcp://host:port"``; the
chunks are submitted to the cluster directly, so a cluster of one worker thread still runs them there).

Worker lifetime: a loky worker watches the mc process (:func:`watch_parent`) and ends when it is gone,
so no local worker outlives a SIGKILLed campaign.  A dask worker never does: it may live on another
host (where mc's process id means nothing) and serve other clients; mc only cancels its own futures and
closes its client.  The workers of the LocalCluster that mc starts itself end with it through
distributed's own parent pipe.

Whatever a runner does (raise, return garbage) becomes a failed row; nothing a single run does stops
the campaign.  Runs are bounded by deterministic budgets inside the integrator (the case's
``max_rhs_evals`` / ``max_events``, set for a campaign by ``mc run --run-budget``), so a run gets the
same status on any machine.  The wall-clock watchdog of a chunk (``--chunk-watchdog``, off by default)
is only the last resort: once it has expired, the chunk's remaining runs are not started and are
recorded as such (status 102 watchdog, machine-dependent by nature).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import socket
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator

import numpy as np

from mc.errors import InputError, SchedulerLost
from mc.paths import os_reason

from mc.outputs import HISTORY, HISTORY_BY_NAME, round_outward

from mc.status import BAD_OUTPUT, INVALID_CASE, RUNNER_EXCEPTION, WATCHDOG

from .types import HISTORY_KEYS, SUMMARY_KEYS

__all__ = [
    "HistoryPolicy",
    "parse_history",
    "ChunkTask",
    "execute_chunk",
    "run_one",
    "iter_chunk_results",
    "Progress",
    "SimulatorRunner",
    "BACKENDS",
    "one_line",
]

BACKENDS = ("loky", "threads", "dask")
_BACKEND_ALIASES = {"threading": "threads", "processes": "loky", "process": "loky", "thread": "threads"}


class CampaignError(InputError):
    """A one-line, user-facing campaign error (bad option, refused resume); the CLI exits 2."""


@dataclass(frozen=True)
class SimulatorRunner:
    """The campaign's default runner: the real simulator flying every case against the nominal program
    designed once from the campaign's *undispersed* base case (the controller does not know the
    dispersed truth, so a dispersed case never gets a program of its own).  Picklable and small: the
    program is built (and cached) in each worker process on first use."""

    base: Any
    history: bool = True
    full: bool = False  # also every state and derived channel (mc rerun --out)

    def program(self):
        """The nominal program every run of the campaign flies (:class:`mc.model.nominal.NominalProgram`)."""
        return _base_program(self.base)

    def program_summary(self, base=None) -> dict:  # noqa: ARG002 - the program of self.base
        """The scalar summary of :meth:`program` (the fields of ``mc nominal --json``)."""
        import dataclasses

        return dataclasses.asdict(self.program().summary)

    def __call__(self, case):
        from mc.model.simulate import run_case  # noqa: PLC0415 - in the worker: the parent stays light

        prog = self.program()
        return run_case(case, prog, history=self.history, full=self.full, t_settle_s=prog.summary.t99_s)


@functools.lru_cache(maxsize=4)
def _base_program(base):
    from mc.model.simulate import nominal_program_for  # noqa: PLC0415 - in the worker

    return nominal_program_for(base)


def one_line(exc: BaseException, limit: int = 300) -> str:
    msg = str(exc).strip().splitlines()
    text = f"{type(exc).__name__}: {msg[0]}" if msg and msg[0].strip() else type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


# --- history retention ------------------------------------------------------------------------------
@dataclass(frozen=True)
class HistoryPolicy:
    """Which runs keep their time histories: all, none, or a union of failed / first:K / listed ids."""

    mode: str = "all"  # all | none | select
    first: int = 0
    ids: frozenset = frozenset()
    failed: bool = False

    def keep(self, run_id: int, failed: bool) -> bool:
        if self.mode == "all":
            return True
        if self.mode == "none":
            return False
        return run_id < self.first or run_id in self.ids or (self.failed and failed)

    @property
    def any(self) -> bool:
        return self.mode != "none"

    def canonical(self) -> str:
        if self.mode != "select":
            return self.mode
        parts = []
        if self.first:
            parts.append(f"first:{self.first}")
        if self.failed:
            parts.append("failed")
        if self.ids:
            parts.append("ids:" + ",".join(str(i) for i in sorted(self.ids)))
        return "+".join(parts)


def parse_history(text) -> HistoryPolicy:
    """``all`` | ``none`` | a '+'-joined union of ``failed``, ``first:K``, ``ids:3,17,42`` (or ``3,17,42``);
    a list/tuple of ints is taken as ids."""
    if isinstance(text, HistoryPolicy):
        return text
    if isinstance(text, (list, tuple, set, frozenset)):
        try:
            ids = frozenset(int(i) for i in text)
        except (TypeError, ValueError):
            raise CampaignError(f"--history: {text!r}: expected run ids") from None
        return HistoryPolicy("select", ids=ids)
    s = str(text).strip()
    if s in ("all", "none"):
        return HistoryPolicy(s)
    first, ids, failed = 0, set(), False
    for part in s.split("+"):
        part = part.strip()
        try:
            if part == "failed":
                failed = True
            elif part.startswith("first:"):
                first = max(first, int(part[6:]))
                if first < 0:
                    raise ValueError
            else:
                body = part[4:] if part.startswith("ids:") else part
                ids |= {int(x) for x in body.split(",") if x.strip()}
                if not body.strip() or any(i < 0 for i in ids):
                    raise ValueError
        except ValueError:
            raise CampaignError(
                f"--history: {text!r}: expected all, none, or a '+'-joined union of failed, first:K, ids:i,j,k"
            ) from None
    return HistoryPolicy("select", first=first, ids=frozenset(ids), failed=failed)


# --- one run, one chunk -------------------------------------------------------------------------------
_INT_KEYS = {k for k, (t, _) in SUMMARY_KEYS.items() if t in ("int64", "int32")}
_HIST_DTYPE = {o.name: np.dtype(o.dtype) for o in HISTORY}
"""History channels' storage dtypes from the output contract (float64 for interval extremes: exact peaks)."""


def _stored(name: str, values: np.ndarray) -> np.ndarray:
    """A history channel as the dataset stores it: the contract's dtype, and the interval extremes rounded
    outward to the contract's mantissa bits (mc.outputs.EXTREME_KEEP_BITS)."""
    o = HISTORY_BY_NAME[name]
    if o.keep_bits:
        return round_outward(values, o.keep_bits, o.source.rsplit(":", 1)[1])
    return values.astype(_HIST_DTYPE[name])


_BOOL_KEYS = {k for k, (t, _) in SUMMARY_KEYS.items() if t == "bool"}


def _scalar(v):
    if isinstance(v, np.generic):
        return v.item()
    return v


def _normalise_summary(summary) -> tuple[dict, str | None]:
    """Typed record from a runner summary; second value: a contract violation (or None)."""
    if not hasattr(summary, "items"):
        return {}, f"summary is a {type(summary).__name__}, not a mapping"
    rec: dict[str, Any] = {}
    problem = None
    try:
        status = int(_scalar(summary.get("status")))
    except (TypeError, ValueError):
        return {}, f"status {summary.get('status')!r} is not an integer"
    rec["status"] = status
    rec["fail_reason"] = str(summary.get("fail_reason", "") or "")
    missing = []
    for k in SUMMARY_KEYS:
        v = _scalar(summary.get(k))
        if v is None:
            missing.append(k)
            rec[k] = None
            continue
        try:
            if k in _BOOL_KEYS:
                rec[k] = bool(v)
            elif k in _INT_KEYS:
                rec[k] = int(v) if not (isinstance(v, float) and not math.isfinite(v)) else None
            else:
                rec[k] = float(v)
        except (TypeError, ValueError):
            problem = problem or f"{k} = {v!r} is not a number"
            rec[k] = None
    if missing and status == 0:
        problem = problem or f"summary lacks {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}"
    extra = {}
    for k, v in summary.items():
        if k in SUMMARY_KEYS or k in ("status", "fail_reason"):
            continue
        v = _scalar(v)
        if isinstance(v, (bool, int, float, str)) or v is None:
            extra[str(k)] = v
    rec["extra_json"] = json.dumps(extra, sort_keys=True, allow_nan=True) if extra else ""
    return rec, problem


def _history_arrays(history) -> tuple[dict | None, str | None]:
    if not hasattr(history, "get"):
        return None, "history is not a mapping"
    arrays, n = {}, None
    for k in HISTORY_KEYS:
        a = history.get(k)
        if a is None:
            return None, f"history lacks {k}"
        a = np.asarray(a, dtype=np.float64).ravel()
        if n is None:
            n = a.size
        elif a.size != n:
            return None, f"history {k} has {a.size} points, t has {n}"
        arrays[k] = a
    return arrays, None


def run_one(runner, case, run_id: int, *, want_history: bool = True) -> tuple[dict, dict | None, Any]:
    """Run one case with fault isolation: (record, history arrays or None, raw output or None)."""
    t0 = time.perf_counter()
    if isinstance(case, str):  # the parent could not build the case
        return {"status": INVALID_CASE, "fail_reason": case[:300]}, None, None
    try:
        out = runner(case)
    except Exception as exc:  # noqa: BLE001 - fault isolation is the point
        return (
            {"status": RUNNER_EXCEPTION, "fail_reason": one_line(exc), "wall_s": time.perf_counter() - t0},
            None,
            None,
        )
    elapsed = time.perf_counter() - t0
    rec, problem = _normalise_summary(getattr(out, "summary", None))
    hist = None
    if problem is None and want_history:
        hist, hproblem = _history_arrays(getattr(out, "history", None))
        if hproblem and rec.get("status") == 0:
            problem = hproblem
    if problem is not None:
        keep = {k: v for k, v in rec.items() if k not in ("status", "fail_reason")}
        return (
            {
                **keep,
                "status": BAD_OUTPUT,
                "fail_reason": f"bad output: {problem}"[:300],
                "wall_s": rec.get("wall_s") or elapsed,
            },
            None,
            out,
        )
    if rec.get("wall_s") is None:
        rec["wall_s"] = elapsed
    return rec, hist, out


@dataclass
class ChunkTask:
    index: int
    run_ids: list[int]
    cases: list  # Case, or the one-line error text when the case was invalid
    runner: Any  # callable(Case) -> RunOutput (see mc.campaign.types.Runner)
    history: HistoryPolicy = field(default_factory=HistoryPolicy)
    watchdog_s: float | None = None  # wall-clock watchdog of the whole chunk (last resort), None: off
    parent_pid: int | None = field(default_factory=os.getpid)
    """The campaign's main process: a local (loky) worker dies with it.  None: no watch (dask workers)."""


@dataclass
class ChunkResult:
    index: int
    records: list[dict]  # one per run, with run_id
    history: dict[str, np.ndarray] | None
    wall_s: float
    n_failed: int
    host: str
    stack: dict | None = None  # numeric_stack() of the process that computed it


# --- the numeric stack: what decides the bits of a result ----------------------------------------------
STACK_CPU_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl", "avx512bw", "avx512_vnni")
"""CPU features that select code paths of numba (LLVM's target), numpy (its dispatch) and libm (glibc's
ifunc variants): two hosts that differ in one may differ in the last bits."""

CROSS_STACK_TOLERANCE = {
    "omega_final_rel": 1e-3,
    "omega_final_within_frac": 0.90,
    "median_change_se": 0.5,
    "nominal_spin_rel": 1e-4,
    "event_count_rel": 0.02,
}
"""What agreement means between two numeric stacks (issue 29 A.2; benchmarks/compare_results.py prints
against these, one source of truth): a run's final spin within 1e-3 relative (at least 90 % of the runs:
a stick-slipping run may take another branch), the medians of the other outputs within 0.5 bootstrap
standard errors, the same `formed` verdicts, the nominal and paper_table cases' final spin within 1e-4 and
their event counts within 2 %.  On one stack the results are bit-identical."""

_STACK: dict | None = None


def numeric_stack() -> dict:
    """The numeric stack of this process: CPU model and the features of :data:`STACK_CPU_FLAGS`, numba's
    target CPU, the numpy / numba / llvmlite / scipy versions, the C library (libm), the machine.  Equal
    stacks give bit-identical results (the README's rule); ``id`` is a short hash of the rest."""
    global _STACK
    if _STACK is None:
        import hashlib
        import platform
        from importlib import metadata

        model, flags = "", set()
        try:
            with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
                for line in f:
                    key, _, val = line.partition(":")
                    if key.strip() == "model name" and not model:
                        model = val.strip()
                    elif key.strip() == "flags":
                        flags = set(val.split())
                        break
        except OSError:
            model = platform.processor()
        try:
            import llvmlite.binding as ll

            from numba.core import config

            target = config.CPU_NAME or ll.get_host_cpu_name()
        except Exception:  # noqa: BLE001 - a stack without numba still has a name
            target = "?"
        versions = {}
        for dist in ("numpy", "numba", "llvmlite", "scipy"):
            try:
                versions[dist] = metadata.version(dist)
            except metadata.PackageNotFoundError:
                versions[dist] = None
        libc = "-".join(x for x in platform.libc_ver() if x) or "?"
        st = {
            "cpu_model": model,
            "cpu_flags": [f for f in STACK_CPU_FLAGS if f in flags],
            "numba_target": target,
            **versions,
            "libm": libc,
            "machine": platform.machine(),
        }
        st["id"] = hashlib.sha256(json.dumps(st, sort_keys=True).encode()).hexdigest()[:12]
        _STACK = st
    return dict(_STACK)


def stack_differences(a: dict, b: dict) -> list[str]:
    """What differs between two numeric stacks, as 'key a -> b' (empty: the same stack)."""
    keys = [k for k in (a.keys() | b.keys()) if k != "id"]
    return [f"{k} {a.get(k)!r} -> {b.get(k)!r}" for k in sorted(keys) if a.get(k) != b.get(k)]


_WATCHED: dict[int, bool] = {}
PARENT_POLL_S = 0.5
"""How often a worker process checks that the campaign's main process is still alive."""


def _parent_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - alive, but not ours
        return True
    return True


def watch_parent(parent_pid: int) -> None:
    """In a worker process (loky, dask): a daemon thread that ends the process as soon as the campaign's
    main process is gone (SIGKILL, OOM killer), so that no worker outlives it.  Nothing in-process."""
    if parent_pid == os.getpid() or parent_pid in _WATCHED:
        return
    _WATCHED[parent_pid] = True
    import threading

    first_ppid = os.getppid()

    def loop():
        while True:
            time.sleep(PARENT_POLL_S)
            ppid = os.getppid()
            if not _parent_alive(parent_pid) or (ppid != first_ppid and ppid == 1):
                os._exit(1)

    threading.Thread(target=loop, name="mc-parent-watch", daemon=True).start()


def execute_chunk(task: ChunkTask) -> ChunkResult:
    """Run every case of a chunk (in a worker); never raises for a run's sake."""
    if task.parent_pid is not None:
        watch_parent(task.parent_pid)
    t0 = time.perf_counter()
    records, hist_parts = [], []
    for rid, case in zip(task.run_ids, task.cases):
        elapsed = time.perf_counter() - t0
        if task.watchdog_s is not None and elapsed > task.watchdog_s:
            rec, hist = (
                {
                    "status": WATCHDOG,
                    "fail_reason": f"not run: the chunk's wall-clock watchdog expired ({elapsed:.3g} s > "
                    f"{task.watchdog_s:g} s; last resort, machine-dependent)",
                },
                None,
            )
        else:
            want = task.history.keep(rid, True) or task.history.keep(rid, False)
            rec, hist, _ = run_one(task.runner, case, rid, want_history=want)
        rec["run_id"] = rid
        records.append(rec)
        if hist is not None and task.history.keep(rid, rec["status"] != 0):
            n = hist["t"].size
            hist_parts.append((np.full(n, rid, dtype=np.int32), hist))
    history = None
    if task.history.any:
        if hist_parts:
            history = {"run_id": np.concatenate([r for r, _ in hist_parts])}
            for k in HISTORY_KEYS:
                history[k] = _stored(k, np.concatenate([h[k] for _, h in hist_parts]))
        else:
            history = {"run_id": np.empty(0, np.int32), **{k: np.empty(0, _HIST_DTYPE[k]) for k in HISTORY_KEYS}}
    return ChunkResult(
        index=task.index,
        records=records,
        history=history,
        wall_s=time.perf_counter() - t0,
        n_failed=sum(r["status"] != 0 for r in records),
        host=f"{socket.gethostname()}:{os.getpid()}",
        stack=numeric_stack(),
    )


# --- backends ---------------------------------------------------------------------------------------
def normalise_backend(backend: str | None, scheduler: str | None) -> str:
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
    client hung 40 s on exit)."""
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
    """Open and close a TCP connection to the scheduler's port; one line when nothing answers."""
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
    """How many workers a task may kill before dask gives up on it (distributed.scheduler.allowed-failures)."""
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
    actually run (the manifest's ``execution.ran``)."""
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


# --- progress ----------------------------------------------------------------------------------------
def _fmt_eta(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(s)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class Progress:
    """tqdm bar on a TTY, periodic plain log lines on stderr otherwise, or nothing."""

    def __init__(
        self,
        total: int,
        initial: int = 0,
        failed: int = 0,
        mode=None,
        label: str = "mc run",
        interval_s: float = 10.0,
        stream=None,
    ):
        self.stream = stream or sys.stderr
        if mode is None:
            mode = "tqdm" if getattr(self.stream, "isatty", lambda: False)() else "log"
        elif mode is True:
            mode = "tqdm"
        elif mode is False:
            mode = "none"
        if mode not in ("tqdm", "log", "none"):
            raise CampaignError(f"progress: expected tqdm, log or none, got {mode!r}")
        self.mode, self.total, self.done, self.failed = mode, total, initial, failed
        self.initial, self.label, self.interval = initial, label, interval_s
        self.t0 = self.t_last = time.monotonic()
        self.bar = None
        if mode == "tqdm":
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=initial,
                unit="run",
                desc=label,
                file=self.stream,
                dynamic_ncols=True,
                smoothing=0.1,
            )
            self.bar.set_postfix(failed=failed)
        elif mode == "log" and initial:
            self._line(f"resuming: {initial}/{total} runs already done")

    def _line(self, text: str) -> None:
        print(f"[{self.label}] {text}", file=self.stream, flush=True)

    def _status(self) -> str:
        el = time.monotonic() - self.t0
        rate = (self.done - self.initial) / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        pct = 100.0 * self.done / self.total if self.total else 100.0
        return (
            f"{self.done}/{self.total} runs ({pct:.0f}%), {rate:.2f} runs/s, {self.failed} crashed, "
            f"elapsed {_fmt_eta(el)}, ETA {_fmt_eta(eta)}"
        )

    def update(self, n: int, failed: int) -> None:
        self.done += n
        self.failed += failed
        if self.bar is not None:
            self.bar.update(n)
            self.bar.set_postfix(failed=self.failed, refresh=False)
        elif self.mode == "log":
            now = time.monotonic()
            if now - self.t_last >= self.interval and self.done < self.total:
                self.t_last = now
                self._line(self._status())

    def close(self, note: str = "", quiet: bool = False) -> None:
        """End the display; ``quiet``: no closing line (the error line says it all)."""
        if self.bar is not None:
            self.bar.close()
            if note and not quiet:
                self._line(note)
        elif self.mode == "log" and not quiet:
            self._line(self._status() + (f"; {note}" if note else ""))
