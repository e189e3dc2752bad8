"""What the stages and sections of one report share: the options of :func:`~mc.analysis.report.build.make_report`,
the report being made (:class:`ReportContext`), its figures and its result."""

from __future__ import annotations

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
class ReportArgs:
    """The keyword options of :func:`make_report` (see there)."""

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
