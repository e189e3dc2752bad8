"""Data types shared by the campaign modules: the runner's output contract and campaign results.

A *runner* is any callable ``runner(case: Case) -> RunOutput`` (:data:`Runner`); the default one,
:class:`mc.campaign.execute.SimulatorRunner`, flies every case on the base case's nominal program.  The
campaign accepts any object with ``.summary`` and ``.history`` attributes of the shape documented on
:class:`RunOutput`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from mc.outputs import HISTORY, SUMMARY

__all__ = [
    "RunOutput",
    "Runner",
    "SUMMARY_KEYS",
    "HISTORY_KEYS",
    "OUTPUT_UNITS",
    "NONDETERMINISTIC_COLUMNS",
]

# --- the runner's summary contract: derived from the one output contract (mc/outputs.py) -------
SUMMARY_KEYS: dict[str, tuple[str, str]] = {o.name: (o.dtype, o.unit) for o in SUMMARY if o.group != "meta"}
"""Required scalar outputs (besides status and fail_reason): name -> (Arrow type name, SI unit).
Keys a runner returns beyond the contract (test hooks such as the fake runner's case_json) go to
``extra_json``; model outputs never do."""

HISTORY_KEYS: tuple[str, ...] = tuple(o.name for o in HISTORY)
HISTORY_UNITS = {"run_id": "-", **{o.name: o.unit for o in HISTORY}}

OUTPUT_UNITS = {"run_id": "-", "seed": "-", "extra_json": "-", **{o.name: o.unit for o in SUMMARY}}

NONDETERMINISTIC_COLUMNS = ("wall_s",)
"""Summary columns that legitimately differ between two executions of the same run."""

Runner = Callable[[Any], Any]
"""The one runner concept: ``runner(case) -> RunOutput``, picklable (it travels to the workers).  The
campaign also flies the undispersed base case with it once, and stores that run as the dataset's
nominal (see :mod:`mc.campaign.dataset_store`)."""


@dataclass
class RunOutput:
    """What a runner returns for one case.

    summary: scalar outputs, at least ``status`` (int, 0 = ok), ``fail_reason`` (str, '' if ok) and
             the keys of :data:`SUMMARY_KEYS`.
    history: equal-length float arrays on a common time grid, keys :data:`HISTORY_KEYS`.
    """

    summary: dict[str, Any]
    history: dict[str, np.ndarray] = field(default_factory=dict)
