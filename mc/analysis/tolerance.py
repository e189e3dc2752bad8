"""Robust or boundary: do a campaign's failing runs still fail at tighter integration tolerances?

``mc classify CAMPAIGN`` (the campaign layer, mc.campaign.reflight) flies the failing runs again at two
tighter relative tolerances and stores their summary rows in the campaign folder.  This module judges those
rows against the same requirements (it never runs the simulator):

* **robust**: the run fails at the campaign's tolerance and at every re-flown one;
* **boundary**: it passes at one of them at least: whether it fails is decided by the tolerance, i.e. by
  numerical noise at a sensitive boundary (the stick-slip stall's onset, docs/STATISTICS.md "Limit state");
* **unclassified**: failing runs without re-flights (the campaign changed after ``mc classify``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .requirements import Requirements

__all__ = ["Classification", "classify_failures", "load_classification"]


@dataclass(frozen=True)
class Classification:
    """The failing runs of a campaign split by whether they fail at every re-flown tolerance."""

    rtols: tuple[float, ...]
    campaign_rtol: float | None
    robust: tuple[int, ...]
    boundary: tuple[int, ...]
    unclassified: tuple[int, ...] = ()
    passes_at: dict = field(default_factory=dict)  # boundary run -> the rtols at which it passes

    @property
    def n_robust(self) -> int:
        return len(self.robust)

    @property
    def n_boundary(self) -> int:
        return len(self.boundary)

    def text(self) -> str:
        """One line for the verdict and the report's first screen."""
        tol = ", ".join(f"{r:g}" for r in self.rtols)
        s = (
            f"tolerance: {self.n_robust} robust (fail at rtol {self.campaign_rtol:g} and at {tol}), "
            f"{self.n_boundary} boundary (pass at a tighter rtol: decided by the tolerance)"
        )
        if self.unclassified:
            s += f", {len(self.unclassified)} not re-flown (mc classify again)"
        return s

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(n_robust=self.n_robust, n_boundary=self.n_boundary, text=self.text())
        d["passes_at"] = {str(k): list(v) for k, v in self.passes_at.items()}
        return d


def classify_failures(failing_ids, reflights, meta: dict, reqs: Requirements) -> Classification:
    """Split ``failing_ids`` into robust and boundary failures from their re-flight rows.

    Parameters
    ----------
    failing_ids : iterable of int
        The runs failing overall at the campaign's tolerance.
    reflights : pandas.DataFrame
        ``reflights.parquet`` rows: run_id, rtol and the summary outputs.
    meta : dict
        ``reflights.json`` (rtols, campaign_rtol).
    reqs : Requirements
        The criteria the verdict used.

    Returns
    -------
    Classification
        The robust failures (failing at every re-flown tolerance), the boundary ones (passing at one, with
        the tolerances at which they pass) and the runs not re-flown.
    """
    from .dataset_reader import derived_columns

    rtols = tuple(float(r) for r in meta.get("rtols", ()))
    df = derived_columns(reflights.reset_index(drop=True))
    fail = np.zeros(len(df), bool)
    for c in reqs.criteria:
        fail |= ~c.passes(df)
    robust, boundary, unclassified, passes_at = [], [], [], {}
    for rid in sorted(int(r) for r in failing_ids):
        sel = df["run_id"].to_numpy() == rid
        have = {float(r) for r in df["rtol"][sel]}
        if not rtols or not all(r in have for r in rtols):
            unclassified.append(rid)
            continue
        ok_at = tuple(float(r) for r, f in zip(df["rtol"][sel], fail[sel]) if not f)
        if ok_at:
            boundary.append(rid)
            passes_at[rid] = tuple(sorted(set(ok_at), reverse=True))
        else:
            robust.append(rid)
    return Classification(
        rtols=rtols,
        campaign_rtol=meta.get("campaign_rtol"),
        robust=tuple(robust),
        boundary=tuple(boundary),
        unclassified=tuple(unclassified),
        passes_at=passes_at,
    )


def load_classification(campaign_dir, failing_ids, reqs: Requirements) -> Classification | None:
    """The classification of a campaign's failing runs from its re-flights (``mc classify``).

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.
    failing_ids : iterable of int
        The runs failing overall.
    reqs : Requirements
        The criteria the verdict used.

    Returns
    -------
    Classification or None
        None when the campaign has no re-flights.
    """
    from mc.campaign.dataset_store import read_reflights

    rows, meta = read_reflights(campaign_dir)
    if rows is None:
        return None
    return classify_failures(failing_ids, rows, meta, reqs)
