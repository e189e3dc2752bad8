"""A pass/fail criterion of the requirements: its test on the summary columns, its limit in words, and its
signed margin (the distance to the limit in units of the criterion's band, :data:`MARGIN_NORMALISATION`).

Read from the requirements file by :mod:`mc.analysis.requirements`.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass

import numpy as np
import pandas as pd

from mc.errors import InputError
from mc.outputs import SUMMARY_BY_NAME


__all__ = ["Criterion", "OPS", "REDUCES", "MARGIN_NORMALISATION"]


OPS = ("<=", ">=", "<", ">", "==", "!=", "within_rel", "within_abs")


REDUCES = ("all", "max", "min", "spread")


@dataclass(frozen=True)
class Criterion:
    name: str
    columns: tuple[str, ...]
    op: str
    value: float | bool
    reason: str
    tol: float | None = None
    reduce: str = "all"
    unit: str = ""
    value_ref: str | None = None  # parameter name (or case./nominal. quantity) the value came from
    scale: float | None = None  # one-sided margins: distance / scale (default |v|)
    terms: tuple = ()  # (Criterion, ...): the continuous measure of a pass/fail test (its [[check.margin]])

    # ------------------------------------------------------------------------------------
    @property
    def label(self) -> str:
        """Human form, e.g. ``side_final_1..3 within 1 % of 500 (L_d_m)``."""
        col = (
            self.columns[0]
            if len(self.columns) == 1
            else (f"{self.reduce}({', '.join(self.columns)})" if self.reduce != "all" else ", ".join(self.columns))
        )
        ref = f" ({self.value_ref})" if self.value_ref else ""
        v = value_text(self.value)
        if self.op == "within_rel":
            return f"{col} within {self.tol * 100:g} % of {v}{ref}"
        if self.op == "within_abs":
            return f"{col} within +-{value_text(self.tol)} of {v}{ref}"
        return f"{col} {self.op} {v}{ref}"

    def thresholds(self) -> list[float]:
        """Numbers to draw on a histogram of the criterion's value."""
        if isinstance(self.value, bool):
            return []
        v = float(self.value)
        if self.op == "within_rel":
            return [v - self.tol * abs(v), v + self.tol * abs(v)]
        if self.op == "within_abs":
            return [v - self.tol, v + self.tol]
        return [v]

    def values(self, df: pd.DataFrame) -> np.ndarray:
        """Per-run values (n,) for reduce != 'all', else (n, len(columns))."""
        arr = np.column_stack([_as_float(df[c]) for c in self.columns])
        if self.reduce == "all":
            return arr
        with np.errstate(invalid="ignore", divide="ignore"):
            if self.reduce == "max":
                return arr.max(axis=1)
            if self.reduce == "min":
                return arr.min(axis=1)
            return arr.max(axis=1) / arr.min(axis=1) - 1.0  # spread

    def passes(self, df: pd.DataFrame) -> np.ndarray:
        """Boolean (n,): run satisfies the criterion (status == 0 and every value finite and true)."""
        missing = [c for c in self.columns if c not in df]
        if missing:
            raise InputError(f"requirements: check {self.name!r}: column {missing[0]!r} not in the campaign summary")
        x = self.values(df)
        if x.ndim == 1:
            x = x[:, None]
        v = float(self.value)
        with np.errstate(invalid="ignore"):
            op = self.op
            if op == "<=":
                ok = x <= v
            elif op == ">=":
                ok = x >= v
            elif op == "<":
                ok = x < v
            elif op == ">":
                ok = x > v
            elif op == "==":
                ok = x == v
            elif op == "!=":
                ok = x != v
            elif op == "within_rel":
                ok = np.abs(x - v) <= self.tol * abs(v)
            else:  # within_abs
                ok = np.abs(x - v) <= self.tol
        ok = ok & np.isfinite(x)
        status_ok = _status_ok(df)
        return ok.all(axis=1) & status_ok

    @property
    def band(self) -> float:
        """The scale a margin is divided by (see :data:`MARGIN_NORMALISATION`): ``tol |v|`` (within_rel),
        ``tol`` (within_abs), ``|v|`` (one-sided), 1 for the +-1 margins of ==/!= and of a limit of 0."""
        if not self.graded or self.terms:
            return 1.0
        v = float(self.value)
        if self.op == "within_rel":
            return self.tol * abs(v)
        if self.op == "within_abs":
            return self.tol
        if self.scale is not None:
            return self.scale
        return abs(v) if v != 0 else 1.0

    @property
    def graded(self) -> bool:
        """True when the margin measures a distance to the limit; False for ==/!= and for a one-sided limit
        of 0 (no scale to divide by, e.g. a push force <= 0 N): their margin is +1 or -1."""
        if self.terms:
            return True
        if isinstance(self.value, bool) or self.op in ("==", "!="):
            return False
        return not (self.op in ("<=", "<", ">=", ">") and float(self.value) == 0.0 and self.scale is None)

    def graded_on(self, df: pd.DataFrame) -> bool:
        """:attr:`graded` for this campaign: False for a pass/fail test whose every [[check.margin]] term
        reads an output the campaign predates (its margin is then the test's +1 / -1)."""
        if self.terms and all(any(col not in df for col in t.columns) for t in self.terms):
            return False
        return self.graded

    def limit_text(self) -> str:
        """The allowed region in words, e.g. ``[0.011944, 0.017916]`` or ``<= 30``."""
        if self.op in ("within_rel", "within_abs"):
            lo, hi = self.thresholds()
            return f"[{lo:.6g}, {hi:.6g}]"
        return f"{self.op} {value_text(self.value)}"

    def margins_by_column(self, df: pd.DataFrame) -> np.ndarray:
        """(n, len(columns)) signed normalised margins of each column (reduce 'all'), else (n, 1)."""
        x = self.values(df)
        if x.ndim == 1:
            x = x[:, None]
        if not self.graded:
            v = float(self.value)
            with np.errstate(invalid="ignore"):
                ok = {"==": x == v, "!=": x != v, "<=": x <= v, "<": x < v, ">=": x >= v, ">": x > v}[self.op]
            return np.where(np.isfinite(x), np.where(ok, 1.0, -1.0), np.nan)
        v, b = float(self.value), self.band
        with np.errstate(invalid="ignore"):
            if self.op in ("<=", "<"):
                m = (v - x) / b
            elif self.op in (">=", ">"):
                m = (x - v) / b
            else:  # within_rel / within_abs: 1 at the reference value, 0 at either edge of the band
                m = (b - np.abs(x - v)) / b
        if v == 0.0 and self.op in ("<=", ">="):  # a limit of 0 that passing runs sit on (a push force of 0 N
            m = np.where(x == 0.0, 1.0, m)  # on a brake-only reel): no distance inside, +1; outside x / scale
        return np.where(np.isfinite(m), m, np.nan)

    def _term_margin(self, df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(margin, value, term index) per run of the smallest of the terms (NaN where a term has no value)."""
        missing = [col for t in self.terms for col in t.columns if col not in df]
        unknown = [col for col in missing if col not in SUMMARY_BY_NAME]
        if unknown:
            raise InputError(
                f"requirements: check {self.name!r}: margin column {unknown[0]!r} not in the campaign summary "
                "(a campaign flown before the output existed: fly it again, or drop the [[check.margin]])"
            )
        for col in missing:  # an output of today's code that an older campaign predates
            _warn_predates(self.name, col)
        keep = [i for i, t in enumerate(self.terms) if not any(col in missing for col in t.columns)]
        terms = [self.terms[i] for i in keep]
        if not terms:  # graded by no term: the test's own verdict, +1 / -1 (see _governing_terms)
            x = self.values(df)
            x = x if x.ndim == 1 else x.min(axis=1)
            return np.full(len(df), np.nan), x.astype(float), np.zeros(len(df), dtype=np.int64)
        ms, xs = [], []
        for t in terms:
            m = t.margins_by_column(df)
            x = t.values(df)
            x = x[:, None] if x.ndim == 1 else x
            j = np.argmin(np.where(np.isnan(m), np.inf, m), axis=1)
            rows = np.arange(m.shape[0])
            ms.append(np.where(np.isnan(m).any(axis=1), np.nan, m[rows, j]))
            xs.append(x[rows, j])
        M, X = np.column_stack(ms), np.column_stack(xs)
        j = np.argmin(np.where(np.isnan(M), -np.inf, M), axis=1)  # a term without a value governs
        rows = np.arange(M.shape[0])
        return M[rows, j], X[rows, j], np.asarray(keep)[j]  # j indexes self.terms

    def governing(self, df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """(margin, value) per run: the smallest margin over the columns and the value that gives it.
        NaN for runs with status != 0 or no finite value (they fail the criterion; see :meth:`passes`)."""
        if self.terms:
            return self._governing_terms(df)
        m = self.margins_by_column(df)
        x = self.values(df)
        x = x[:, None] if x.ndim == 1 else x
        filled = np.where(np.isnan(m), np.inf, m)
        j = np.argmin(filled, axis=1)
        rows = np.arange(m.shape[0])
        mm, xv = m[rows, j], x[rows, j]
        bad = ~_status_ok(df) | np.isnan(m).all(axis=1)
        if m.shape[1] > 1:  # a column without a value fails the run: no margin
            bad |= np.isnan(m).any(axis=1)
        mm = _sign_of_verdict(mm, self.passes(df), -TINY if self.graded else -1.0)
        return np.where(bad, np.nan, mm), np.where(bad, np.nan, xv)

    def _governing_terms(self, df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """The terms' margin with its sign forced to the test's verdict: a passing run keeps max(m, TINY), a failing
        run keeps m where m < 0, else -1 (the measure does not see the failure).  Runs with status != 0 have
        no margin (NaN), except for a test on the status itself (``completed``), where they are -1."""
        m, x, _ = self._term_margin(df)
        ok = self.passes(df)
        with np.errstate(invalid="ignore"):
            out = np.where(ok, np.maximum(np.nan_to_num(m, nan=0.0), TINY), np.where(m < 0, m, -1.0))
        if not self.graded_on(df):
            out = np.where(ok, 1.0, -1.0)  # an older campaign without any term's column: ungraded
        if "status" not in self.columns:
            out = np.where(_status_ok(df), out, np.nan)
            x = np.where(_status_ok(df), x, np.nan)
        return out, x

    def governing_term(self, df: pd.DataFrame) -> np.ndarray:
        """Index of the term that gives each run's margin (criteria with [[check.margin]] terms only)."""
        return self._term_margin(df)[2]

    def margin(self, df: pd.DataFrame) -> np.ndarray:
        """Signed normalised margin per run (> 0 inside the allowed region, 0 on the limit, < 0 outside;
        NaN for failed runs); the smallest over the columns.  See :data:`MARGIN_NORMALISATION`."""
        return self.governing(df)[0]


MARGIN_NORMALISATION = (
    "margin = signed distance from a run's value x to the criterion's limit, divided by the criterion's band: "
    "within_rel (|x - v| <= tol |v|): (tol |v| - |x - v|) / (tol |v|), 1 at the reference v, 0 at either edge "
    "of the band, -1 one band-width outside; within_abs: (tol - |x - v|) / tol; <= v or < v: (v - x) / |v| and "
    ">= v or > v: (x - v) / |v| (the fraction of the limit left); == / != (flags, counts, status) and a "
    "one-sided limit of 0 without a scale: +1 when it holds, -1 when not; with a scale s: (distance) / s, and +1 "
    "for a run exactly on a limit of 0 it may not cross (a push force of 0 N).  With several columns the smallest "
    "margin counts.  A pass/fail test (a flag, a count, the status) with [[check.margin]] terms takes the "
    "smallest term margin as its margin, its sign forced to the test's verdict: a passing run keeps max(m, 0), a "
    "failing run m if m < 0, else -1.  A margin is never exactly 0: a passing run on its limit has +2.2e-308 "
    "(the smallest float), a failing one -2.2e-308, so its sign is the verdict whether failure is read as "
    "margin < 0 or margin <= 0.  A run with status != 0 or a non-finite value has no margin (null): it "
    "fails the criterion; for the limit state g (mc.analysis.limit_state) a missing margin counts -1."
)
"""How :meth:`Criterion.margin` is normalised (printed by the report and `mc check --json`)."""


# ------------------------------------------------------------------------------------------
TINY = float(np.finfo(float).tiny)
"""The margin of a passing run exactly on its limit (2.2e-308): a margin is never 0, so that its sign is the
verdict under either failure event, margin < 0 or margin <= 0."""


@functools.lru_cache(maxsize=None)
def _warn_predates(criterion: str, column: str) -> None:
    """Say once per process that a margin term is left out because the campaign predates its output."""
    logging.getLogger(__name__).warning(
        "check %r: margin term %r left out: the campaign was flown before that output existed "
        "(its verdict is unchanged; fly it again for the graded margin)",
        criterion,
        column,
    )


def _sign_of_verdict(m: np.ndarray, ok: np.ndarray, beyond: float) -> np.ndarray:
    """m with a passing run at exactly 0 moved to +TINY and a failing run with m >= 0 (a strict test on its
    limit) to ``beyond``; NaN kept."""
    with np.errstate(invalid="ignore"):
        m = np.where(ok & (m == 0), TINY, m)
        return np.where(~ok & (m >= 0), beyond, m)


def value_text(v) -> str:
    """A limit's value as the requirements file writes it: ``true`` / ``false``, else ``%g``."""
    if isinstance(v, bool):
        return str(v).lower()
    return f"{v:g}"


def _as_float(s: pd.Series) -> np.ndarray:
    if s.dtype == bool or s.dtype == object:
        s = s.map(lambda v: float(v) if isinstance(v, (bool, int, float, np.bool_, np.number)) else np.nan)
    return pd.to_numeric(s, errors="coerce").to_numpy(dtype=float)


def _status_ok(df: pd.DataFrame) -> np.ndarray:
    if "status" not in df:
        return np.ones(len(df), bool)
    return pd.to_numeric(df["status"], errors="coerce").fillna(-1).to_numpy() == 0
