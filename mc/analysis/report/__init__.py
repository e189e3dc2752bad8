"""``mc report``: the HTML report of a campaign, one module per section and the page that joins them.

* :mod:`.build`: :func:`make_report` (the owned --out folder, the stages, the figures) and
  :class:`ReportResult`;
* :mod:`.page`: the page's head, body and tail; :mod:`.style`: the style sheet, the sections in order,
  the figure markup;
* the sections: :mod:`.verdict` (the first screen and the verdict details), :mod:`.worst` (the worst
  runs), :mod:`.inputs` (the dispersions), :mod:`.drivers` (what drives the results),
  :mod:`.sensitivity` (the indices), :mod:`.statistics` (design, seed, convergence), :mod:`.reels`
  (reel demand), :mod:`.provenance` (the appendix).

The numbers in the cells are formatted by :mod:`mc.analysis.fmt`.
"""

from .build import REPORT_MANIFEST, make_report
from .context import ReportOptions, ReportResult
from .worst import worst_runs

__all__ = ["ReportResult", "ReportOptions", "make_report", "worst_runs", "REPORT_MANIFEST"]
