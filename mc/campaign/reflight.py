"""Re-flights of chosen runs of a campaign with some case fields replaced (issue 31 part 6, issue 27 part 4).

One mechanism, :func:`fly_runs`: runs of a campaign flown again with the campaign's own inputs and program
(:func:`mc.campaign.api.rerun`'s inputs, bit for bit: common random numbers) and only the named case fields
replaced, once per *variant* (a dict of fields), fault-isolated, on ``jobs`` workers.  Two uses store their
rows in the campaign folder (atomically, under its lock, never touching another file):

* :func:`refly` (``mc classify``): the failing runs at tighter tolerances, ``rtol`` replaced (atol unchanged).
  A failing run whose outcome depends on the tolerance is decided by numerical noise, not by its inputs.
  ``<campaign>/reflights.parquet``: one row per (run_id, rtol); ``reflights.json``: the tolerances, the run
  ids, the campaign's own rtol and why the runs were chosen.
* :func:`refly_fidelity` (``mc fidelity``): the failing runs and a random sample of the passing ones with a
  higher-fidelity model (``tether_nodes=8``: tethers with mass, docs/MODEL.md D20).
  Each run is flown twice, as it is (the paired reference, by this code) and with the fields replaced.
  ``<campaign>/fidelity.parquet``: two rows per run (run_id, variant, the summary outputs); ``fidelity.json``: the
  overrides, the runs of each stratum (failing: all; passing: the sample, its seed and the count it was
  drawn from) and the wall time.

The analysis layer reads them (mc.analysis.tolerance, mc.analysis.fidelity); this module never judges a run
against requirements (the layers rule: campaign below analysis), so the caller names the runs.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pandas as pd

from mc.paths import write_atomic_with

from . import dataset_store as ds
from .api import spec_from_manifest
from .dataset_store import (
    FIDELITY_FILE,
    FIDELITY_META,
    FIDELITY_VARIANT,
    FIDELITY_VARIANTS,
    REFLIGHTS_FILE,
    REFLIGHTS_META,
    read_fidelity,
    read_reflights,
)
from .execute import CampaignError, SimulatorRunner, run_one
from .rerun import campaign_samples, with_case_sets
from .sampling import case_for_run

__all__ = [
    "REFLIGHTS_FILE",
    "REFLIGHTS_META",
    "DEFAULT_RTOLS",
    "reflight_case",
    "fly_at",
    "fly_runs",
    "refly",
    "read_reflights",
    "FIDELITY_FILE",
    "FIDELITY_META",
    "choose_sample",
    "refly_fidelity",
    "FIDELITY_VARIANT",
    "FIDELITY_VARIANTS",
    "read_fidelity",
]

DEFAULT_RTOLS = (1e-9, 1e-11)
"""The two tighter tolerances of the robust / boundary classification: 100x and 10^4x below the default
rtol 1e-7 (the case field ``rtol``; atol stays the campaign's)."""


def _check_rtols(rtols) -> tuple[float, ...]:
    out = []
    for r in rtols:
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not (0 < r < 1) or not math.isfinite(r):
            raise CampaignError(f"--rtol: expected numbers in (0, 1), got {r!r}")
        out.append(float(r))
    if not out:
        raise CampaignError("--rtol: give at least one tolerance")
    return tuple(out)


def reflight_case(campaign_dir, run_id: int, rtol: float | None = None, sets: dict | None = None):
    """The Case of run ``run_id`` of a campaign (regenerated from its manifest), with ``rtol`` (and the
    fields of ``sets``) replaced.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.
    run_id : int
        The run.
    rtol : float, optional
        The relative tolerance to fly it at (None: its own).
    sets : dict, optional
        Other case fields replaced (:func:`mc.campaign.rerun.parse_case_sets`).

    Returns
    -------
    (Case, Spec, dict)
        The case, the campaign's spec and its manifest.
    """
    man, spec = spec_from_manifest(campaign_dir)
    n_runs = man["n_runs"]
    if isinstance(run_id, bool) or not isinstance(run_id, int) or not 0 <= run_id < n_runs:
        raise CampaignError(f"{campaign_dir}: run {run_id!r}: expected a run id in 0..{n_runs - 1}")
    row = campaign_samples(campaign_dir, man, spec).iloc[run_id].to_dict()
    row["run_id"] = run_id
    case = with_case_sets(case_for_run(spec, row), sets)
    if rtol is not None:
        case = case.replace(rtol=_check_rtols([rtol])[0])
    return case, spec, man


def _fly(runner, case, rid: int) -> dict:
    rec, _, _ = run_one(runner, case, rid, want_history=False)
    return rec


def fly_runs(campaign_dir, run_ids, variants, *, runner=None, jobs: int = 1, log=None) -> tuple[list[dict], dict]:
    """Fly runs of a campaign again, once per variant of replaced case fields (nothing written).

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.
    run_ids : iterable of int
        The runs (duplicates dropped, flown in increasing order).
    variants : sequence of dict
        ``{field: value}`` per variant (validated: :func:`mc.campaign.rerun.parse_case_sets`); every run is
        flown with each.
    runner : callable, optional
        ``runner(Case) -> RunOutput`` (default: the simulator against the campaign's nominal program, no
        histories).  Must be picklable when ``jobs != 1``.
    jobs : int
        Parallel workers (joblib loky processes; 1: in this process; -1: all cores).
    log : callable, optional
        ``log(str)``: one line per flight.

    Returns
    -------
    tuple of (list of dict, dict)
        One record per (variant, run) in that order: ``variant`` (its index), ``run_id`` and the summary
        outputs (fault-isolated: a crashing run is a record with status 100); and the meta (run_ids,
        campaign_rtol, wall_s).

    Raises
    ------
    CampaignError
        A run id outside the campaign.
    """
    out = Path(campaign_dir)
    ids = sorted({int(r) for r in run_ids})
    man, spec = spec_from_manifest(out)
    if any(not 0 <= r < man["n_runs"] for r in ids):
        raise CampaignError(f"{out}: run ids must be in 0..{man['n_runs'] - 1}")
    samples = campaign_samples(out, man, spec)
    runner = runner or SimulatorRunner(spec.base, history=False)
    jobs_ = _check_jobs(jobs)
    t0 = time.perf_counter()
    todo = []
    for v, sets in enumerate(variants):
        for rid in ids:
            row = samples.iloc[rid].to_dict()
            row["run_id"] = rid
            todo.append((v, rid, with_case_sets(case_for_run(spec, row), sets)))
    if jobs_ == 1 or len(todo) < 2:
        recs = (_fly(runner, case, rid) for _, rid, case in todo)
    else:
        from joblib import Parallel, delayed

        par = Parallel(n_jobs=jobs_, backend="loky", batch_size=1, return_as="generator")  # in order, as they come
        recs = par(delayed(_fly)(runner, c, r) for _, r, c in todo)
    rows = []
    for (v, rid, _), rec in zip(todo, recs):
        rows.append({"variant": v, "run_id": rid, **rec})
        if log:
            log(f"run {rid} with {_sets_text(variants[v])}: status {rec.get('status')} ({len(rows)}/{len(todo)})")
    base = case_for_run(spec, {**samples.iloc[0].to_dict(), "run_id": 0}) if len(samples) else None
    meta = dict(
        run_ids=ids, campaign_rtol=float(base.rtol) if base is not None else None, wall_s=time.perf_counter() - t0
    )
    return rows, meta


def _check_jobs(jobs) -> int:
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs == 0 or jobs < -1:
        raise CampaignError(f"--jobs: expected a positive number of workers or -1 (all cores), got {jobs!r}")
    return jobs


def _sets_text(sets: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in sets.items()) or "its own case"


def fly_at(campaign_dir, run_ids, rtols=DEFAULT_RTOLS, *, runner=None, log=None) -> tuple[pd.DataFrame, dict]:
    """Fly runs of a campaign at each of ``rtols`` (nothing written), as :func:`refly` stores them.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.
    run_ids : iterable of int
        The runs.
    rtols : sequence of float
        Relative tolerances, each in (0, 1).
    runner : callable, optional
        ``runner(Case) -> RunOutput`` (default: the simulator against the campaign's nominal program).
        Flown by :func:`fly_runs`.
    log : callable, optional
        ``log(str)`` for one line per flight.

    Returns
    -------
    tuple of (pandas.DataFrame, dict)
        One row per (run_id, rtol), sorted: ``run_id``, ``rtol`` and the summary outputs (fault-isolated:
        a crashing run is a row with status 100); and the meta (rtols, campaign_rtol, run_ids, wall_s).

    Raises
    ------
    CampaignError
        A run id outside the campaign, or a tolerance outside (0, 1).
    """
    rtols = _check_rtols(rtols)
    recs, meta = fly_runs(campaign_dir, run_ids, [{"rtol": r} for r in rtols], runner=runner, log=log)
    rows = [{"run_id": r["run_id"], "rtol": rtols[r["variant"]], **_outputs(r)} for r in recs]
    cols = ["run_id", "rtol"] + [c for c in pd.DataFrame(rows[:1]).columns if c not in ("run_id", "rtol")]
    df = pd.DataFrame(rows, columns=cols if rows else ["run_id", "rtol"])
    df = df.sort_values(["run_id", "rtol"], kind="stable").reset_index(drop=True)
    return df, dict(rtols=list(rtols), **meta)


def _outputs(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if k not in ("variant", "run_id")}


def refly(campaign_dir, run_ids, rtols=DEFAULT_RTOLS, *, runner=None, reason: str = "", log=None) -> pd.DataFrame:
    """Fly runs of a campaign again at each of ``rtols`` and store the rows in the campaign folder.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder (its lock is held while the files are written).
    run_ids : iterable of int
        The runs to fly again (e.g. the failing runs, chosen by the caller from a verdict).
    rtols : sequence of float
        Relative tolerances (default :data:`DEFAULT_RTOLS`).
    runner : callable, optional
        ``runner(Case) -> RunOutput`` (default the campaign's :class:`SimulatorRunner`, no histories).
    reason : str
        Why these runs (recorded in ``reflights.json``).
    log : callable, optional
        ``log(str)`` per flown run.

    Returns
    -------
    pandas.DataFrame
        One row per (run_id, rtol), sorted: ``run_id``, ``rtol`` and the summary outputs.
    """
    out = Path(campaign_dir)
    with ds.campaign_lock(out, "mc classify"):  # taken first: a campaign still being written is refused at once
        df, meta = fly_at(out, run_ids, rtols, runner=runner, log=log)
        meta["reason"] = reason
        write_atomic_with(out / REFLIGHTS_FILE, lambda tmp: df.to_parquet(tmp, index=False))
        write_atomic_with(out / REFLIGHTS_META, lambda tmp: Path(tmp).write_text(json.dumps(meta, indent=1) + "\n"))
    return df


def choose_sample(ids, k, seed: int) -> list[int]:
    """A random sample of ``k`` of ``ids`` without replacement (all of them when ``k`` is None or >= their
    count), reproducible from ``seed``.

    Parameters
    ----------
    ids : iterable of int
        The runs to draw from (e.g. the passing runs).
    k : int or None
        How many (None: all).
    seed : int
        The seed of :func:`numpy.random.default_rng`.

    Returns
    -------
    list of int
        The drawn run ids, sorted.
    """
    import numpy as np

    if k is not None and (isinstance(k, bool) or not isinstance(k, int) or k < 0):
        raise CampaignError(f"--passing: expected a count >= 0 or 'all', got {k!r}")
    pool = np.array(sorted({int(i) for i in ids}), dtype=np.int64)
    if k is None or k >= len(pool):
        return pool.tolist()
    return sorted(np.random.default_rng(seed).choice(pool, size=k, replace=False).tolist())


def refly_fidelity(campaign_dir, strata: dict, sets: dict, *, runner=None, jobs: int = 1, info=None, log=None):
    """Fly the chosen runs of a campaign again with the case fields ``sets`` replaced; store the rows.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder (its lock is held while the files are written; nothing else is touched).
    strata : dict
        ``{"failing": [ids], "passing": [ids]}``: the runs, by stratum (the caller judged them).
    sets : dict
        ``{field: value}`` (:func:`mc.campaign.rerun.parse_case_sets`), e.g. ``{"tether_nodes": 8}``.
    runner : callable, optional
        ``runner(Case) -> RunOutput`` (default the campaign's :class:`SimulatorRunner`, no histories).
    jobs : int
        Parallel workers (see :func:`fly_runs`).
    info : dict, optional
        More meta recorded in ``fidelity.json`` (the requirements, the passing count sampled from, seed).
    log : callable, optional
        ``log(str)`` per flown run.

    Returns
    -------
    pandas.DataFrame
        Two rows per run, sorted by run_id: ``run_id``, :data:`FIDELITY_VARIANT` (the run's own case flown again,
        then with ``sets``) and the summary outputs.
    """
    if not sets:
        raise CampaignError("--set: name at least one case field to change (e.g. --set tether_nodes=8)")
    out = Path(campaign_dir)
    ids = sorted({int(i) for s in strata.values() for i in s})
    with ds.campaign_lock(out, "mc fidelity"):  # taken first: a campaign still being written is refused at once
        recs, meta = fly_runs(out, ids, [{}, sets], runner=runner, jobs=jobs, log=log)
        rows = [{"run_id": r["run_id"], FIDELITY_VARIANT: FIDELITY_VARIANTS[r["variant"]], **_outputs(r)} for r in recs]
        df = pd.DataFrame(rows) if rows else pd.DataFrame({"run_id": pd.Series(dtype="int64")})
        df = df.sort_values(["run_id", FIDELITY_VARIANT], kind="stable").reset_index(drop=True)
        meta.update(
            sets=dict(sets), strata={k: sorted(int(i) for i in v) for k, v in strata.items()}, jobs=jobs, **(info or {})
        )
        write_atomic_with(out / FIDELITY_FILE, lambda tmp: df.to_parquet(tmp, index=False))
        write_atomic_with(out / FIDELITY_META, lambda tmp: Path(tmp).write_text(json.dumps(meta, indent=1) + "\n"))
    return df
