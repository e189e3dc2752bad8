"""Post-processing of a Monte Carlo campaign: requirements verdict, envelopes, plots,
sensitivity and the HTML report (the analysis layer: reads the campaign's dataset).

The campaign directory (``runs/<name>/``) is read as written by :mod:`mc.campaign`:
``manifest.json``, ``summary/part-*.parquet`` (one row per run) and
``histories/part-*.parquet`` (long table: run_id, t, channels).  Histories are only ever
streamed (see :mod:`mc.analysis.envelopes`).
"""
from __future__ import annotations

__all__ = ["check", "load_requirements", "compute_envelopes", "make_report", "sensitivity"]


def __getattr__(name):  # lazy: keep ``import mc.analysis`` cheap (no matplotlib/SALib)
    if name == "check":
        from .check import check
        return check
    if name == "load_requirements":
        from .requirements import load_requirements
        return load_requirements
    if name == "compute_envelopes":
        from .envelopes import compute_envelopes
        return compute_envelopes
    if name == "make_report":
        from .html import make_report
        return make_report
    if name == "sensitivity":
        from .sensitivity import sensitivity
        return sensitivity
    raise AttributeError(name)
