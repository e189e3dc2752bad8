"""Dispersion specs: which Case parameters scatter, and how (dispersions/*.toml).

A spec is a TOML file parsed once into the frozen :class:`Spec`::

    base = "nominal"            # built-in case name, or a case file path (relative to the spec)
    design = "lhs"              # random | lhs | sobol | saltelli   (default random; CLI --design wins)
    seed = 1                    # optional default campaign seed (CLI --seed wins; else 0)
    description = "..."         # optional free text

    [params.masses_kg]          # any Case field
    dist = "normal"             # fixed | normal | uniform | cone | sphere
    sigma_rel = 0.01            # one of sigma, sigma3, sigma_rel, sigma3_rel
    truncate_sigma = 3          # or low / high (absolute bounds): truncated normal, never clipped
    # mean = ...                # default: the base case's value (per component)
    # shared = true             # triples: one draw for all three (default: one per satellite/axis)

    [params.omega0_radps]       # 3-D vector fields (omega0_radps, dv_r1_mps, dv_r3_mps)
    dist = "normal"             # per axis: any key may be a number or a list of 3 ("normal_per_axis" is an alias)
    sigma = [0.005, 0.005, 0.005]

    [params.dv_r1_mps]
    dist = "cone"               # magnitude plus a direction uniform on a spherical cap
    axis = [1, 0, 0]            # default: the base vector's direction
    half_angle_deg = 10
    magnitude = { dist = "normal", mean = 0.005, sigma = 0.001, low = 0.0 }   # default fixed |base|

    [params.cm_offset_dir]      # 3x3 direction triples: one direction per satellite
    dist = "sphere"             # uniform on the sphere (or "cone" with axis / half_angle_deg)

    [[correlation]]             # optional rank correlation (Iman-Conover) between normal/uniform draws
    a = "thrust_N_1"; b = "thrust_N_2"; rho = 0.5

Keys of a distribution table (a ``[params.X]`` table or an inline table ``X = { ... }`` under ``[params]``):

==========  =====================================================================================
fixed       ``value`` (a Case value: number, list of 3, or 3 lists of 3)
normal      ``mean`` (default: base value), one of ``sigma`` / ``sigma3`` (3-sigma) / ``sigma_rel`` /
            ``sigma3_rel`` (relative to |mean|), optional ``low`` / ``high`` or ``truncate_sigma = k``
            (truncated normal, scipy truncnorm); alias ``normal_per_axis``
uniform     ``low`` and ``high``, or ``half_width`` / ``half_width_rel`` around ``mean`` (default base)
cone        ``half_angle_deg`` in (0, 180], ``axis`` (default: the base direction); on a vector field
            also ``magnitude`` (an inline fixed/normal/uniform table, default fixed |base|); the
            direction is uniform by area on the spherical cap
sphere      as cone with half_angle_deg = 180 (uniform on the sphere)
all triples ``shared = true`` (one draw for all three components) or ``per_satellite = true`` (default)
==========  =====================================================================================

For triples every numeric key may be a number (same for the three components) or a list of 3.

The distributions themselves (:class:`ScalarDistribution`, :class:`ParamSpec`: what each draws, and how the sampling
design's unit columns become Case values) are in :mod:`mc.campaign.distributions`.

Every key is validated; an error is one line ``<file>: <key>: <reason>`` raised as :class:`SpecError`
(a :class:`mc.model.case.CaseError`).  A parameter that must be > 0 (``positive`` in the Case metadata) or
>= 0 (``nonneg``) must not be drawable outside that range: an untruncated normal on a mass is an error;
so are draws that break the Case's own limits (dD_over_D < 0.5, inertia_asym < 2, l0_m < L_d_m,
t_e_s < t_end_s).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mc.model.case import Case, CaseError, Shape, builtin_case_names, case_from_dict, load_case
from mc.paths import is_path_ref, read_input_text

from .distributions import ScalarDistribution, ParamSpec, _unit

__all__ = [
    "SpecError",
    "ScalarDistribution",
    "ParamSpec",
    "Spec",
    "load_spec",
    "parse_spec",
    "VECTOR_FIELDS",
    "DIST_KINDS",
]

_FIELDS = {f.name: f for f in dataclasses.fields(Case)}

VECTOR_FIELDS = ("omega0_radps", "dv_r1_mps", "dv_r3_mps")
"""Triples that are 3-D vectors (components along axes) rather than one value per satellite."""
PROGRAM_ONLY_FIELDS = ("p_kgps2", "w_kgps", "T_min_N", "program_case", "name")
"""Case fields that only shape the nominal program (3.1), designed once from the undispersed base."""

UPPER_LIMITS = {
    "dD_over_D": (0.5, "the centre of mass must stay inside the sphere"),
    "inertia_asym": (2.0, "J_y = J_s(1 - a/2) must stay > 0"),
}
"""Strict upper limits that mc.model.case enforces on per-satellite fields (value < limit)."""

CROSS_LIMITS = (("l0_m", "L_d_m"), ("t_e_s", "t_end_s"))
"""Pairs (a, b) that mc.model.case requires to satisfy a < b."""

DIST_KINDS = ("fixed", "normal", "uniform", "cone", "sphere")
_ALIASES = {"normal_per_axis": "normal", "uniform_per_axis": "uniform", "const": "fixed"}
_SIGMA_KEYS = ("sigma", "sigma3", "sigma_rel", "sigma3_rel")
_HALF_KEYS = ("half_width", "half_width_rel")
_KEYS_1D = {
    "fixed": {"value"},
    "normal": {"mean", *_SIGMA_KEYS, "low", "high", "truncate_sigma"},
    "uniform": {"low", "high", "mean", *_HALF_KEYS},
}
_TOP_KEYS = {"base", "design", "seed", "description", "params", "correlation", "second_order"}
DESIGNS = ("random", "lhs", "sobol", "saltelli")


class SpecError(CaseError):
    """A one-line, user-facing error in a dispersion spec: ``<file>: <key>: <reason>``."""


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _parse_1d(kind: str, table: dict, base: float, where: str) -> ScalarDistribution:
    """Build one ScalarDistribution from already-scalar key values; ``where`` is the error prefix."""
    if kind == "fixed":
        if "value" not in table:
            raise SpecError(f"{where}.value: fixed needs a value")
        return ScalarDistribution("fixed", mean=float(table["value"]))
    if kind == "normal":
        mean = float(table.get("mean", base))
        given = [k for k in _SIGMA_KEYS if k in table]
        if len(given) != 1:
            raise SpecError(
                f"{where}: normal needs exactly one of {', '.join(_SIGMA_KEYS)}"
                + (f" (got {', '.join(given)})" if given else "")
            )
        k = given[0]
        s = float(table[k])
        if s < 0:
            raise SpecError(f"{where}.{k}: sigma must be >= 0, got {table[k]!r}")
        if k.endswith("_rel") and mean == 0.0 and s > 0:
            raise SpecError(f"{where}.{k}: a relative sigma needs a non-zero mean (the mean is 0); give sigma")
        sigma = s * (abs(mean) if k.endswith("_rel") else 1.0) / (3.0 if k.startswith("sigma3") else 1.0)
        low, high = float(table.get("low", -math.inf)), float(table.get("high", math.inf))
        if "truncate_sigma" in table:
            if "low" in table or "high" in table:
                raise SpecError(f"{where}.truncate_sigma: give either truncate_sigma or low/high, not both")
            k_s = float(table["truncate_sigma"])
            if k_s <= 0:
                raise SpecError(f"{where}.truncate_sigma: must be > 0, got {table['truncate_sigma']!r}")
            low, high = mean - k_s * sigma, mean + k_s * sigma
        if sigma == 0.0:
            return ScalarDistribution("normal", mean=mean, sigma=0.0)
        if not low < high:
            raise SpecError(f"{where}.low: low must be < high, got low={low} high={high}")
        if not low <= mean <= high:
            raise SpecError(f"{where}.mean: mean {mean} lies outside the truncation bounds [{low}, {high}]")
        return ScalarDistribution("normal", mean=mean, sigma=sigma, low=low, high=high)
    if kind == "uniform":
        halves = [k for k in _HALF_KEYS if k in table]
        if halves:
            if len(halves) > 1 or "low" in table or "high" in table:
                raise SpecError(f"{where}.{halves[0]}: give either low/high or one half_width(_rel)")
            centre = float(table.get("mean", base))
            if halves[0].endswith("_rel") and centre == 0.0:
                raise SpecError(
                    f"{where}.{halves[0]}: a relative half-width needs a non-zero mean (the mean is 0); give half_width"
                )
            h = float(table[halves[0]]) * (abs(centre) if halves[0].endswith("_rel") else 1.0)
            if h <= 0:
                raise SpecError(f"{where}.{halves[0]}: must be > 0, got {table[halves[0]]!r}")
            low, high = centre - h, centre + h
        else:
            if "mean" in table:
                raise SpecError(f"{where}.mean: uniform takes mean only with half_width or half_width_rel")
            if "low" not in table or "high" not in table:
                raise SpecError(f"{where}: uniform needs low and high (or half_width / half_width_rel)")
            low, high = float(table["low"]), float(table["high"])
        if not low < high:
            raise SpecError(f"{where}.low: low must be < high, got low={low} high={high}")
        return ScalarDistribution("uniform", low=low, high=high)
    raise AssertionError(kind)  # pragma: no cover


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Spec:
    """A parsed, validated dispersion spec."""

    origin: str  # file path (or "<string>") used in error messages
    text: str  # verbatim TOML text
    name: str  # stem of the spec file
    base_name: str  # as written in the spec (or the override)
    base: Case
    params: tuple[ParamSpec, ...]
    design: str | None = None
    seed: int | None = None
    description: str = ""
    correlations: tuple[tuple[str, str, float], ...] = ()
    second_order: bool = False

    @property
    def fixed_overrides(self) -> dict:
        return {p.name: p.value for p in self.params if p.dist == "fixed"}

    @property
    def dispersed(self) -> tuple[ParamSpec, ...]:
        return tuple(p for p in self.params if p.dist != "fixed")

    def unit_columns(self) -> list[tuple[str, str]]:
        return [c for p in self.dispersed for c in p.unit_columns()]

    @property
    def dimension(self) -> int:
        return len(self.unit_columns())

    def input_columns(self) -> list[str]:
        return [c for p in self.dispersed for c in p.out_columns()]

    def input_units(self) -> dict[str, str]:
        return {c: _FIELDS[p.name].metadata["unit"] for p in self.dispersed for c in p.out_columns()}

    def to_dict(self) -> dict:
        """Canonical parsed form (JSON-able); two specs with equal to_dict() draw identical samples."""
        return {
            "base": self.base_name,
            "design": self.design,
            "seed": self.seed,
            "params": {p.name: p.to_dict() for p in self.params},
            "correlation": [list(c) for c in self.correlations],
            "second_order": self.second_order,
        }

    def identity(self, case_fields=None) -> str:
        """sha256 of the canonical parsed spec (less its default seed and design, which campaigns record
        as effective values, and the base's name) and the resolved base case (``case_fields``: only these of
        its fields, the identity of a campaign recorded before the others were added)."""
        d = {k: v for k, v in self.to_dict().items() if k not in ("seed", "design", "base")}
        base = case_to_dict(self.base)
        if case_fields is not None:
            base = {k: v for k, v in base.items() if k in set(case_fields)}
        blob = json.dumps({"spec": d, "base_case": base}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()


def case_to_dict(case: Case) -> dict:
    """JSON-able dict of a Case that :func:`mc.model.case.case_from_dict` turns back into an equal Case."""

    def conv(v):
        return [conv(x) for x in v] if isinstance(v, (tuple, list)) else v

    return {f.name: conv(getattr(case, f.name)) for f in dataclasses.fields(Case)}


# ------------------------------------------------------------------------------------------------
def _check_keys(table: dict, allowed: set, where: str) -> None:
    for k in table:
        if k not in allowed:
            raise SpecError(f"{where}.{k}: unknown key (allowed: {', '.join(sorted(allowed))})")


def _component_tables(table: dict, keys: set, ncomp: int, where: str) -> list[dict]:
    """Split a table whose numeric values are scalars or lists of ncomp into ncomp scalar tables."""
    out = [dict() for _ in range(ncomp)]
    for k in keys:
        if k not in table:
            continue
        v = table[k]
        if isinstance(v, list):
            if ncomp == 1:
                raise SpecError(f"{where}.{k}: expected a number for a scalar parameter, got a list")
            if len(v) != ncomp or not all(_is_number(x) for x in v):
                raise SpecError(f"{where}.{k}: expected a number or a list of {ncomp} numbers, got {v!r}")
            vals = [float(x) for x in v]
        elif _is_number(v):
            vals = [float(v)] * ncomp
        else:
            raise SpecError(f"{where}.{k}: expected a number{' or a list of 3' if ncomp > 1 else ''}, got {v!r}")
        if not all(math.isfinite(x) for x in vals):
            raise SpecError(f"{where}.{k}: must be finite, got {v!r}")
        for i in range(ncomp):
            out[i][k] = vals[i]
    return out


def _parse_magnitude(raw, base_mag: float, where: str) -> ScalarDistribution:
    if not isinstance(raw, dict):
        raise SpecError(f'{where}: expected a table like {{ dist = "normal", mean = 0.1, sigma = 0.01, low = 0 }}')
    kind = _ALIASES.get(raw.get("dist", ""), raw.get("dist"))
    if kind not in _KEYS_1D:
        raise SpecError(f"{where}.dist: magnitude dist must be fixed, normal or uniform, got {raw.get('dist')!r}")
    _check_keys(raw, _KEYS_1D[kind] | {"dist"}, where)
    t = _component_tables(raw, _KEYS_1D[kind], 1, where)[0]
    d = _parse_1d(kind, t, base_mag, where)
    lo, _ = d.support
    if lo < 0:
        raise SpecError(f"{where}: a magnitude can be drawn < 0 (min {lo}); truncate with low >= 0")
    return d


@dataclass(frozen=True)
class _ParamTable:
    """One ``[params.X]`` table with what every parser of a distribution kind needs."""

    name: str
    kind: str  # the distribution kind, aliases resolved
    table: dict  # the table as written
    where: str  # error prefix "<file>: params.<name>"
    md: Any  # the Case field's metadata
    shape: Shape
    base_val: Any  # the base case's value of the field
    shared: bool  # triples: one draw for all components
    flag_keys: frozenset  # shared / per_satellite where allowed (triples)


def _parse_param(name: str, table, base: Case, origin: str) -> ParamSpec:
    """The :class:`ParamSpec` of ``[params.<name>]``, by the parser of its distribution kind."""
    where = f"{origin}: params.{name}"
    if name not in _FIELDS:
        raise SpecError(f"{where}: unknown parameter (see `mc params`)")
    if name in PROGRAM_ONLY_FIELDS:
        raise SpecError(
            f"{where}: parameter of the nominal program only; every run flies the program of "
            f"the base case, so a draw would never reach the simulator (set it in the base case)"
        )
    if not isinstance(table, dict):
        raise SpecError(f"{where}: expected a table with a dist key, got {table!r}")
    md = _FIELDS[name].metadata
    shape, kind_t = Shape(md["vec"]), md["kind"]
    raw_kind = table.get("dist")
    if raw_kind is None:
        raise SpecError(f"{where}.dist: missing (one of {', '.join(DIST_KINDS)})")
    kind = _ALIASES.get(raw_kind, raw_kind)
    if kind not in DIST_KINDS:
        raise SpecError(f"{where}.dist: unknown distribution {raw_kind!r} (one of {', '.join(DIST_KINDS)})")
    if kind_t is not float and kind != "fixed":
        raise SpecError(f'{where}.dist: {name} is a {kind_t.__name__}; only dist = "fixed" is allowed')
    shared, flag_keys = _shared_flag(table, shape, where)
    p = _ParamTable(
        name=name,
        kind=kind,
        table=table,
        where=where,
        md=md,
        shape=shape,
        base_val=getattr(base, name),
        shared=shared,
        flag_keys=flag_keys,
    )
    return _PARSERS[kind](p)


def _shared_flag(table: dict, shape: Shape, where: str) -> tuple[bool, frozenset]:
    """(shared, the flag keys allowed): ``shared`` / ``per_satellite`` of a triple (False for a scalar)."""
    if shape not in (Shape.TRIPLE, Shape.DIRECTIONS):
        return False, frozenset()
    if "shared" in table and not isinstance(table["shared"], bool):
        raise SpecError(f"{where}.shared: expected true or false")
    if "per_satellite" in table and not isinstance(table["per_satellite"], bool):
        raise SpecError(f"{where}.per_satellite: expected true or false")
    shared = bool(table.get("shared", False))
    if "per_satellite" in table:
        if "shared" in table and table["per_satellite"] == shared:
            raise SpecError(f"{where}.per_satellite: contradicts shared")
        shared = not table["per_satellite"]
    return shared, frozenset({"shared", "per_satellite"})


def _parse_fixed(p: _ParamTable) -> ParamSpec:
    """``dist = "fixed"``: the value, coerced to the Case field's type in :func:`parse_spec`."""
    _check_keys(p.table, {"dist", "value"} | p.flag_keys, p.where)
    if "value" not in p.table:
        raise SpecError(f"{p.where}.value: fixed needs a value")
    return ParamSpec(p.name, "fixed", p.shape, value=p.table["value"])


