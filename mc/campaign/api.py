"""Python API of the campaign layer: :func:`run_campaign` and :func:`rerun`, in one import.

The code lives one idea per file, and this module re-exports it under the names users, tests and the
CLI import from ``mc.campaign.api``:

* :mod:`mc.campaign.plan`: :class:`CampaignOptions`, :func:`plan_campaign` -> a frozen
  :class:`CampaignPlan` (every check before anything is written), :func:`parse_run_budget`,
  :func:`default_chunk_size`, :func:`check_spec_size`;
* :mod:`mc.campaign.writing`: the dataset written under the folder's lock (manifest, chunks, the nominal
  flight);
* :mod:`mc.campaign.run`: :func:`run_campaign` (run or resume) and :class:`CampaignResult`;
* :mod:`mc.campaign.rerun`: :func:`rerun`, :func:`compare_rerun`, :func:`spec_from_manifest`,
  :func:`rerun_stack_differences`.
"""

from __future__ import annotations

from .plan import (
    MAX_SPEC_BYTES,
    CampaignOptions,
    CampaignPlan,
    check_spec_size,
    default_chunk_size,
    parse_run_budget,
    plan_campaign,
)
from .rerun import compare_rerun, spec_from_manifest, rerun, rerun_stack_differences
from .run import CampaignResult, run_campaign
from .writing import PAPER_CASE

__all__ = [
    "run_campaign",
    "CampaignOptions",
    "CampaignPlan",
    "plan_campaign",
    "CampaignResult",
    "rerun",
    "default_chunk_size",
    "compare_rerun",
    "spec_from_manifest",
    "parse_run_budget",
    "check_spec_size",
    "rerun_stack_differences",
    "MAX_SPEC_BYTES",
    "PAPER_CASE",
]
