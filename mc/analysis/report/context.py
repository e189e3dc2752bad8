"""What the stages and sections of one report share: the options of :func:`~mc.analysis.report.build.make_report`,
the report being made (:class:`ReportContext`), its figures and its result."""

from __future__ import annotations

import dataclasses
import errno
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..check import CheckResult
from ..dataset_reader import Campaign
from ..requirements import Requirements


@dataclass
class ReportResult:
    index: Path
    images: list[str]
    check: CheckResult
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0


WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO)
"""OS errors of writing a file that no report can be made despite (full or read-only disk)."""


@dataclass(frozen=True)
class ReportOptions:
    """How a report is made: every option of :func:`~mc.analysis.report.build.make_report` but its folders.

    Parameters
    ----------
    nominal : str or Path, optional
        A nominal history parquet (run_id -1) to overlay (default: the campaign's ``nominal.parquet``).
    max_failure_rate : float, optional
        Allowed failure rate of the verdict (0..1); default the requirements' [acceptance] (mc.check).
    confidence : float, optional
        Confidence of the verdict's Clopper-Pearson bound and of the intervals (0..1); the same default.
    success : float, optional
        The level as a success probability (1 - max_failure_rate).
    n_boot : int, optional
        Bootstrap resamples of the sensitivity intervals (default 200).
    memory_budget_mb : float
        Memory budget of the streamed envelopes in MiB.
    n_worst : int
        Rows of the worst-runs table.
    campaign_arg : str, optional
        The campaign as the user named it, for the printed ``mc rerun`` commands (default ``campaign_dir``).
    log : callable, optional
        ``log(str)`` for progress lines (default: the module's logger, level INFO).
    allow_incomplete : bool
        Judge an incomplete campaign on the runs done (without it such a verdict is never PASS).
    """

    nominal: Any = None
    max_failure_rate: float | None = None
    confidence: float | None = None
    success: float | None = None
    n_boot: int | None = None
    memory_budget_mb: float = 512.0
    n_worst: int = 10
    campaign_arg: str | None = None
    log: Any = None
    allow_incomplete: bool = False


def report_options(options: ReportOptions | None, option_kw: dict) -> ReportOptions:
    """``options`` (default: all defaults) with the keyword arguments of ``make_report`` applied.

    Parameters
    ----------
    options : ReportOptions or None
        The options passed as one bundle.
    option_kw : dict
        Keyword arguments named as fields of :class:`ReportOptions`; they override ``options``.

    Returns
    -------
    ReportOptions
        The options of the report.

    Raises
    ------
    TypeError
        A keyword that is no field, or ``options`` of another type (as Python does for a bad keyword).
    """
    names = {f.name for f in dataclasses.fields(ReportOptions)}
    for k in option_kw:
        if k not in names:
            raise TypeError(f"make_report() got an unexpected keyword argument {k!r}")
    if options is None:
        options = ReportOptions()
    elif not isinstance(options, ReportOptions):
        raise TypeError(f"make_report(): options must be a ReportOptions, got {type(options).__name__}")
    return dataclasses.replace(options, **option_kw) if option_kw else options


@dataclass(frozen=True)
class ReportContext:
    """What every section of one report reads; ``notes`` grows as sections fail or say something."""

    camp: Campaign
    reqs: Requirements
    res: CheckResult
    stage: Path  # where the files are written
    out: Path  # their final folder
    arg: str  # the campaign as named in the rerun commands
    max_failure_rate: float
    confidence: float
    n_boot: int
    notes: list
    spec: Any = None
    units: dict = field(default_factory=dict)

    def figs(self, what: str, fn, *a, **kw) -> list:
        """``fn(*a, **kw)``, the figures it drew; one broken figure must not lose the whole report."""
        from .. import plots

        try:
            return fn(*a, **kw)
        except OSError as exc:
            if exc.errno in WRITE_ERRNOS:  # the disk, not the figure: no report with figures missing
                raise
            self.notes.append(f"figure {what} failed: {type(exc).__name__}: {exc}".splitlines()[0])
            plots.plt.close("all")
            return []
        except Exception as exc:  # noqa: BLE001
            self.notes.append(f"figure {what} failed: {type(exc).__name__}: {exc}".splitlines()[0])
            plots.plt.close("all")
            return []


@dataclass
class ReportFigures:
    """The report's figures (lists of (file, caption)) and what was found drawing them."""

    env: list
    hist: list
    inputs: list
    effects: list
    flat: list  # outputs with one value in every run (no histogram)
    drv: Any = None  # drivers (None: not computed)
    drivers: list = field(default_factory=list)
    sens: list = field(default_factory=list)
    scatter: list = field(default_factory=list)

    @property
    def prcc_ok(self) -> bool:
        return self.drv.prcc_ok if self.drv is not None else True

    def images(self) -> list:
        return [
            f for f, _ in self.env + self.hist + self.inputs + self.effects + self.drivers + self.sens + self.scatter
        ]