def _parse_per_component(p: _ParamTable) -> ParamSpec:
    """``normal`` / ``uniform``: one 1-D distribution per component (1 for a scalar, 3 for a triple)."""
    keys = _KEYS_1D[p.kind]
    _check_keys(p.table, keys | {"dist"} | p.flag_keys, p.where)
    ncomp = 1 if p.shape == Shape.SCALAR else 3
    if p.shape == Shape.DIRECTIONS:
        raise SpecError(f"{p.where}.dist: {p.name} is a set of directions; use sphere, cone or fixed")
    tabs = _component_tables(p.table, keys, ncomp, p.where)
    bases = [float(p.base_val)] if p.shape == Shape.SCALAR else [float(x) for x in p.base_val]
    comps = [_parse_1d(p.kind, t, b, p.where) for t, b in zip(tabs, bases)]
    spec = ParamSpec(p.name, p.kind, p.shape, comps=tuple(comps), shared=p.shared)
    _check_range(spec, p.md, p.where)
    return spec


def _axis_of(v, where: str) -> tuple[float, float, float]:
    """A unit axis from a list of 3 numbers (non-zero)."""
    if not (isinstance(v, list) and len(v) == 3 and all(_is_number(x) for x in v)):
        raise SpecError(f"{where}: expected a list of 3 numbers, got {v!r}")
    if float(np.linalg.norm(np.asarray(v, dtype=float))) < 1e-12:
        raise SpecError(f"{where}: axis must be non-zero")
    return _unit(v)


