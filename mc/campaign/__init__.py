"""Monte Carlo campaigns: dispersion specs, sampling designs, chunked execution, parquet datasets.

    from mc.campaign import run_campaign, rerun
    res = run_campaign("dispersions/default.toml", n=500, out_dir="runs/default", jobs=2)
    df = res.summary()                 # one row per run, sorted by run_id
    row, out = rerun("runs/default", 17)

See docs in :mod:`mc.campaign.spec` (TOML syntax), :mod:`mc.campaign.sampling` (designs and the
reproducibility contract) and :mod:`mc.campaign.dataset_store` (on-disk layout).
"""

from .plan import CampaignOptions, default_chunk_size
from .rerun import compare_rerun, spec_from_manifest, rerun
from .run import CampaignResult, run_campaign
from .dataset_store import read_histories, read_manifest, read_summary
from .execute import CampaignError, HistoryPolicy, parse_history
from .sampling import case_for_run, n_runs, sample, unit_design
from .spec import Spec, SpecError, load_spec, parse_spec
from .types import RunOutput

__all__ = [
    "run_campaign",
    "CampaignOptions",
    "rerun",
    "compare_rerun",
    "default_chunk_size",
    "spec_from_manifest",
    "read_summary",
    "read_histories",
    "read_manifest",
    "CampaignError",
    "HistoryPolicy",
    "parse_history",
    "case_for_run",
    "n_runs",
    "sample",
    "unit_design",
    "Spec",
    "SpecError",
    "load_spec",
    "parse_spec",
    "CampaignResult",
    "RunOutput",
]
