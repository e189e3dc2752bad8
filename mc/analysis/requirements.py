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
    coverage = 0.99                   # left out: coverage and confidence follow [acceptance]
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


from mc.errors import InputError, reject_unknown_keys
from mc.paths import read_toml

from .criteria import MARGIN_NORMALISATION, OPS, REDUCES, TINY, Criterion, value_text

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
    "TINY",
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

_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")


def default_requirements_path() -> Path:
    """``pipelines/requirements.toml`` of the source tree (cwd first, then the repository).

    Returns
    -------
    Path
        The file.
    """
    cand = Path("pipelines/requirements.toml")
    if cand.is_file():
        return cand
    return Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml"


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


def _number(v: Any, where: str, *, positive=False, unit_interval=False) -> float:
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
        return (v if isinstance(v, float) and math.isnan(v) else _number(v, where, **kw)), raw
    return _number(raw, where, **kw), None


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
    """Parse and validate requirements given as a dict (the TOML's tables).

    Parameters
    ----------
    data : dict
        The parsed TOML.
    origin : str
        Where it came from, for error messages.
    context : dict, optional
        The numbers ``case.X`` / ``nominal.X`` limits name (:func:`campaign_context`); None: left to
        :meth:`Requirements.resolve`, their values NaN until then.
    ctx_name : str
        What the context is, for error messages.

    Returns
    -------
    Requirements
        The validated requirements.

    Raises
    ------
    mc.errors.InputError
        One line naming the origin, the key and the reason.
    """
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
        else _number(v, f"{origin}: parameters.{k}")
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
    acceptance = _parse_acceptance(data.get("acceptance"), origin)
    # a [[tolerance]] without coverage / confidence states the bound at the acceptance level
    cov0, conf0 = (1.0 - acceptance[0], acceptance[1]) if acceptance else (0.99, 0.95)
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
                coverage=_number(t.get("coverage", cov0), f"{where}: coverage", unit_interval=True),
                confidence=_number(t.get("confidence", conf0), f"{where}: confidence", unit_interval=True),
            )
        )
    return Requirements(
        path=origin,
        criteria=tuple(crits),
        parameters=params,
        tolerances=tuple(tols),
        acceptance=acceptance,
        refs=tuple(dict.fromkeys(refs)),
        raw=data,
    )


def _scaled(rel, value, ref, params: dict, where: str):
    """``value x rel_to`` and the label of where it came from (``1.2 x nominal.omega_final``)."""
    if isinstance(value, bool):
        raise InputError(f"{where}: rel_to: a boolean value cannot be scaled")
    r, _ = _param_or_num(rel, params, f"{where}: rel_to")
    head = ref or value_text(value)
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
    """Parse and validate a requirements TOML.

    Parameters
    ----------
    path : str or Path, optional
        The file (default :func:`default_requirements_path`).

    Returns
    -------
    Requirements
        The criteria, the tolerance specs, the [acceptance] level and the [parameters].

    Raises
    ------
    mc.errors.InputError
        One line naming the file, the key and the reason.
    """
    p = Path(path) if path is not None else default_requirements_path()
    data = read_toml(p, "requirements file", InputError)
    return requirements_from_dict(data, str(p))


def campaign_context(campaign) -> dict:
    """The quantities a limit may name for ``campaign``.

    ``case``: the fields of its base case; ``nominal``: the summary of the nominal program its runs flew
    (the manifest's record, else ``program.parquet``'s metadata; absent for a runner without a program).

    Parameters
    ----------
    campaign : Campaign
        A campaign (:class:`mc.analysis.dataset_reader.Campaign`).

    Returns
    -------
    dict
        ``{"case": {...}, "nominal": {...}}``.
    """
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
    """``reqs`` with its ``case.X`` / ``nominal.X`` limits taken from ``campaign`` (:func:`campaign_context`).

    Parameters
    ----------
    reqs : Requirements
        The requirements as read.
    campaign : Campaign
        The campaign they judge.

    Returns
    -------
    Requirements
        The resolved requirements (``reqs`` itself when no limit names the case).
    """
    if not reqs.refs:
        return reqs
    return reqs.resolve(campaign_context(campaign), f"campaign {campaign.path}")


def fixed_limit_disagreements(reqs: Requirements, context: dict) -> list[str]:
    """The criteria whose fixed reference value disagrees with the campaign's own.

    A *fixed* reference value (a number, not ``case.X`` / ``nominal.X``) on a column that follows the case
    (:data:`FOLLOWS`: final sides -> ``case.L_d_m``, final spin -> ``nominal.omega_final``) that differs from
    the campaign's own by more than the criterion's tolerance (within_rel / within_abs): such a file was
    written for another mission.

    Parameters
    ----------
    reqs : Requirements
        The requirements.
    context : dict
        :func:`campaign_context` of the campaign.

    Returns
    -------
    list of str
        One line per such criterion (empty: none).
    """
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
            given = f"{value_text(v)} ({c.value_ref})" if c.value_ref else value_text(v)
            out.append(
                f"{reqs.path}: check.{c.name}: the fixed limit {given} disagrees with the campaign's {ref} = "
                f"{float(own):.6g} by more than the criterion's tolerance (+-{value_text(band)}); write "
                f'value = "{ref}" to follow the case'
            )
    return out