def _parse_direction(p: _ParamTable) -> ParamSpec:
    """``cone`` / ``sphere``: a 3-D vector field (magnitude and direction) or per-satellite directions."""
    if p.shape == Shape.SCALAR or (p.shape == Shape.TRIPLE and p.name not in VECTOR_FIELDS):
        what = "a scalar" if p.shape == Shape.SCALAR else "a per-satellite triple"
        raise SpecError(
            f"{p.where}.dist: {p.name} is {what}; {p.kind} applies to vectors "
            f"({', '.join(VECTOR_FIELDS)}) and cm_offset_dir"
        )
    allowed = {"dist"} | p.flag_keys
    if p.kind == "cone":
        allowed |= {"axis", "half_angle_deg"}
    if p.shape == Shape.TRIPLE:
        allowed |= {"magnitude"}
        allowed -= {"shared", "per_satellite"}
    _check_keys(p.table, allowed, p.where)
    ha = 180.0
    if p.kind == "cone":
        if "half_angle_deg" not in p.table:
            raise SpecError(f"{p.where}.half_angle_deg: cone needs a half-angle (deg)")
        ha = p.table["half_angle_deg"]
        if not _is_number(ha) or not 0.0 < float(ha) <= 180.0:
            raise SpecError(f"{p.where}.half_angle_deg: expected a number in (0, 180], got {ha!r}")
        ha = float(ha)
    if p.shape == Shape.TRIPLE:
        return _parse_vector_direction(p, ha)
    return _parse_satellite_directions(p, ha)


