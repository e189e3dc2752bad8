"""Pass/fail criteria of a deployment, read from TOML (``pipelines/requirements.toml``).

Syntax::

    [parameters]                      # named numbers that checks may refer to by name
    L_d_m = 500.0
    omega_nominal = 0.0151

    [[check]]
    name   = "tether_length"          # unique, [A-Za-z0-9_-]
    column = "side_final_1"           # or: columns = ["side_final_1", "side_final_2", ...]
    reduce = "all"                    # with several columns: "all" (each must pass, default),
                                      #   "max", "min", "spread" (max/min - 1) -> one value per run
    op     = "within_rel"             # "<=", ">=", "<", ">", "==", "!=", "within_rel", "within_abs"
    value  = "L_d_m"                  # number, boolean, or the name of a [parameters] entry
    tol    = 0.01                     # required by within_rel (|x - v| <= tol |v|) / within_abs
    unit   = "m"                      # optional, for display
    reason = "why this bound"         # required

    [[tolerance]]                     # optional order-statistic (distribution-free) bounds
    column = "omega_final"
    side = "lower"                    # "lower": coverage of the runs lie above the bound
    coverage = 0.99
    confidence = 0.95

A run fails a criterion when its status is non-zero, when the criterion's value is not a
finite number (NaN from a failed integration), or when the comparison is false.  Failed
runs are never dropped.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mc.errors import InputError, reject_unknown_keys
from mc.paths import read_toml

__all__ = [
    "Criterion",
    "ToleranceSpec",
    "Requirements",
    "load_requirements",
    "requirements_from_dict",
    "default_requirements_path",
    "OPS",
    "REDUCES",
    "MARGIN_NORMALISATION",
]

OPS = ("<=", ">=", "<", ">", "==", "!=", "within_rel", "within_abs")
REDUCES = ("all", "max", "min", "spread")
_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")


def default_requirements_path() -> Path:
    """``pipelines/requirements.toml`` of the source tree (cwd first, then the repository)."""
    cand = Path("pipelines/requirements.toml")
    if cand.is_file():
        return cand
    return Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml"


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
    value_ref: str | None = None  # parameter name the value came from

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
        v = _fmt(self.value)
        if self.op == "within_rel":
            return f"{col} within {self.tol * 100:g} % of {v}{ref}"
        if self.op == "within_abs":
            return f"{col} within +-{_fmt(self.tol)} of {v}{ref}"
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
        if not self.graded:
            return 1.0
        v = float(self.value)
        if self.op == "within_rel":
            return self.tol * abs(v)
        if self.op == "within_abs":
            return self.tol
        return abs(v) if v != 0 else 1.0

    @property
    def graded(self) -> bool:
        """True when the margin measures a distance to the limit; False for ==/!= and for a one-sided limit
        of 0 (no scale to divide by, e.g. a push force <= 0 N): their margin is +1 or -1."""
        if isinstance(self.value, bool) or self.op in ("==", "!="):
            return False
        return not (self.op in ("<=", "<", ">=", ">") and float(self.value) == 0.0)

    def limit_text(self) -> str:
        """The allowed region in words, e.g. ``[0.011944, 0.017916]`` or ``<= 30``."""
        if self.op in ("within_rel", "within_abs"):
            lo, hi = self.thresholds()
            return f"[{lo:.6g}, {hi:.6g}]"
        return f"{self.op} {_fmt(self.value)}"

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
        return np.where(np.isfinite(m), m, np.nan)

    def governing(self, df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """(margin, value) per run: the smallest margin over the columns and the value that gives it.
        NaN for runs with status != 0 or no finite value (they fail the criterion; see :meth:`passes`)."""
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
        return np.where(bad, np.nan, mm), np.where(bad, np.nan, xv)

    def margin(self, df: pd.DataFrame) -> np.ndarray:
        """Signed normalised margin per run (> 0 inside the allowed region, 0 on the limit, < 0 outside;
        NaN for failed runs); the smallest over the columns.  See :data:`MARGIN_NORMALISATION`."""
        return self.governing(df)[0]


MARGIN_NORMALISATION = (
    "margin = signed distance from a run's value x to the criterion's limit, divided by the criterion's band: "
    "within_rel (|x - v| <= tol |v|): (tol |v| - |x - v|) / (tol |v|), 1 at the reference v, 0 at either edge "
    "of the band, -1 one band-width outside; within_abs: (tol - |x - v|) / tol; <= v or < v: (v - x) / |v| and "
    ">= v or > v: (x - v) / |v| (the fraction of the limit left); == / != (flags, counts, status) and a "
    "one-sided limit of 0 (no scale): +1 when it holds, -1 when not.  With several columns the smallest margin counts.  A run with "
    "status != 0 or a non-finite value has no margin (null): it fails the criterion."
)
"""How :meth:`Criterion.margin` is normalised (printed by the report and `mc check --json`)."""


@dataclass(frozen=True)
class ToleranceSpec:
    column: str
    side: str = "lower"
    coverage: float = 0.99
    confidence: float = 0.95


@dataclass(frozen=True)
class Requirements:
    path: str
    criteria: tuple[Criterion, ...]
    parameters: dict = field(default_factory=dict)
    tolerances: tuple[ToleranceSpec, ...] = ()

    def criterion(self, name: str) -> Criterion:
        for c in self.criteria:
            if c.name == name:
                return c
        raise KeyError(name)

    def by_column(self, column: str) -> list[Criterion]:
        return [c for c in self.criteria if column in c.columns or (c.reduce == "spread" and column == "side_spread")]


# ------------------------------------------------------------------------------------------
def _fmt(v) -> str:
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


def _num(v: Any, where: str, *, positive=False, unit_interval=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{where}: expected a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise InputError(f"{where}: must be finite, got {v!r}")
    if positive and x <= 0:
        raise InputError(f"{where}: must be > 0, got {v!r}")
    if unit_interval and not (0.0 < x < 1.0):
        raise InputError(f"{where}: must be in (0, 1), got {v!r}")
    return x


_CHECK_KEYS = {"name", "column", "columns", "reduce", "op", "value", "tol", "unit", "reason"}
_TOL_KEYS = {"column", "side", "coverage", "confidence"}


def requirements_from_dict(data: dict, origin: str = "<dict>") -> Requirements:
    unknown = set(data) - {"parameters", "check", "tolerance", "title", "description"}
    if unknown:
        raise InputError(
            f"{origin}: {sorted(unknown)[0]}: unknown top-level key (expected [parameters], [[check]], [[tolerance]])"
        )
    params_raw = data.get("parameters", {})
    if not isinstance(params_raw, dict):
        raise InputError(f"{origin}: parameters: expected a table")
    params = {k: _num(v, f"{origin}: parameters.{k}") for k, v in params_raw.items()}
    checks = data.get("check", [])
    if not isinstance(checks, list) or not checks:
        raise InputError(f"{origin}: check: expected at least one [[check]] table")
    crits: list[Criterion] = []
    seen = set()
    for i, c in enumerate(checks):
        if not isinstance(c, dict):
            raise InputError(f"{origin}: check[{i}]: expected a table")
        name = c.get("name")
        where = f"{origin}: check[{i}]" if not isinstance(name, str) else f"{origin}: check.{name}"
        if not isinstance(name, str) or not _NAME.match(name):
            raise InputError(f"{where}: name: expected a word of [A-Za-z0-9_.-], got {name!r}")
        if name in seen:
            raise InputError(f"{where}: name: duplicate check name")
        seen.add(name)
        reject_unknown_keys(where, c, _CHECK_KEYS)
        if ("column" in c) == ("columns" in c):
            raise InputError(f'{where}: column: give exactly one of column = "..." or columns = [...]')
        cols = [c["column"]] if "column" in c else c["columns"]
        if not isinstance(cols, list) or not cols or not all(isinstance(x, str) and x for x in cols):
            raise InputError(f"{where}: column{'s' if 'columns' in c else ''}: expected column name(s), got {cols!r}")
        reduce = c.get("reduce", "all")
        if reduce not in REDUCES:
            raise InputError(f"{where}: reduce: expected one of {', '.join(REDUCES)}, got {reduce!r}")
        op = c.get("op")
        if op not in OPS:
            raise InputError(f"{where}: op: expected one of {', '.join(repr(o) for o in OPS)}, got {op!r}")
        if "value" not in c:
            raise InputError(f"{where}: value: missing")
        raw = c["value"]
        ref = None
        if isinstance(raw, str):
            if raw not in params:
                raise InputError(f"{where}: value: {raw!r} is not a number nor a name in [parameters]")
            ref, value = raw, params[raw]
        elif isinstance(raw, bool):
            if op not in ("==", "!="):
                raise InputError(f"{where}: value: a boolean needs op '==' or '!='")
            value = raw
        else:
            value = _num(raw, f"{where}: value")
        tol = None
        if op in ("within_rel", "within_abs"):
            if "tol" not in c:
                raise InputError(f"{where}: tol: op {op!r} needs tol")
            tol = c["tol"]
            if isinstance(tol, str):
                if tol not in params:
                    raise InputError(f"{where}: tol: {tol!r} is not a number nor a name in [parameters]")
                tol = params[tol]
            tol = _num(tol, f"{where}: tol", positive=True)
            if op == "within_rel" and value == 0:
                raise InputError(f"{where}: value: within_rel needs a non-zero reference value")
        elif "tol" in c:
            raise InputError(f"{where}: tol: only used with within_rel / within_abs")
        reason = c.get("reason")
        if not isinstance(reason, str) or not reason.strip():
            raise InputError(f"{where}: reason: missing (say why the bound is what it is)")
        unit = c.get("unit", "")
        if not isinstance(unit, str):
            raise InputError(f"{where}: unit: expected a string")
        crits.append(
            Criterion(
                name=name,
                columns=tuple(cols),
                op=op,
                value=value,
                reason=reason.strip(),
                tol=tol,
                reduce=reduce,
                unit=unit,
                value_ref=ref,
            )
        )
    tols = []
    tl = data.get("tolerance", [])
    if not isinstance(tl, list):
        raise InputError(f"{origin}: tolerance: expected [[tolerance]] tables")
    for i, t in enumerate(tl):
        where = f"{origin}: tolerance[{i}]"
        if not isinstance(t, dict):
            raise InputError(f"{where}: expected a table")
        reject_unknown_keys(where, t, _TOL_KEYS)
        col = t.get("column")
        if not isinstance(col, str) or not col:
            raise InputError(f"{where}: column: expected a column name")
        side = t.get("side", "lower")
        if side not in ("lower", "upper"):
            raise InputError(f"{where}: side: expected 'lower' or 'upper', got {side!r}")
        tols.append(
            ToleranceSpec(
                column=col,
                side=side,
                coverage=_num(t.get("coverage", 0.99), f"{where}: coverage", unit_interval=True),
                confidence=_num(t.get("confidence", 0.95), f"{where}: confidence", unit_interval=True),
            )
        )
    return Requirements(path=origin, criteria=tuple(crits), parameters=params, tolerances=tuple(tols))


def load_requirements(path: str | Path | None = None) -> Requirements:
    """Parse and validate a requirements TOML; :class:`InputError` names file and key."""
    p = Path(path) if path is not None else default_requirements_path()
    data = read_toml(p, "requirements file", InputError)
    return requirements_from_dict(data, str(p))
