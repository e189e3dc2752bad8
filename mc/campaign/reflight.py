"""Re-flights of chosen runs of a campaign at other integration tolerances (issue 31, part 6).

A failing run whose outcome depends on the integrator's relative tolerance is decided by numerical noise,
not by its inputs.  :func:`refly` flies runs of a campaign again with the campaign's own inputs and program
(:func:`mc.campaign.api.rerun`'s inputs, bit for bit) and only ``rtol`` replaced (atol unchanged), and
stores their summary rows in the campaign folder:

* ``<campaign>/reflights.parquet``: one row per (run_id, rtol): ``run_id``, ``rtol`` and every summary
  output of the output contract;
* ``<campaign>/reflights.json``: the tolerances, the run ids, the campaign's own rtol and why the runs were
  chosen.

The analysis layer reads them (mc.analysis.check: robust or boundary failures); this module never judges a
run against requirements (the layers rule: campaign below analysis), so the caller names the runs.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pandas as pd

from mc.paths import write_atomic_with

from . import dataset_store as ds
from .api import load_campaign_spec
from .dataset_store import REFLIGHTS_FILE, REFLIGHTS_META, read_reflights
from .execute import CampaignError, SimulatorRunner, run_one
from .sampling import case_for_run, sample

__all__ = [
    "REFLIGHTS_FILE",
    "REFLIGHTS_META",
    "DEFAULT_RTOLS",
    "reflight_case",
    "fly_at",
    "refly",
    "read_reflights",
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


def reflight_case(campaign_dir, run_id: int, rtol: float | None = None):
    """The Case of run ``run_id`` of a campaign (regenerated from its manifest), with ``rtol`` replaced.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.
    run_id : int
        The run.
    rtol : float, optional
        The relative tolerance to fly it at (None: its own).

    Returns
    -------
    (Case, Spec, dict)
        The case, the campaign's spec and its manifest.
    """
    man, spec = load_campaign_spec(campaign_dir)
    n_runs = man["n_runs"]
    if isinstance(run_id, bool) or not isinstance(run_id, int) or not 0 <= run_id < n_runs:
        raise CampaignError(f"{campaign_dir}: run {run_id!r}: expected a run id in 0..{n_runs - 1}")
    row = sample(spec, man["seed"], man["n"], man["design"]).iloc[run_id].to_dict()
    row["run_id"] = run_id
    case = case_for_run(spec, row)
    if rtol is not None:
        case = case.replace(rtol=_check_rtols([rtol])[0])
    return case, spec, man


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
    out = Path(campaign_dir)
    rtols = _check_rtols(rtols)
    ids = sorted({int(r) for r in run_ids})
    man, spec = load_campaign_spec(out)
    if any(not 0 <= r < man["n_runs"] for r in ids):
        raise CampaignError(f"{out}: run ids must be in 0..{man['n_runs'] - 1}")
    samples = sample(spec, man["seed"], man["n"], man["design"])
    runner = runner or SimulatorRunner(spec.base, history=False)
    rows = []
    t0 = time.perf_counter()
    for rtol in rtols:
        for rid in ids:
            row = samples.iloc[rid].to_dict()
            row["run_id"] = rid
            case = case_for_run(spec, row).replace(rtol=rtol)
            rec, _, _ = run_one(runner, case, rid, want_history=False)
            rows.append({"run_id": rid, "rtol": rtol, **rec})
            if log:
                log(f"[mc classify] run {rid} at rtol {rtol:g}: status {rec.get('status')}")
    cols = ["run_id", "rtol"] + [c for c in pd.DataFrame(rows[:1]).columns if c not in ("run_id", "rtol")]
    df = pd.DataFrame(rows, columns=cols if rows else ["run_id", "rtol"])
    df = df.sort_values(["run_id", "rtol"], kind="stable").reset_index(drop=True)
    base = case_for_run(spec, {**samples.iloc[0].to_dict(), "run_id": 0}) if len(samples) else None
    meta = dict(
        rtols=list(rtols),
        campaign_rtol=float(base.rtol) if base is not None else None,
        run_ids=ids,
        wall_s=time.perf_counter() - t0,
    )
    return df, meta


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