def _parse_vector_direction(p: _ParamTable, half_angle_deg: float) -> ParamSpec:
    """A 3-D vector field: the axis (default the base direction) and the magnitude (default fixed |base|)."""
    base_vec = np.asarray(p.base_val, dtype=float)
    base_mag = float(np.linalg.norm(base_vec))
    if "axis" in p.table:
        axes = _axis_of(p.table["axis"], f"{p.where}.axis")
    elif base_mag > 0:
        axes = _unit(base_vec)
    elif p.kind == "sphere":
        axes = (0.0, 0.0, 1.0)
    else:
        raise SpecError(f"{p.where}.axis: the base value is zero, so the cone needs an explicit axis")
    if "magnitude" in p.table:
        mag = _parse_magnitude(p.table["magnitude"], base_mag, f"{p.where}.magnitude")
    else:
        mag = ScalarDistribution("fixed", mean=base_mag)
    return ParamSpec(p.name, p.kind, p.shape, axes=axes, half_angle_deg=half_angle_deg, magnitude=mag)


def _parse_satellite_directions(p: _ParamTable, half_angle_deg: float) -> ParamSpec:
    """Directions per satellite: one axis for all, 3 axes, or the base directions."""
    if "axis" in p.table:
        v = p.table["axis"]
        if isinstance(v, list) and len(v) == 3 and all(isinstance(r, list) for r in v):
            axes = tuple(_axis_of(r, f"{p.where}.axis[{i}]") for i, r in enumerate(v))
        else:
            a = _axis_of(v, f"{p.where}.axis")
            axes = (a, a, a)
    else:
        axes = tuple(_unit(r) for r in p.base_val)
    if p.shared and len(set(axes)) > 1:
        raise SpecError(f"{p.where}.shared: one shared direction needs one axis for all satellites")
    return ParamSpec(p.name, p.kind, p.shape, shared=p.shared, axes=axes, half_angle_deg=half_angle_deg)


