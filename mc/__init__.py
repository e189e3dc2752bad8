"""tether-mc: Monte Carlo dispersion pipeline for a rotating triangular tethered formation.

Physics after Zabolotnov & Chen, Izvestiya RAN. Theory and Control Systems, 2023, No 2, pp. 44-59.

The public API (everything else is internal; see README "From Python" and examples/quickstart.py):

    load_case(name_or_path)          a validated Case: built-in name (nominal, paper_table, ...) or TOML file
    run_case(case)                   fly one deployment (geocentric model) -> SimResult (.ok, .status, .summary, .history_frame())
    load_spec(path, base=None)       a validated dispersion spec (TOML) -> Spec
    run_campaign(spec, n, out_dir)   run (or resume) a Monte Carlo campaign into a dataset -> CampaignResult
    open_campaign(path)              read a campaign dataset -> Campaign (summary/histories as pandas or pyarrow)
    check(campaign_dir)              the requirements verdict with Clopper-Pearson bounds -> CheckResult
    make_report(campaign_dir, out)   the HTML report (envelopes, histograms, sensitivity, verdict) -> ReportResult

Errors: every user-facing error is an :class:`mc.errors.McError` (one line; ``exit_code`` from the
table :data:`mc.errors.EXIT_CODES`).

Importing :mod:`mc` is cheap: each name loads its layer on first use.
"""

from __future__ import annotations

from .version import __version__

__all__ = ["load_case", "run_case", "load_spec", "run_campaign", "open_campaign", "check", "make_report", "__version__"]


def __getattr__(name):  # lazy (PEP 562): ``import mc`` must not load numba, pandas or matplotlib
    if name == "load_case":
        from .model.case import load_case as obj
    elif name == "run_case":
        from .model.simulate import run_case as obj
    elif name == "load_spec":
        from .campaign.spec import load_spec as obj
    elif name == "run_campaign":
        from .campaign.run import run_campaign as obj
    elif name == "open_campaign":
        from .analysis.dataset_reader import open_campaign as obj
    elif name == "check":
        from .analysis.check import check as obj
    elif name == "make_report":
        from .analysis.report import make_report as obj
    else:
        raise AttributeError(f"module 'mc' has no attribute {name!r}")
    return obj


def __dir__():
    return sorted(set(globals()) | set(__all__))
