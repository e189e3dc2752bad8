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
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mc.errors import InputError

from mc.outputs import HISTORY, HISTORY_BY_NAME, round_outward

from mc.status import BAD_OUTPUT, INVALID_CASE, RUNNER_EXCEPTION, WATCHDOG

from .numeric_stack import numeric_stack
from .types import HISTORY_KEYS, SUMMARY_KEYS

__all__ = [
    "HistoryPolicy",
    "parse_history",
    "ChunkTask",
    "execute_chunk",
    "run_one",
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
    """An exception as one line: ``Type: first line of its message``, cut to ``limit`` characters.

    Parameters
    ----------
    exc : BaseException
        The exception.
    limit : int, optional
        The most characters returned (default 300; longer text ends in "...").

    Returns
    -------
    str
        The line (the summary's ``error`` column, the CLI's one-line errors).
    """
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
    a list/tuple of ints is taken as ids.

    Parameters
    ----------
    text : str, list of int or HistoryPolicy
        The ``--history`` value (a policy is returned as it is).

    Returns
    -------
    HistoryPolicy
        Which runs keep their time histories.

    Raises
    ------
    CampaignError
        A term that is none of the above (one line).
    """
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
    """Run one case with fault isolation: (record, history arrays or None, raw output or None).

    Parameters
    ----------
    runner : callable
        ``runner(Case) -> RunOutput`` (the simulator, or a stand-in).
    case : Case
        The case to fly.
    run_id : int
        Its run id (for the record).
    want_history : bool, optional
        Keep its time histories (default True).

    Returns
    -------
    tuple
        ``(record, history, raw)``: the summary record (a failed run is a record with its status and
        error), the history arrays or None, the runner's raw output or None.
    """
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
    """Run every case of a chunk (in a worker); never raises for a run's sake.

    Parameters
    ----------
    task : ChunkTask
        The chunk: its cases, run ids, history policy and the parent process to watch.

    Returns
    -------
    ChunkResult
        Its records, histories, timing, host and numeric stack.
    """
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