_PARSERS = {
    "fixed": _parse_fixed,
    "normal": _parse_per_component,
    "uniform": _parse_per_component,
    "cone": _parse_direction,
    "sphere": _parse_direction,
}
"""The parser of each distribution kind (:data:`DIST_KINDS`)."""


def _check_range(p: ParamSpec, md, where: str) -> None:
    for i, (lo, hi) in enumerate(p.support()):
        c = "" if p.shape == Shape.SCALAR else f", component {i + 1}"
        if md["positive"] and lo <= 0:
            raise SpecError(
                f"{where}: can be drawn <= 0 (min {lo}{c}) but {p.name} must be > 0 "
                f"({md['unit']}); truncate with low > 0"
            )
        if md["nonneg"] and lo < 0:
            raise SpecError(
                f"{where}: can be drawn < 0 (min {lo}{c}) but {p.name} must be >= 0 "
                f"({md['unit']}); truncate with low >= 0"
            )
        if p.name in UPPER_LIMITS:
            lim, why = UPPER_LIMITS[p.name]
            if hi >= lim:
                raise SpecError(f"{where}: can be drawn >= {lim} (max {hi}{c}): {why}")


def load_spec(path: str | Path, base: str | Case | None = None) -> Spec:
    """Read and validate a dispersion spec file.

    Parameters
    ----------
    path : str or Path
        The spec (TOML, syntax in this module's docstring).
    base : str or Case, optional
        Overrides the spec's ``base`` key (a built-in case name, a case file, or a Case).

    Returns
    -------
    Spec
        The parsed, validated spec.

    Raises
    ------
    SpecError
        One line ``<file>: <key>: <reason>``.
    """
    p = Path(path)
    return parse_spec(read_input_text(p, "file", SpecError), str(p), base=base)


