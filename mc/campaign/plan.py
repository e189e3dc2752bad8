"""Planning a campaign: its options, every check of its inputs, and the frozen :class:`CampaignPlan`.

:func:`plan_campaign` reads the spec, applies the :class:`CampaignOptions` (run budget, design, seed,
history policy, backend), checks the output folder and an existing campaign there (same identity,
``resume``), draws the samples and checks their sizes and the nominal program, all before anything is
written; :func:`mc.campaign.run.run_campaign` then executes the plan.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mc.jsonio import jsonable
from mc.model.case import Case, CaseError
from mc.paths import check_output_dir

from . import dataset_store as ds
from . import given_rows
from .backends import normalise_backend, probe_scheduler
from .execute import CampaignError, HistoryPolicy, SimulatorRunner, parse_history
from .sampling import resolve_design, resolve_seed, sample
from .spec import Spec, case_to_dict, load_spec

__all__ = [
    "CampaignOptions",
    "CampaignPlan",
    "plan_campaign",
    "parse_run_budget",
    "default_chunk_size",
    "check_spec_size",
    "MAX_SPEC_BYTES",
]


_BUDGET_FIELDS = ("max_rhs_evals", "max_events")


_BUDGET_KEYS = {
    "rhs": "max_rhs_evals",
    "events": "max_events",
    "max_rhs_evals": "max_rhs_evals",
    "max_events": "max_events",
}


def parse_run_budget(budget) -> dict:
    """Parse ``--run-budget``.

    Parameters
    ----------
    budget : str, int, dict or None
        ``N`` (right-hand-side evaluations per run) or ``rhs=N,events=M``; a dict with case field names
        (``max_rhs_evals``, ``max_events``) passes through.

    Returns
    -------
    dict
        Case field -> count (``{}`` for None).

    Raises
    ------
    CampaignError
        Not of that form, or a count < 1 (one line).
    """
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
            raise CampaignError(
                f"--run-budget: {budget!r}: expected N or rhs=N,events=M with counts >= 1 "
                f"(right-hand-side evaluations, located events per run)"
            )
        out[field] = int(x)
    return out


def default_chunk_size(n_runs: int) -> int:
    """The default runs per chunk: up to 50, aiming at >= ~32 chunks so that work spreads over the workers
    (at least 5 runs).

    Parameters
    ----------
    n_runs : int
        Runs of the campaign.

    Returns
    -------
    int
        Runs per chunk.
    """
    return max(1, min(50, max(5, math.ceil(n_runs / 32))))


def _chunks(n_runs: int, size: int) -> list[tuple[int, int, int]]:
    return [(k, a, min(a + size, n_runs)) for k, a in enumerate(range(0, n_runs, size))]


def _identity(
    spec: Spec, seed: int, n: int, design: str, n_runs: int, chunk_size: int, policy: HistoryPolicy, rows_sha=None
) -> dict:
    extra = {"rows_sha256": rows_sha} if rows_sha is not None else {}
    return {
        **extra,
        "format": ds.FORMAT,
        "spec_identity": spec.identity(),
        "seed": seed,
        "n": n,
        "design": design,
        "n_runs": n_runs,
        "chunk_size": chunk_size,
        "history": policy.canonical(),
    }


MAX_SPEC_BYTES = 1 << 20
"""The largest dispersion spec accepted (1 MiB): its text is copied into the manifest, which is rewritten
during the campaign, and into the report; the specs of this project are a few kB."""


def check_spec_size(spec_path) -> None:
    """Refuse a spec file larger than :data:`MAX_SPEC_BYTES` before it is read (one line, exit 2).

    Parameters
    ----------
    spec_path : str, Path or Spec
        The spec file (a parsed :class:`Spec` passes; a missing file is left to the loader).

    Raises
    ------
    CampaignError
        The file is larger than the limit.
    """
    if isinstance(spec_path, Spec):
        return
    try:
        size = os.stat(spec_path).st_size
    except OSError:
        return  # missing or unreadable: the loader says so in its own words
    if size > MAX_SPEC_BYTES:
        raise CampaignError(
            f"{spec_path}: spec is {size / 2**20:.1f} MiB, the limit is {MAX_SPEC_BYTES // 2**20} MiB "
            f"(a spec is a short TOML file; its text is copied into the manifest and the report)"
        )


def _budget_text(d: dict) -> str:
    return f"rhs={d.get('max_rhs_evals')},events={d.get('max_events')}"


def _check_identity(out: Path, manifest: dict, new: dict, spec: Spec) -> None:
    """Refuse to resume a campaign made with other options, budgets or another spec (one line)."""
    hint = "use the same options, or another --out"
    oid = manifest.get("identity", {})
    old_budget = {k: (manifest.get("base_case") or {}).get(k) for k in _BUDGET_FIELDS}
    new_budget = {k: getattr(spec.base, k) for k in _BUDGET_FIELDS}
    if old_budget != new_budget and all(v is not None for v in old_budget.values()):
        raise CampaignError(
            f"{out}: --run-budget: the campaign was made with --run-budget {_budget_text(old_budget)}, "
            f"not {_budget_text(new_budget)}; a budget decides which runs fail, so chunks of two "
            f"budgets cannot be mixed; resume with --run-budget {_budget_text(old_budget)}, "
            f"or choose another --out"
        )
    for key, opt in (
        ("seed", "--seed"),
        ("n", "-n"),
        ("design", "--design"),
        ("chunk_size", "--chunk-size"),
        ("history", "--history"),
        ("format", "format"),
        ("rows_sha256", "input rows sha256"),
    ):
        if oid.get(key) != new.get(key):
            raise CampaignError(
                f"{out}: {key}: the campaign was made with {opt} {oid.get(key)!r}, not {new.get(key)!r}; {hint}"
            )
    if oid.get("spec_identity") != new["spec_identity"]:
        what = "the spec"
        old_p = manifest.get("spec", {}).get("parsed", {}).get("params", {})
        new_p = spec.to_dict()["params"]
        diff = sorted(set(old_p) ^ set(new_p)) or [k for k in new_p if jsonable(old_p.get(k)) != jsonable(new_p[k])]
        if diff:
            what = f"params.{diff[0]}"
        elif manifest.get("base_case") != jsonable(case_to_dict(spec.base)):
            what = "the base case"
        raise CampaignError(f"{out}: spec: differs from the campaign's spec ({what} changed); refusing to mix; {hint}")


@dataclass(frozen=True)
class CampaignOptions:
    """How a campaign is drawn and where it runs: every option of :func:`run_campaign` but its hooks.

    Parameters
    ----------
    seed : int or None
        Campaign seed (default: the spec's ``seed``, else 0).
    design : str or None
        Sampling design: random | lhs | sobol | saltelli (default: the spec's, else random).
    jobs : int
        Parallel workers (-1: all cores).
    backend : str
        Where the chunks run: loky | threads | dask.
    scheduler : str or None
        Address of a dask scheduler (``tcp://host:port``; implies backend dask).
    resume : bool
        Continue an existing identical campaign (False: refuse to touch one).
    chunk_size : int or None
        Runs per chunk (default: the campaign's, else :func:`default_chunk_size`).
    history : str or list of int
        Runs whose time histories are kept: all | none | failed | first:K | ids:i,j (joined with '+'),
        or a list of run ids.
    run_budget : str, int, dict or None
        Deterministic per-run budgets inside the integrator: ``"N"`` (right-hand-side evaluations) or
        ``"rhs=N,events=M"`` (or a dict with ``max_rhs_evals`` / ``max_events``).  They become fields
        of the base case, so they are part of the campaign's identity and ``mc rerun`` reproduces them.
    base : str, Case or None
        Overrides the spec's ``base`` (a built-in case name, a case file, or a Case).
    chunk_watchdog_s : float or None
        Wall-clock watchdog of a chunk in s (the last resort, off by default): once expired, the
        chunk's remaining runs are recorded as not run (status 102 watchdog).
    rows : pandas.DataFrame or None
        Explicit input rows (the spec's input columns) instead of drawn ones: design ``given``, n = the
        row count; stored as ``inputs.parquet`` (sha256 in the identity), read back by :func:`rerun`
        (``mc rare`` flies its batches so).
    nominal : bool
        Fly and store the undispersed base case after the last chunk (default); ``mc rare``'s batches
        skip it (one extra run per batch, and the analysis of a batch does not need it).
    resume_hint : str
        How the closing line of an interrupted campaign says to continue it (a sweep's points: the same
        ``mc sweep`` command, which has no ``--resume``).
    """

    seed: int | None = None
    design: str | None = None
    jobs: int = 1
    backend: str = "loky"
    scheduler: str | None = None
    resume: bool = False
    chunk_size: int | None = None
    history: Any = "all"
    run_budget: Any = None
    base: str | Case | None = None
    chunk_watchdog_s: float | None = None
    rows: Any = dataclasses.field(default=None, compare=False)
    nominal: bool = True
    resume_hint: str = dataclasses.field(default="run the same command with --resume to continue", compare=False)


_OPTION_NAMES = frozenset(f.name for f in dataclasses.fields(CampaignOptions))


@dataclass(frozen=True)
class CampaignPlan:
    """A checked campaign: what :func:`run_campaign` writes, computed before anything is written.

    Built by :func:`plan_campaign` from the spec and the :class:`CampaignOptions`; every input error is
    raised there.  ``manifest_old`` is the manifest found in ``out`` (a resume), read again under the
    folder's lock before it is trusted.
    """

    spec: Spec
    n: int
    seed: int
    design: str
    policy: HistoryPolicy
    backend: str
    jobs: int
    scheduler: str | None
    chunk_watchdog_s: float | None
    out: Path
    samples: pd.DataFrame
    runner: Any
    manifest_old: dict | None
    chunk_size: int
    identity: dict
    chunks: list[tuple[int, int, int]]
    t_start: float
    rows_sha: str | None = None  # design given: sha256 of the rows (inputs.parquet)
    nominal: bool = True  # fly the undispersed base case after the last chunk
    resume_hint: str = "run the same command with --resume to continue"

    @property
    def n_runs(self) -> int:
        """Runs of the campaign (rows of ``samples``)."""
        return len(self.samples)

    @property
    def manifest_path(self) -> Path:
        """``out/manifest.json``."""
        return self.out / ds.MANIFEST


def _options(options: CampaignOptions | None, option_kw: dict) -> CampaignOptions:
    """``options`` with the keyword arguments of :func:`run_campaign` applied."""
    for k in option_kw:
        if k not in _OPTION_NAMES:
            raise TypeError(f"run_campaign() got an unexpected keyword argument {k!r}")
    if options is None:
        options = CampaignOptions()
    elif not isinstance(options, CampaignOptions):
        raise TypeError(
            f"run_campaign(): options must be a CampaignOptions, got {type(options).__name__} "
            f"(pass seed, design, ... by keyword)"
        )
    return dataclasses.replace(options, **option_kw) if option_kw else options


def plan_campaign(spec_path, n: int, out_dir, options: CampaignOptions | None = None, runner=None) -> CampaignPlan:
    """Check every input of a campaign and draw its samples; nothing is written.

    Parameters
    ----------
    spec_path : str, Path or Spec
        A dispersion spec file (or a parsed :class:`Spec`; then ``options.base`` is not applied).
    n : int
        Number of runs (saltelli: base samples).
    out_dir : str or Path
        The campaign folder; an existing campaign there must have the same identity and
        ``options.resume`` set.
    options : CampaignOptions, optional
        The campaign's options (default: all defaults).
    runner : callable, optional
        The runner (default :class:`SimulatorRunner` of the base case).

    Returns
    -------
    CampaignPlan
        The checked campaign.

    Raises
    ------
    mc.errors.InputError
        One line naming the option or file and the reason (the CLI exits 2).
    """
    t_start = time.monotonic()
    o = options if options is not None else CampaignOptions()
    spec = _spec_with_budget(spec_path, o)
    design = resolve_design(spec, o.design) if o.rows is None else given_rows.GIVEN
    seed = resolve_seed(spec, o.seed)
    policy = parse_history(o.history)
    backend = normalise_backend(o.backend, o.scheduler)
    if o.scheduler:
        probe_scheduler(o.scheduler)  # a refused or dead address: one line now, before anything is written
    jobs = _check_jobs(o.jobs)
    _check_watchdog(o.chunk_watchdog_s)
    out = check_output_dir(out_dir)  # before the sampling and any run
    rows_sha = None
    if o.rows is None:
        samples = sample(spec, seed, n, design)
    else:
        samples, rows_sha = given_rows.given_samples(spec, o.rows)
        n = len(samples)
    _check_sizes(spec, samples)  # before any allocation in a worker (exit 2, nothing written)
    n_runs = len(samples)
    if runner is None:
        runner = SimulatorRunner(spec.base, history=policy.any)
        _check_program(spec, runner)  # before the first run: a program that does not deploy (exit 1)
    manifest_old = _existing_manifest(out, o.resume)
    chunk_size = _check_chunk_size(o.chunk_size, manifest_old, n_runs)
    identity = _identity(spec, seed, n, design, n_runs, chunk_size, policy, rows_sha)
    if manifest_old is not None:
        _check_identity(out, manifest_old, identity, spec)
    return CampaignPlan(
        spec=spec,
        n=n,
        seed=seed,
        design=design,
        policy=policy,
        backend=backend,
        jobs=jobs,
        scheduler=o.scheduler,
        chunk_watchdog_s=o.chunk_watchdog_s,
        out=out,
        samples=samples,
        runner=runner,
        manifest_old=manifest_old,
        chunk_size=chunk_size,
        identity=identity,
        chunks=_chunks(n_runs, chunk_size),
        t_start=t_start,
        rows_sha=rows_sha,
        nominal=o.nominal,
        resume_hint=o.resume_hint,
    )


def _spec_with_budget(spec_path, o: CampaignOptions) -> Spec:
    """The campaign's spec, its base case carrying the run budget of the options."""
    check_spec_size(spec_path)
    spec = spec_path if isinstance(spec_path, Spec) else load_spec(spec_path, base=o.base)
    budget = parse_run_budget(o.run_budget)
    if budget:
        spec = dataclasses.replace(spec, base=spec.base.replace(**budget))
    return spec


def _check_jobs(jobs) -> int:
    """``--jobs`` as a count of workers (-1: all cores)."""
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or (jobs < 1 and jobs != -1):
        raise CampaignError(f"--jobs: expected a positive integer (or -1: all cores), got {jobs!r}")
    return (os.cpu_count() or 1) if jobs == -1 else int(jobs)


def _check_watchdog(chunk_watchdog_s) -> None:
    if chunk_watchdog_s is not None and (
        isinstance(chunk_watchdog_s, bool)
        or not isinstance(chunk_watchdog_s, (int, float))
        or not chunk_watchdog_s > 0
        or not math.isfinite(chunk_watchdog_s)
    ):
        raise CampaignError(f"--chunk-watchdog: expected seconds > 0, got {chunk_watchdog_s!r}")


def _read_manifest_or_fail(out: Path) -> dict:
    try:
        return ds.read_manifest(out)
    except (OSError, ValueError) as exc:
        raise CampaignError(f"{out / ds.MANIFEST}: unreadable manifest: {exc}") from None


def _existing_manifest(out: Path, resume: bool) -> dict | None:
    """The manifest of the campaign in ``out`` (None: a new campaign); refuses what may not be touched."""
    if (out / ds.MANIFEST).exists():
        manifest_old = _read_manifest_or_fail(out)
        if not resume:
            raise CampaignError(
                f"{out}: already holds a campaign; pass --resume to continue it, or choose another --out"
            )
        return manifest_old
    if out.exists() and (not out.is_dir() or any(p.name != ds.LOCK for p in out.iterdir())):
        raise CampaignError(f"{out}: exists and is not a campaign (no {ds.MANIFEST}); choose another --out")
    return None


def _check_chunk_size(chunk_size, manifest_old: dict | None, n_runs: int) -> int:
    """``--chunk-size`` (default: the existing campaign's, else :func:`default_chunk_size`)."""
    if chunk_size is None:
        chunk_size = (manifest_old or {}).get("identity", {}).get("chunk_size") or default_chunk_size(n_runs)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise CampaignError(f"--chunk-size: expected a positive integer, got {chunk_size!r}")
    return int(chunk_size)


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
            return  # not a valid case on its own: each run's case is validated when it is built
        check_sizes(
            case, what=f"{spec.origin}: the drawn extremes ({', '.join(f'{k} = {v:g}' for k, v in worst.items())})"
        )


def _check_program(spec: Spec, runner: SimulatorRunner) -> None:
    """The nominal program every run flies must deploy the formation (:func:`mc.model.nominal.check_deploys`;
    :class:`mc.errors.NotDeployed`, exit 1, nothing written)."""
    from mc.model.nominal import check_deploys

    check_deploys(runner.program(), what=f"{spec.origin}: base case {spec.base.name!r}")
