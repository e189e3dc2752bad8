"""Data types shared by the campaign modules: the runner's output contract and campaign results.

A *runner* is any callable ``runner(case: Case) -> RunOutput``; the real one is
:func:`mc.model.simulate.run_case`.  The campaign accepts any object with ``.summary`` and
``.history`` attributes of the shape documented on :class:`RunOutput`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = [
    "RunOutput", "CampaignResult", "Runner",
    "STATUS_OK", "STATUS_EXCEPTION", "STATUS_INVALID_CASE", "STATUS_OVER_BUDGET", "STATUS_BAD_OUTPUT",
    "CAMPAIGN_STATUS", "SUMMARY_KEYS", "HISTORY_KEYS", "OUTPUT_UNITS", "NONDETERMINISTIC_COLUMNS",
]

# --- campaign-level status codes (the simulator uses 0 = ok and its own codes 1..99) ------------
STATUS_OK = 0
STATUS_EXCEPTION = 100      # the runner raised; fail_reason = the exception's one-line text
STATUS_INVALID_CASE = 101   # the drawn parameters do not make a valid Case (should not happen: spec checks)
STATUS_OVER_BUDGET = 102    # the run took longer than the per-run wall-clock budget (checked after the run)
STATUS_BAD_OUTPUT = 103     # the runner returned something that breaks the RunOutput contract
CAMPAIGN_STATUS = {STATUS_EXCEPTION: "exception", STATUS_INVALID_CASE: "invalid_case",
                   STATUS_OVER_BUDGET: "over_budget", STATUS_BAD_OUTPUT: "bad_output"}

# --- the runner's summary contract: key -> (arrow type name, SI unit) ---------------------------
SUMMARY_KEYS: dict[str, tuple[str, str]] = {
    "omega_final": ("float64", "1/s"),
    "omega_final_rel": ("float64", "-"),
    "side_final_1": ("float64", "m"),
    "side_final_2": ("float64", "m"),
    "side_final_3": ("float64", "m"),
    "alpha_max_deg": ("float64", "deg"),
    "alpha_prev_dev_max_deg": ("float64", "deg"),
    "alpha_max_all_deg": ("float64", "deg"),
    "alpha_prev_dev_max_all_deg": ("float64", "deg"),
    "tension_max_N": ("float64", "N"),
    "tension_min_after_deploy_N": ("float64", "N"),
    "slack_events_after_deploy": ("int64", "count"),
    "dist_min_m": ("float64", "m"),
    "formed": ("bool", "-"),
    "steps": ("int64", "count"),
    "rejected": ("int64", "count"),
    "rhs_evals": ("int64", "count"),
    "wall_s": ("float64", "s"),
}
"""Required scalar outputs (besides status and fail_reason).  Extra keys go to ``extra_json``."""

HISTORY_KEYS: tuple[str, ...] = ("t", "alpha_1", "alpha_2", "alpha_3", "alpha_prev_1", "alpha_prev_2",
                                 "alpha_prev_3", "T_1", "T_2", "T_3", "L_1", "L_2", "L_3", "omega")
HISTORY_UNITS = {"run_id": "-", "t": "s", "omega": "1/s",
                 **{f"alpha_{i}": "deg" for i in (1, 2, 3)}, **{f"alpha_prev_{i}": "deg" for i in (1, 2, 3)},
                 **{f"T_{i}": "N" for i in (1, 2, 3)}, **{f"L_{i}": "m" for i in (1, 2, 3)}}

OUTPUT_UNITS = {"run_id": "-", "seed": "-", "status": "-", "fail_reason": "-", "extra_json": "-",
                **{k: u for k, (_, u) in SUMMARY_KEYS.items()}}

NONDETERMINISTIC_COLUMNS = ("wall_s",)
"""Summary columns that legitimately differ between two executions of the same run."""

Runner = Callable[[Any], Any]


@dataclass
class RunOutput:
    """What a runner returns for one case.

    summary: scalar outputs, at least ``status`` (int, 0 = ok), ``fail_reason`` (str, '' if ok) and
             the keys of :data:`SUMMARY_KEYS`.
    history: equal-length float arrays on a common time grid, keys :data:`HISTORY_KEYS`.
    """
    summary: dict[str, Any]
    history: dict[str, np.ndarray] = field(default_factory=dict)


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

    @property
    def complete(self) -> bool:
        return self.n_done == self.n_runs

    def summary(self):
        from .dataset import read_summary
        return read_summary(self.out_dir)

    def histories(self, run_ids=None):
        from .dataset import read_histories
        return read_histories(self.out_dir, run_ids)