def parse_spec(text: str, origin: str = "<string>", base: str | Case | None = None) -> Spec:
    """Parse and validate spec text.

    Parameters
    ----------
    text : str
        The spec's TOML text.
    origin : str
        Its file path (or ``"<string>"``): the prefix of error messages and the folder relative case
        files are found in.
    base : str or Case, optional
        Overrides ``base =`` (a Case or a case name/path).

    Returns
    -------
    Spec
        The parsed, validated spec.

    Raises
    ------
    SpecError
        One line ``<file>: <key>: <reason>``.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{origin}: invalid TOML: {exc}") from None
    _check_keys(data, _TOP_KEYS, f"{origin}: spec")
    # -- base case -------------------------------------------------------------------------------
    if isinstance(base, Case):
        base_case, base_name = base, data.get("base", base.name)
    else:
        base_name = base if base is not None else data.get("base")
        if not isinstance(base_name, str) or not base_name:
            raise SpecError(
                f"{origin}: base: expected the name of a built-in case "
                f"({', '.join(builtin_case_names())}) or a case file path"
            )
        ref = base_name
        # one path rule: a path inside a file is relative to that file, one given by the caller (mc run
        # --base on the command line) to the current folder
        if base is None and is_path_ref(ref) and not Path(ref).is_absolute() and origin != "<string>":
            ref = str(Path(origin).parent / ref)
        try:
            base_case = load_case(ref)
        except CaseError as exc:
            raise SpecError(f"{origin}: base: {exc}") from None
    # -- top-level options -----------------------------------------------------------------------
    design = data.get("design")
    if design is not None and design not in DESIGNS:
        raise SpecError(f"{origin}: design: expected one of {', '.join(DESIGNS)}, got {design!r}")
    seed = data.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
        raise SpecError(f"{origin}: seed: expected an integer >= 0, got {seed!r}")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise SpecError(f"{origin}: description: expected a string")
    so = data.get("second_order", False)
    if not isinstance(so, bool):
        raise SpecError(f"{origin}: second_order: expected true or false")
    params_t = data.get("params", {})
    if not isinstance(params_t, dict):
        raise SpecError(f"{origin}: params: expected tables [params.<Case field>]")
    if "name" in params_t:
        raise SpecError(f"{origin}: params.name: the case name is set per run by the campaign")
    params = tuple(_parse_param(k, v, base_case, origin) for k, v in params_t.items())
    fixed = {p.name: p.value for p in params if p.dist == "fixed"}
    if fixed:
        try:
            fc = case_from_dict(fixed, origin, base_case)
        except CaseError as exc:
            msg = str(exc)
            if msg.startswith(f"{origin}: ") and msg[len(origin) + 2 :].split(":")[0].split("[")[0] in fixed:
                msg = f"{origin}: params." + msg[len(origin) + 2 :]
            raise SpecError(msg) from None
        params = tuple(dataclasses.replace(p, value=getattr(fc, p.name)) if p.dist == "fixed" else p for p in params)
    name = Path(origin).stem if origin != "<string>" else "spec"
    spec = Spec(
        origin=origin,
        text=text,
        name=name,
        base_name=base_name,
        base=base_case,
        params=params,
        design=design,
        seed=seed,
        description=desc,
        second_order=so,
    )
    spec = dataclasses.replace(spec, correlations=_parse_correlations(data.get("correlation", []), spec))
    _check_whole(spec)
    return spec


def _parse_correlations(raw, spec: Spec) -> tuple:
    o = spec.origin
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        raise SpecError(f"{o}: correlation: expected [[correlation]] tables with a, b, rho")
    cols = {}
    for p in spec.dispersed:
        if p.dist in ("normal", "uniform"):
            for c, _g in p.unit_columns():
                cols[c] = p
    out, seen = [], set()
    for i, t in enumerate(raw):
        w = f"{o}: correlation[{i}]"
        _check_keys(t, {"a", "b", "rho"}, w)
        for k in ("a", "b"):
            if k not in t:
                raise SpecError(f"{w}.{k}: missing")
            if t[k] not in cols:
                raise SpecError(
                    f"{w}.{k}: {t[k]!r} is not a dispersed normal/uniform draw (one of: {', '.join(cols) or 'none'})"
                )
        if t["a"] == t["b"]:
            raise SpecError(f"{w}.b: a parameter cannot be correlated with itself")
        rho = t.get("rho")
        if not _is_number(rho) or not -1.0 < float(rho) < 1.0:
            raise SpecError(f"{w}.rho: expected a number in (-1, 1), got {rho!r}")
        key = frozenset((t["a"], t["b"]))
        if key in seen:
            raise SpecError(f"{w}: pair {t['a']}, {t['b']} given twice")
        seen.add(key)
        out.append((t["a"], t["b"], float(rho)))
    if out:
        names = sorted({n for a, b, _ in out for n in (a, b)})
        R = np.eye(len(names))
        for a, b, r in out:
            i, j = names.index(a), names.index(b)
            R[i, j] = R[j, i] = r
        if np.linalg.eigvalsh(R).min() <= 1e-10:
            raise SpecError(f"{o}: correlation: the rank-correlation matrix is not positive definite")
    return tuple(out)


def _check_whole(spec: Spec) -> None:
    """Checks that need the whole spec: fixed overrides form a valid case, cross-field limits hold."""
    o = spec.origin
    if spec.correlations and spec.design == "saltelli":
        raise SpecError(f"{o}: correlation: variance-based (saltelli) designs need independent inputs")
    by = {p.name: p for p in spec.params}

    def rng_of(name):
        if name in by and by[name].support():
            ((lo, hi),) = by[name].support()
            return lo, hi
        v = float(getattr(spec.base, name))
        return v, v

    for a, b in CROSS_LIMITS:
        if a in by or b in by:
            (_, ahi), (blo, _) = rng_of(a), rng_of(b)
            if ahi >= blo:
                key = a if a in by else b
                raise SpecError(
                    f"{o}: params.{key}: {a} can be drawn >= {b} (max {a} {ahi} >= min {b} {blo}); "
                    f"the case needs {a} < {b}"
                )
    # the median draw must make a valid case (catches anything the range checks above do not cover)
    data = dict(spec.fixed_overrides)
    for p in spec.dispersed:
        k = len(p.unit_columns())
        vals = p.transform(np.full((1, k), 0.5))[0]
        data[p.name] = _values_to_case(p, vals)
    try:
        case_from_dict(data, o, spec.base)
    except CaseError as exc:
        raise SpecError(f"{o}: params: the median draw is not a valid case: {exc}") from None


def _values_to_case(p: ParamSpec, vals) -> Any:
    """Case value of parameter p from its out_columns values (floats)."""
    vals = [float(v) for v in vals]
    if p.shape == Shape.SCALAR:
        return vals[0]
    if p.shape == Shape.TRIPLE:
        return tuple(vals)
    return tuple(tuple(vals[3 * s : 3 * s + 3]) for s in range(3))
