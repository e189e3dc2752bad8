"""``mc report CAMPAIGN --out reports/NAME``: a self-contained index.html (inline CSS, no external
resources, no scripts) with its PNG figures beside it.

The report lives in :mod:`mc.analysis.report`, one module per section; this module keeps the import
path of its public names.
"""

from .report import REPORT_MANIFEST, ReportOptions, ReportResult, make_report, worst_runs

__all__ = ["ReportResult", "ReportOptions", "make_report", "worst_runs", "REPORT_MANIFEST"]
