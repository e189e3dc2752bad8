"""Pass/fail criteria of a deployment, read from TOML (``pipelines/requirements.toml``).

Syntax::

    [parameters]                      # named numbers that checks may refer to by name
    L_d_m = "case.L_d_m"              # a number, or a quantity of the campaign's own case / program:
    omega_nominal = "nominal.omega_final"   # case.<field> of its base case, nominal.<field> of the
                                      #   nominal program it flies (mc nominal --json names the fields)

    [[check]]
    name   = "tether_length"          # unique, [A-Za-z0-9_-]
    column = "side_final_1"           # or: columns = ["side_final_1", "side_final_2", ...]
    reduce = "all"                    # with several columns: "all" (each must pass, default),
                                      #   "max", "min", "spread" (max/min - 1) -> one value per run
    op     = "within_rel"             # "<=", ">=", "<", ">", "==", "!=", "within_rel", "within_abs"
    value  = "L_d_m"                  # number, boolean, a [parameters] name, "case.X" or "nominal.X"
    rel_to = "nominal.omega_final"    # optional: the limit is value x rel_to (value defaults to 1)
    tol    = 0.01                     # required by within_rel (|x - v| <= tol |v|) / within_abs
    scale  = 0.3                      # optional (number or [parameters] name): a one-sided margin is
                                      #   (distance to v) / scale instead of / |v| (needed when v = 0)
    unit   = "m"                      # optional, for display
    reason = "why this bound"         # required
    [[check.margin]]                  # optional, for a pass/fail test (==, a flag, a count): the
    column = "tension_min_after_deploy_N"  # physical measure its margin is, as terms with the keys above
    op = ">"                          #   (no name / reason); the margin is the smallest term's, its
    value = 0.0                       #   sign forced to the test's verdict (MARGIN_NORMALISATION)
    scale = "tension_ref_N"

    [acceptance]                      # optional: the verification level of the verdict (mc check, mc run,
    success = 0.9973                  #   mc pipeline, mc plan use it unless told otherwise): met in at least
    confidence = 0.90                 #   `success` of deployments at `confidence`; or max_failure_rate =
                                      #   0.0027 (= 1 - success; both given must agree)

    [[tolerance]]                     # optional order-statistic (distribution-free) bounds
    column = "omega_final"
    side = "lower"                    # "lower": coverage of the runs lie above the bound
    coverage = 0.99
    confidence = 0.95

A limit that names ``case.X`` or ``nominal.X`` follows the campaign it is checked against (its base case
and the summary of the nominal program its runs flew, as stored in the campaign folder), so one file
serves every mission; ``mc check`` warns when a fixed number disagrees with the campaign's case by
more than its criterion's tolerance (:func:`fixed_limit_disagreements`).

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
    "REF_SOURCES",
    "campaign_context",
    "for_campaign",
    "fixed_limit_disagreements",
]

REF_SOURCES = {
    "case": "the campaign's base case (any numeric field of mc params)",
    "nominal": "the summary of the nominal program the campaign's runs fly (mc nominal --json)",
}
"""Prefixes a limit may name (``case.L_d_m``, ``nominal.omega_final``) and where their numbers come from."""
FOLLOWS = {
    "side_final_1": "case.L_d_m",
    "side_final_2": "case.L_d_m",
    "side_final_3": "case.L_d_m",
    "omega_final": "nominal.omega_final",
}
"""Output columns whose reference value is a quantity of the case: a fixed limit on them is compared with
the campaign's own (:func:`fixed_limit_disagreements`)."""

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
        if v == 0.0 and self.op in ("<=", ">="):  # a limit of 0 that passing runs sit on (a push force of 0 N
            m = np.where(x == 0.0, 1.0, m)  # on a brake-only reel): no distance inside, +1; outside x / scale
        return np.where(np.isfinite(m), m, np.nan)

    def _term_margin(self, df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(margin, value, term index) per run of the smallest of the terms (NaN where a term has no value)."""
        missing = [col for t in self.terms for col in t.columns if col not in df]
        if missing:
            raise InputError(
                f"requirements: check {self.name!r}: margin column {missing[0]!r} not in the campaign summary "
                "(a campaign flown before the output existed: fly it again, or drop the [[check.margin]])"
            )
        ms, xs = [], []
        for t in self.terms:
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
        return M[rows, j], X[rows, j], j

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
    acceptance: tuple[float, float] | None = None  # (allowed failure rate, confidence) of [acceptance]
    refs: tuple[str, ...] = ()  # case./nominal. quantities still to resolve (see :meth:`resolve`)
    raw: dict | None = field(default=None, compare=False, repr=False)  # the parsed TOML, for resolve()

    def resolve(self, context: dict, where: str = "the campaign") -> Requirements:
        """These requirements with every ``case.X`` / ``nominal.X`` replaced by the number of ``context``
        (``{"case": {...}, "nominal": {...}}``); ``self`` when nothing is to resolve.  A quantity
        ``context`` lacks is an :class:`InputError` naming the file, the key and ``where``."""
        if not self.refs:
            return self
        return requirements_from_dict(self.raw, self.path, context=context, ctx_name=where)

    def raw_param(self, name: str):
        """The ``[parameters]`` entry ``name`` as written (a number or a ``case.X`` / ``nominal.X`` string)."""
        return ((self.raw or {}).get("parameters") or {}).get(name)

    def criterion(self, name: str) -> Criterion:
        for c in self.criteria:
            if c.name == name:
                return c
        raise KeyError(name)

    def by_column(self, column: str) -> list[Criterion]:
        return [c for c in self.criteria if column in c.columns or (c.reduce == "spread" and column == "side_spread")]


# ------------------------------------------------------------------------------------------
TINY = float(np.finfo(float).tiny)
"""The margin of a passing run exactly on its limit (2.2e-308): a margin is never 0, so that its sign is the
verdict under either failure event, margin < 0 or margin <= 0."""


def _sign_of_verdict(m: np.ndarray, ok: np.ndarray, beyond: float) -> np.ndarray:
    """m with a passing run at exactly 0 moved to +TINY and a failing run with m >= 0 (a strict test on its
    limit) to ``beyond``; NaN kept."""
    with np.errstate(invalid="ignore"):
        m = np.where(ok & (m == 0), TINY, m)
        return np.where(~ok & (m >= 0), beyond, m)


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


_CHECK_KEYS = {
    "name",
    "column",
    "columns",
    "reduce",
    "op",
    "value",
    "rel_to",
    "tol",
    "unit",
    "reason",
    "scale",
    "margin",
}
_TERM_KEYS = _CHECK_KEYS - {"name", "reason", "margin", "rel_to"}
_TOL_KEYS = {"column", "side", "coverage", "confidence"}


def _is_ref(v) -> bool:
    return isinstance(v, str) and "." in v and v.split(".", 1)[0] in REF_SOURCES


def _ref_value(ref: str, at: str, context: dict | None, where: str, refs: list) -> float:
    """The number ``case.X`` / ``nominal.X`` names in ``context`` (NaN, recorded in ``refs``, without one)."""
    src, name = ref.split(".", 1)
    if context is None:
        refs.append(ref)
        return math.nan
    table = context.get(src)
    if table is None:
        raise InputError(f"{at}: {ref!r}: {where} has no {src} quantities ({REF_SOURCES[src]})")
    if name not in table:
        raise InputError(
            f"{at}: {ref!r}: {where}'s {src} has no {name!r} (known: {', '.join(sorted(table)[:12])}, ...)"
        )
    v = table[name]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise InputError(f"{at}: {ref!r} is {v!r} in {where}, not a finite number")
    return float(v)


def _refs_in(checks) -> list[str]:
    """The case.X / nominal.X strings the [[check]] tables (and their margin terms) name."""
    out = []
    for c in checks if isinstance(checks, list) else []:
        if not isinstance(c, dict):
            continue
        out += [c[k] for k in ("value", "rel_to", "tol", "scale") if _is_ref(c.get(k))]
        terms = c.get("margin", [])
        out += _refs_in([terms] if isinstance(terms, dict) else terms)
    return out


def _param_or_num(raw, params: dict, where: str, **kw) -> tuple[float, str | None]:
    """A number, the name of a [parameters] entry, or case.X / nominal.X (resolved into ``params`` by
    :func:`requirements_from_dict`; NaN until :meth:`Requirements.resolve`) -> (value, the name or None)."""
    if isinstance(raw, str):
        if raw not in params:
            raise InputError(f"{where}: {raw!r} is not a number, a name in [parameters], case.X or nominal.X")
        v = params[raw]
        return (v if isinstance(v, float) and math.isnan(v) else _num(v, where, **kw)), raw
    return _num(raw, where, **kw), None


def _parse_test(c: dict, where: str, params: dict, *, term: bool = False) -> dict:
    """The test of a [[check]] (or of one of its [[check.margin]] terms when ``term``) as Criterion fields."""
    reject_unknown_keys(where, c, _TERM_KEYS if term else _CHECK_KEYS)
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
    if "value" not in c and ("rel_to" not in c or term):
        raise InputError(f"{where}: value: missing")
    raw = c.get("value", 1.0)
    ref = None
    if isinstance(raw, bool):
        if op not in ("==", "!="):
            raise InputError(f"{where}: value: a boolean needs op '==' or '!='")
        value = raw
    else:
        value, ref = _param_or_num(raw, params, f"{where}: value")
    if "rel_to" in c:  # the limit is value x rel_to: a factor of a quantity of the case
        value, ref = _scaled(c["rel_to"], value, ref, params, where)
    tol = None
    if op in ("within_rel", "within_abs"):
        if "tol" not in c:
            raise InputError(f"{where}: tol: op {op!r} needs tol")
        tol, _ = _param_or_num(c["tol"], params, f"{where}: tol", positive=True)
        if op == "within_rel" and value == 0:
            raise InputError(f"{where}: value: within_rel needs a non-zero reference value")
    elif "tol" in c:
        raise InputError(f"{where}: tol: only used with within_rel / within_abs")
    scale = None
    if "scale" in c:
        if op not in ("<=", "<", ">=", ">"):
            raise InputError(f"{where}: scale: only used with a one-sided op (<=, <, >=, >)")
        scale, _ = _param_or_num(c["scale"], params, f"{where}: scale", positive=True)
    unit = c.get("unit", "")
    if not isinstance(unit, str):
        raise InputError(f"{where}: unit: expected a string")
    return dict(columns=tuple(cols), op=op, value=value, tol=tol, reduce=reduce, unit=unit, value_ref=ref, scale=scale)


def _parse_terms(c: dict, where: str, params: dict) -> tuple:
    raw = c.get("margin", [])
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        raise InputError(f"{where}: margin: expected [[check.margin]] tables (column, op, value, ...)")
    terms = []
    for j, t in enumerate(raw):
        f = _parse_test(t, f"{where}: margin[{j}]", params, term=True)
        if isinstance(f["value"], bool) or f["op"] in ("==", "!="):
            raise InputError(f"{where}: margin[{j}]: op: a margin term needs a graded test (<=, <, >=, >, within_*)")
        terms.append(Criterion(name=f"{c['name']}.margin[{j}]", reason="margin term", **f))
    return tuple(terms)


def _parse_check(c, i: int, origin: str, params: dict, seen: set) -> Criterion:
    if not isinstance(c, dict):
        raise InputError(f"{origin}: check[{i}]: expected a table")
    name = c.get("name")
    where = f"{origin}: check[{i}]" if not isinstance(name, str) else f"{origin}: check.{name}"
    if not isinstance(name, str) or not _NAME.match(name):
        raise InputError(f"{where}: name: expected a word of [A-Za-z0-9_.-], got {name!r}")
    if name in seen:
        raise InputError(f"{where}: name: duplicate check name")
    seen.add(name)
    fields = _parse_test(c, where, params)
    reason = c.get("reason")
    if not isinstance(reason, str) or not reason.strip():
        raise InputError(f"{where}: reason: missing (say why the bound is what it is)")
    return Criterion(name=name, reason=reason.strip(), terms=_parse_terms(c, where, params), **fields)


def requirements_from_dict(
    data: dict, origin: str = "<dict>", *, context: dict | None = None, ctx_name: str = "the campaign"
) -> Requirements:
    """Parse and validate requirements; ``case.X`` / ``nominal.X`` take their numbers from ``context`` (None:
    left to :meth:`Requirements.resolve`, their values NaN until then)."""
    refs: list[str] = []
    unknown = set(data) - {"parameters", "check", "tolerance", "title", "description", "acceptance"}
    if unknown:
        raise InputError(
            f"{origin}: {sorted(unknown)[0]}: unknown top-level key (expected [parameters], [[check]], "
            "[[tolerance]], [acceptance])"
        )
    params_raw = data.get("parameters", {})
    if not isinstance(params_raw, dict):
        raise InputError(f"{origin}: parameters: expected a table")
    params = {
        k: _ref_value(v, f"{origin}: parameters.{k}", context, ctx_name, refs)
        if _is_ref(v)
        else _num(v, f"{origin}: parameters.{k}")
        for k, v in params_raw.items()
    }
    checks = data.get("check", [])
    if not isinstance(checks, list) or not checks:
        raise InputError(f"{origin}: check: expected at least one [[check]] table")
    lookup = dict(params)  # [parameters] and the case.X / nominal.X the checks name
    for ref in dict.fromkeys(_refs_in(checks)):
        lookup[ref] = _ref_value(ref, f"{origin}: check", context, ctx_name, refs)
    seen: set = set()
    crits = [_parse_check(c, i, origin, lookup, seen) for i, c in enumerate(checks)]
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
    return Requirements(
        path=origin,
        criteria=tuple(crits),
        parameters=params,
        tolerances=tuple(tols),
        acceptance=_parse_acceptance(data.get("acceptance"), origin),
        refs=tuple(dict.fromkeys(refs)),
        raw=data,
    )


def _scaled(rel, value, ref, params: dict, where: str):
    """``value x rel_to`` and the label of where it came from (``1.2 x nominal.omega_final``)."""
    if isinstance(value, bool):
        raise InputError(f"{where}: rel_to: a boolean value cannot be scaled")
    r, _ = _param_or_num(rel, params, f"{where}: rel_to")
    head = ref or _fmt(value)
    return value * r, (f"{head} x {rel}" if value != 1.0 or ref else str(rel))


def _parse_acceptance(raw, origin: str) -> tuple[float, float] | None:
    from .stats import acceptance_level

    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise InputError(f"{origin}: acceptance: expected a table (success, confidence)")
    reject_unknown_keys(f"{origin}: acceptance", raw, {"success", "max_failure_rate", "confidence"})
    if "success" not in raw and "max_failure_rate" not in raw:
        raise InputError(f"{origin}: acceptance: give success (e.g. 0.9973) or max_failure_rate")
    if "confidence" not in raw:
        raise InputError(f"{origin}: acceptance.confidence: missing (e.g. 0.90)")
    return acceptance_level(
        raw.get("success"), raw.get("max_failure_rate"), raw.get("confidence"), where=f"{origin}: acceptance"
    )


def load_requirements(path: str | Path | None = None) -> Requirements:
    """Parse and validate a requirements TOML; :class:`InputError` names file and key."""
    p = Path(path) if path is not None else default_requirements_path()
    data = read_toml(p, "requirements file", InputError)
    return requirements_from_dict(data, str(p))


def campaign_context(campaign) -> dict:
    """The quantities a limit may name for ``campaign`` (a :class:`mc.analysis.dataset_reader.Campaign`):
    ``case``: the fields of its base case; ``nominal``: the summary of the nominal program its
    runs flew (the manifest's record, else ``program.parquet``'s metadata; absent for a runner without a
    program)."""
    m = campaign.manifest
    case = dict(m.get("base_case") or {})  # every field: a non-number is refused when a limit names it
    ctx = {"case": case}
    nom = (m.get("nominal") or {}).get("program_summary")
    if nom is None:
        prog = Path(campaign.path) / "program.parquet"
        if prog.is_file():
            import json

            import pyarrow.parquet as pq

            meta = pq.read_schema(prog).metadata or {}
            raw = meta.get(b"tether_mc.summary")
            nom = json.loads(raw) if raw else None
    if nom is not None:
        ctx["nominal"] = nom
    return ctx


def for_campaign(reqs: Requirements, campaign) -> Requirements:
    """``reqs`` with its ``case.X`` / ``nominal.X`` limits taken from ``campaign`` (see :func:`campaign_context`)."""
    if not reqs.refs:
        return reqs
    return reqs.resolve(campaign_context(campaign), f"campaign {campaign.path}")


def fixed_limit_disagreements(reqs: Requirements, context: dict) -> list[str]:
    """One line per criterion whose *fixed* reference value (a number, not ``case.X`` / ``nominal.X``) on a
    column that follows the case (:data:`FOLLOWS`: final sides -> ``case.L_d_m``, final spin ->
    ``nominal.omega_final``) differs from the campaign's own by more than the criterion's tolerance
    (within_rel / within_abs).  Such a file was written for another mission."""
    out = []
    for c in reqs.criteria:
        if c.op not in ("within_rel", "within_abs") or isinstance(c.value, bool):
            continue
        if c.value_ref and (_is_ref(c.value_ref) or _is_ref(reqs.raw_param(c.value_ref) if reqs.raw else None)):
            continue
        follows = {FOLLOWS.get(col) for col in c.columns} - {None}
        if len(follows) != 1:
            continue
        ref = follows.pop()
        src, name = ref.split(".", 1)
        own = (context.get(src) or {}).get(name)
        if not isinstance(own, (int, float)) or not math.isfinite(float(own)):
            continue
        v = float(c.value)
        band = c.tol * abs(v) if c.op == "within_rel" else c.tol
        if abs(float(own) - v) > band:
            given = f"{_fmt(v)} ({c.value_ref})" if c.value_ref else _fmt(v)
            out.append(
                f"{reqs.path}: check.{c.name}: the fixed limit {given} disagrees with the campaign's {ref} = "
                f"{float(own):.6g} by more than the criterion's tolerance (+-{_fmt(band)}); write "
                f'value = "{ref}" to follow the case'
            )
    return out
