"""The sweep file of ``mc sweep``: parsed once into a frozen :class:`Sweep` of design points.

A sweep file (``sweeps/*.toml``)::

    description = "..."
    dispersions = "../dispersions/default.toml"  # dispersion spec, relative to this file
    base = "nominal"             # optional: overrides the spec's base case (name or case file)
    n = 40                       # runs per design point (the same n runs at every point)
    seed = 20261215              # optional CRN seed (default: the spec's seed, else 0)
    dispersion_design = "lhs"    # optional sampling design of the scatter (default: the spec's)
    history = "none"             # optional: histories kept per point campaign (mc run --history)
    chunk_size = 5               # optional: runs per chunk (the unit of resume inside a point)
    requirements = "../pipelines/requirements.toml"   # pass/fail criteria (mc check syntax)
    max_failure_rate = 0.05      # allowed failure rate of a design point
    confidence = 0.95            # confidence of the claim (two-sided bounds are drawn at this level)
    follow_nominal = { omega_nominal = "omega_final" }  # requirement parameter -> the point's own
                                                        # nominal program summary field

    until_decided = true         # optional: each point stops at its first sequential verdict (at most n
                                 # runs; needs dispersion_design = "random", as mc run --until-decided)

    [design]
    kind = "grid"                # grid: every combination of the values | lhs | sobol over ranges
    # n_points = 8; seed = 0     # lhs / sobol only
    # refine = 2                 # grid + until_decided: halve the spacing twice where the verdict changes
    [design.params.T_min_N]      # any numeric Case field, program-only ones (p, w, T_min) included
    values = [0.01, 0.1, 0.2]    # grid; lhs / sobol: low = .., high = .. (log = true: log-uniform)

Every key is validated before anything runs (:func:`parse_sweep`, one line naming file, key and reason);
the grid's refinement (:func:`refine_points`) is a function of the sweep and the verdicts alone.
Running it: :mod:`mc.campaign.sweep_run`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mc.errors import reject_unknown_keys
from mc.jsonio import json_default
from mc.model.case import Case, CaseError, Shape, case_from_dict
from mc.paths import read_input_text

from .sampling import resolve_design, resolve_seed
from .spec import Spec, load_spec

__all__ = [
    "SweepError",
    "Sweep",
    "SweepPoint",
    "load_sweep",
    "parse_sweep",
    "point_spec",
    "refine_points",
    "sequential_sweep",
    "NOMINAL_FIELDS",
    "DESIGN_KINDS",
    "MAX_POINTS",
    "MAX_REFINE",
]


DESIGN_KINDS = ("grid", "lhs", "sobol")


NOMINAL_FIELDS = ("omega_final", "omega_final_rel", "t99_s", "tension_max_N", "l_te_m", "propellant_kg")
"""Nominal program summary fields a requirement parameter may follow (``follow_nominal``)."""


_TOP_KEYS = {
    "description",
    "dispersions",
    "base",
    "n",
    "seed",
    "dispersion_design",
    "history",
    "chunk_size",
    "requirements",
    "max_failure_rate",
    "confidence",
    "follow_nominal",
    "design",
    "until_decided",
}


_DESIGN_KEYS = {"kind", "n_points", "seed", "params", "refine"}


MAX_REFINE = 4
"""Most refinement levels of a grid (each halves the spacing: 2^4 = 16 fine steps per coarse step)."""


MAX_POINTS = 10_000
"""Design points of one sweep at most (each is a campaign folder with its own nominal program): checked
before any point is made, so that a 1000 x 1000 grid or n_points = 1e12 is one line, not minutes of
validation or a memory error (issue 29 C.9).  Refinement adds points only where verdicts differ."""


_FORBIDDEN = {"name", "program_case"}


_ABSOLUTE_SPEC_KEYS = {"mean", "low", "high", "value", "axis"}


class SweepError(CaseError):
    """A one-line, user-facing error in a sweep file: ``<file>: <key>: <reason>``."""


@dataclass(frozen=True)
class SweepPoint:
    index: int
    values: dict  # design parameter -> value as given to the Case (float or triple)
    case: Case  # the point's undispersed base case
    fine: tuple = ()  # grid: integer coordinates on the finest grid (coarse index * 2^refine)

    @property
    def dirname(self) -> str:
        return f"p{self.index:03d}"


@dataclass(frozen=True)
class Sweep:
    origin: str
    text: str
    name: str
    spec_path: str
    base: str | None
    n: int
    seed: int
    dispersion_design: str
    history: str
    chunk_size: int | None
    requirements_path: str | None
    requirements_text: str
    max_failure_rate: float
    confidence: float
    follow_nominal: dict
    kind: str
    params: tuple[str, ...]
    units: dict
    points: tuple[SweepPoint, ...]
    description: str = ""
    until_decided: bool = False
    refine: int = 0
    axes: tuple = ()  # grid: the coarse values of each design parameter (refinement interpolates them)

    def identity(self) -> str:
        """sha256 of what decides the sweep's data: spec identity per point, n, seed, design, history
        (and the sequential/refinement settings when used: the refined points follow from them)."""
        d = {
            "points": [[p.values, point_spec(self, p).identity()] for p in self.points],
            "n": self.n,
            "seed": self.seed,
            "design": self.dispersion_design,
            "history": self.history,
            "chunk_size": self.chunk_size,
        }
        if self.until_decided or self.refine:
            d.update(
                until_decided=self.until_decided,
                refine=self.refine,
                requirements=hashlib.sha256(self.requirements_text.encode()).hexdigest(),
                max_failure_rate=self.max_failure_rate,
                confidence=self.confidence,
                follow_nominal=self.follow_nominal,
            )
        blob = json.dumps(d, sort_keys=True, default=json_default)
        return hashlib.sha256(blob.encode()).hexdigest()

    # ---- grid refinement ------------------------------------------------------------------------
    @property
    def fine_step(self) -> int:
        """Fine-grid index steps per coarse step (2^refine)."""
        return 2**self.refine

    def value_at(self, axis: int, i: int):
        """Design value of parameter ``axis`` at fine index i: linear between the coarse values."""
        vals = self.axes[axis]
        s = self.fine_step
        j, r = divmod(i, s)
        if r == 0:
            return vals[j]
        a, b = float(vals[j]), float(vals[j + 1])
        return a + (b - a) * r / s


def _number(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SweepError(f"{where}: expected a number, got {v!r}")
    return float(v)


def _resolve(origin: str, ref: str) -> str:
    p = Path(ref)
    if not p.is_absolute() and origin != "<string>":
        p = Path(origin).parent / p
    return str(p)


def load_sweep(path, until_decided: bool = False) -> Sweep:
    """Read and validate a sweep file.

    A missing, non-regular or binary file is one line (:class:`SweepError`), as every invalid key is.

    Parameters
    ----------
    path : str or Path
        The sweep file (``sweeps/*.toml``; syntax in this module's docstring).
    until_decided : bool
        As the file's key set to true (``mc sweep --until-decided``), applied before validation, so that a
        file with ``design.refine`` and no key of its own is accepted with the flag (issue 29 C.11).

    Returns
    -------
    Sweep
        The validated sweep with its design points.

    Raises
    ------
    SweepError
        One line ``<file>: <key>: <reason>``.
    """
    return parse_sweep(read_input_text(path, "sweep file", SweepError), str(path), until_decided=until_decided)


def _design_values(origin: str, design: dict, fields: dict) -> tuple[str, tuple[str, ...], list[dict]]:
    where = f"{origin}: design"
    if not isinstance(design, dict):
        raise SweepError(f"{where}: expected a table [design]")
    reject_unknown_keys(where, design, _DESIGN_KEYS, SweepError)
    kind = design.get("kind", "grid")
    if kind not in DESIGN_KINDS:
        raise SweepError(f"{where}.kind: expected one of {', '.join(DESIGN_KINDS)}, got {kind!r}")
    params = design.get("params")
    if not isinstance(params, dict) or not params:
        raise SweepError(f"{where}.params: expected at least one [design.params.<Case field>] table")
    names = tuple(params)
    for name in names:
        w = f"{where}.params.{name}"
        if name not in fields:
            raise SweepError(f"{w}: unknown Case field (see `mc params`)")
        if name in _FORBIDDEN:
            raise SweepError(f"{w}: not a design parameter")
        md = fields[name].metadata
        if md["kind"] not in (float, int) or md["vec"] not in (Shape.SCALAR, Shape.TRIPLE):
            raise SweepError(f"{w}: only numeric scalar or per-satellite fields can be swept")
        if not isinstance(params[name], dict):
            raise SweepError(f"{w}: expected a table with values = [...] (grid) or low/high (lhs, sobol)")
    if kind == "grid":
        for k in ("n_points", "seed"):
            if k in design:
                raise SweepError(f"{where}.{k}: only used by lhs / sobol designs")
        axes = []
        for name in names:
            t = params[name]
            w = f"{where}.params.{name}"
            if set(t) - {"values"}:
                raise SweepError(f"{w}.{sorted(set(t) - {'values'})[0]}: a grid takes only values = [...]")
            vals = t.get("values")
            if not isinstance(vals, list) or not vals:
                raise SweepError(f"{w}.values: expected a non-empty list")
            if len(set(map(repr, vals))) != len(vals):
                raise SweepError(f"{w}.values: duplicate values")
            axes.append(vals)
        _check_point_count(math.prod(len(a) for a in axes), where, " x ".join(str(len(a)) for a in axes) + " grid")
        rows = [dict(zip(names, combo)) for combo in itertools.product(*axes)]
        return kind, names, rows
    from scipy.stats import qmc

    n_points = design.get("n_points")
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 2:
        raise SweepError(f"{where}.n_points: expected an integer >= 2, got {n_points!r}")
    _check_point_count(n_points, f"{where}.n_points", kind)
    seed = design.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"{where}.seed: expected an integer >= 0, got {seed!r}")
    lows, highs, logs = [], [], []
    for name in names:
        t = params[name]
        w = f"{where}.params.{name}"
        if set(t) - {"low", "high", "log"}:
            raise SweepError(f"{w}.{sorted(set(t) - {'low', 'high', 'log'})[0]}: {kind} takes low, high, log")
        if fields[name].metadata["kind"] is not float:
            raise SweepError(f"{w}: {kind} designs need a float field")
        lo, hi = _number(t.get("low"), f"{w}.low"), _number(t.get("high"), f"{w}.high")
        lg = t.get("log", False)
        if not isinstance(lg, bool):
            raise SweepError(f"{w}.log: expected true or false")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) or (lg and lo <= 0):
            raise SweepError(f"{w}: need finite low < high{' and low > 0 (log)' if lg else ''}")
        lows.append(math.log(lo) if lg else lo)
        highs.append(math.log(hi) if lg else hi)
        logs.append(lg)
    rng = np.random.default_rng([seed, 0x535750])  # "SWP"
    if kind == "lhs":
        U = qmc.LatinHypercube(len(names), rng=rng).random(n_points)
    else:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            U = qmc.Sobol(len(names), scramble=True, rng=rng).random(n_points)
    X = qmc.scale(U, lows, highs)
    rows = []
    for x in X:
        rows.append({nm: float(math.exp(v) if lg else v) for nm, v, lg in zip(names, x, logs)})
    rows.sort(key=lambda r: tuple(r[nm] for nm in names))
    return kind, names, rows


def _check_point_count(n: int, where: str, what: str) -> None:
    """Refuse more than :data:`MAX_POINTS` design points, before any is made."""
    if n > MAX_POINTS:
        raise SweepError(
            f"{where}: the {what} has {n:.4g} design points, more than the limit of {MAX_POINTS} per sweep "
            f"(each point is a campaign); split the sweep or use fewer values"
        )


def _parse_sequential(
    origin: str, data: dict, kind: str, names, fields: dict, ddesign: str, req_text: str
) -> tuple[bool, int, tuple]:
    """``until_decided``, ``design.refine`` and the grid's coarse values (axes), validated: the sequential
    test needs i.i.d. runs and requirements; refinement needs a grid of increasing float values and
    sequential verdicts."""
    until = data.get("until_decided", False)
    if not isinstance(until, bool):
        raise SweepError(f"{origin}: until_decided: expected true or false, got {until!r}")
    if until and ddesign != "random":
        raise SweepError(
            f"{origin}: until_decided: the sequential test needs i.i.d. runs "
            f'(dispersion_design = "random"), the sweep\'s design is {ddesign}'
        )
    if until and not req_text:
        raise SweepError(f'{origin}: until_decided: needs requirements = "..." to decide on')
    refine = data["design"].get("refine", 0)
    if isinstance(refine, bool) or not isinstance(refine, int) or not 0 <= refine <= MAX_REFINE:
        raise SweepError(f"{origin}: design.refine: expected an integer 0..{MAX_REFINE}, got {refine!r}")
    axes: tuple = ()
    if kind == "grid":
        axes = tuple(tuple(data["design"]["params"][nm]["values"]) for nm in names)
    if refine:
        if kind != "grid":
            raise SweepError(f'{origin}: design.refine: refines a grid (kind = "grid"), not {kind}')
        if not until:
            raise SweepError(
                f"{origin}: design.refine: needs until_decided = true (a refinement decides on "
                f"each point's sequential verdict)"
            )
        for nm, vals in zip(names, axes):
            w = f"{origin}: design.params.{nm}.values"
            if fields[nm].metadata["kind"] is not float:
                raise SweepError(f"{w}: refine interpolates between values, {nm} is not a float field")
            if any(
                isinstance(v, (bool, list)) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in vals
            ):
                raise SweepError(f"{w}: refine needs finite scalar values")
            if any(b <= a for a, b in zip(vals, vals[1:])):
                raise SweepError(f"{w}: refine needs increasing values")
    return until, refine, axes


def parse_sweep(text: str, origin: str = "<string>", until_decided: bool = False) -> Sweep:
    """Parse and validate sweep text; every point's base case and spec are checked before anything runs.

    Parameters
    ----------
    text : str
        The sweep file's TOML text.
    origin : str
        Its path (or ``"<string>"``): the prefix of error messages and the folder relative paths
        (``dispersions``, ``requirements``, a ``base`` case file) are resolved from.
    until_decided : bool
        As ``until_decided = true`` in the file (the CLI flag).

    Returns
    -------
    Sweep
        The validated sweep with its design points.

    Raises
    ------
    SweepError
        One line ``<file>: <key>: <reason>``.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{origin}: invalid TOML: {exc}") from None
    if until_decided:
        data["until_decided"] = True
    reject_unknown_keys(origin, data, _TOP_KEYS, SweepError)
    sp = data.get("dispersions")
    if not isinstance(sp, str) or not sp:
        raise SweepError(f"{origin}: dispersions: expected the path of a dispersion spec (dispersions/*.toml)")
    spec_path = _resolve(origin, sp)
    base = data.get("base")
    if base is not None and not isinstance(base, str):
        raise SweepError(f"{origin}: base: expected a case name or case file path")
    if base is not None and (base.endswith(".toml") or "/" in base):
        base = _resolve(origin, base)
    try:
        spec0 = load_spec(spec_path, base=base)
    except CaseError as exc:
        raise SweepError(f"{origin}: dispersions: {exc}") from None
    n = data.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SweepError(f"{origin}: n: expected the number of runs per point (an integer >= 1), got {n!r}")
    seed = data.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise SweepError(f"{origin}: seed: expected an integer >= 0, got {seed!r}")
    try:
        seed = resolve_seed(spec0, seed)
        ddesign = resolve_design(spec0, data.get("dispersion_design"))
    except CaseError as exc:
        raise SweepError(f"{origin}: dispersion_design: {exc}") from None
    if ddesign == "saltelli":
        raise SweepError(f"{origin}: dispersion_design: saltelli is a sensitivity design; use random, lhs or sobol")
    history = data.get("history", "none")
    if not isinstance(history, str):
        raise SweepError(f"{origin}: history: expected a string (all | none | failed | first:K | ids:...)")
    chunk = data.get("chunk_size")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise SweepError(f"{origin}: chunk_size: expected a positive integer, got {chunk!r}")
    req_text, req_path, mfr, conf, follow = _parse_requirements(origin, data)
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise SweepError(f"{origin}: description: expected a string")
    fields = {f.name: f for f in dataclasses.fields(Case)}
    kind, names, rows = _design_values(origin, data.get("design"), fields)
    until, refine, axes = _parse_sequential(origin, data, kind, names, fields, ddesign, req_text)
    coarse = list(itertools.product(*[range(len(a)) for a in axes])) if kind == "grid" else [()] * len(rows)
    _check_design_params(origin, names, spec0)
    points = [
        _make_point(i, row, names, fields, spec0.base, origin, tuple(c * 2**refine for c in coarse[i]))
        for i, row in enumerate(rows)
    ]
    units = {k: fields[k].metadata["unit"] for k in names}
    name = Path(origin).stem if origin != "<string>" else "sweep"
    sw = Sweep(
        origin=origin,
        text=text,
        name=name,
        spec_path=spec_path,
        base=base,
        n=n,
        seed=seed,
        dispersion_design=ddesign,
        history=history,
        chunk_size=chunk,
        requirements_path=req_path,
        requirements_text=req_text,
        max_failure_rate=mfr,
        confidence=conf,
        follow_nominal=dict(follow),
        kind=kind,
        params=names,
        units=units,
        points=tuple(points),
        description=desc,
        until_decided=until,
        refine=refine,
        axes=axes,
    )
    for p in sw.points:  # every point's spec must validate against its base case
        try:
            point_spec(sw, p)
        except CaseError as exc:
            raise SweepError(f"{origin}: design point {p.index}: {exc}") from None
    return sw


def _parse_requirements(origin: str, data: dict):
    """The sweep file's requirements, verdict level and follow_nominal: (requirements text, its path,
    max_failure_rate, confidence, follow_nominal); each value checked as parse_sweep reports it."""
    req = data.get("requirements")
    req_text, req_path = "", None
    if req is not None:
        if not isinstance(req, str):
            raise SweepError(f"{origin}: requirements: expected a path")
        req_path = _resolve(origin, req)
        if not Path(req_path).is_file():
            raise SweepError(f"{origin}: requirements: {req_path}: file not found")
        req_text = Path(req_path).read_text()
    mfr = _number(data.get("max_failure_rate", 0.01), f"{origin}: max_failure_rate")
    conf = _number(data.get("confidence", 0.95), f"{origin}: confidence")
    if not 0 < mfr < 1 or not 0 < conf < 1:
        raise SweepError(f"{origin}: max_failure_rate, confidence: must be in (0, 1)")
    follow = data.get("follow_nominal", {})
    if not isinstance(follow, dict) or not all(isinstance(v, str) for v in follow.values()):
        raise SweepError(f'{origin}: follow_nominal: expected {{ <requirements parameter> = "<nominal field>" }}')
    for k, v in follow.items():
        if v not in NOMINAL_FIELDS:
            raise SweepError(
                f"{origin}: follow_nominal.{k}: {v!r} is not a nominal program field ({', '.join(NOMINAL_FIELDS)})"
            )
    if follow and not req_text:
        raise SweepError(f'{origin}: follow_nominal: needs requirements = "..."')
    return req_text, req_path, mfr, conf, follow


def _check_design_params(origin: str, names, spec0) -> None:
    """Refuse design parameters the spec sets absolutely, or program parameters of a base that flies
    another case's program (program_case): either would override the design point's value."""
    # a design parameter the spec fixes or disperses around absolute values would override the design
    raw_params = tomllib.loads(spec0.text).get("params", {})
    for name in names:
        t = raw_params.get(name)
        if not isinstance(t, dict):  # absent (or malformed, which the spec parser has refused)
            continue
        keys = set(t)
        if t.get("dist", "normal") in ("fixed", "const") or keys & _ABSOLUTE_SPEC_KEYS:
            raise SweepError(
                f"{origin}: design.params.{name}: the spec {spec0.origin} sets it absolutely "
                f"({', '.join(sorted(keys & _ABSOLUTE_SPEC_KEYS)) or 'fixed'}); a design parameter "
                f"may only be dispersed relative to the point's value (sigma, sigma_rel, half_width, "
                f"truncate_sigma)"
            )
    from mc.model.simulate import PROGRAM_FIELDS

    if spec0.base.program_case and set(names) & set(PROGRAM_FIELDS):
        name = sorted(set(names) & set(PROGRAM_FIELDS))[0]
        raise SweepError(
            f"{origin}: design.params.{name}: the base case flies the program of case "
            f"{spec0.base.program_case!r} (program_case), so a program parameter would not reach "
            f"the controller; sweep from a base without program_case"
        )


def sequential_sweep(sweep: Sweep) -> Sweep:
    """The sweep with ``until_decided`` on (``mc sweep --until-decided``), validated as in the file.

    Parameters
    ----------
    sweep : Sweep
        The sweep as read.

    Returns
    -------
    Sweep
        The same sweep with ``until_decided`` set (itself when already set).

    Raises
    ------
    SweepError
        The dispersion design is not ``random`` (the sequential test needs i.i.d. runs), or the sweep has no
        requirements to decide on.
    """
    if sweep.until_decided:
        return sweep
    if sweep.dispersion_design != "random":
        raise SweepError(
            f"{sweep.origin}: --until-decided: the sequential test needs i.i.d. runs "
            f'(dispersion_design = "random"), the sweep\'s design is {sweep.dispersion_design}'
        )
    if not sweep.requirements_text:
        raise SweepError(f'{sweep.origin}: --until-decided: needs requirements = "..." to decide on')
    return dataclasses.replace(sweep, until_decided=True)


def _make_point(i: int, row: dict, names, fields: dict, base: Case, origin: str, fine: tuple = ()) -> SweepPoint:
    """Design point i: the base case with the row's values (a per-satellite field given one value gets it
    on all three satellites)."""
    vals = {}
    for name, v in row.items():
        if fields[name].metadata["vec"] == Shape.TRIPLE and not isinstance(v, list):
            v = [v, v, v]
        vals[name] = v
    try:
        case = case_from_dict(vals, f"{origin}: design point {i}", base)
    except CaseError as exc:
        raise SweepError(str(exc)) from None
    values = {k: (list(getattr(case, k)) if isinstance(getattr(case, k), tuple) else getattr(case, k)) for k in names}
    case = case.replace(name=f"{base.name}@{_point_label(values)}")
    return SweepPoint(index=i, values=values, case=case, fine=tuple(fine))


def refine_points(sweep: Sweep, known: dict, verdicts: dict, level: int) -> list[tuple[int, ...]]:
    """Fine-grid coordinates of the points that refinement level ``level`` (0-based) adds.

    The cells at spacing s = 2^(refine - level) whose 2^d corners (d the design parameters with more than
    one value) all have verdicts, not all equal, get every point of spacing s/2 inside them that is not
    known yet.

    Parameters
    ----------
    sweep : Sweep
        A grid sweep with ``refine`` > 0.
    known : dict
        Fine coordinates -> point, of every point so far.
    verdicts : dict
        Fine coordinates -> verdict (PASS, FAIL, INCONCLUSIVE or None while undecided).
    level : int
        The refinement level, 0 .. refine - 1.

    Returns
    -------
    list of tuple of int
        The new points' fine coordinates, sorted, so that their order (their indices) is deterministic.
    """
    s = sweep.fine_step >> level
    h = s // 2
    dims = [a for a, vals in enumerate(sweep.axes) if len(vals) > 1]
    top = [(len(vals) - 1) * sweep.fine_step for vals in sweep.axes]
    new = set()
    for c in known:
        if any(c[a] % s or c[a] + s > top[a] for a in dims):
            continue
        corners = []
        for off in itertools.product((0, s), repeat=len(dims)):
            q = list(c)
            for a, o in zip(dims, off):
                q[a] += o
            corners.append(tuple(q))
        vs = [verdicts.get(q) for q in corners]
        if any(v is None for v in vs) or len(set(vs)) == 1:
            continue
        for off in itertools.product((0, h, s), repeat=len(dims)):
            q = list(c)
            for a, o in zip(dims, off):
                q[a] += o
            q = tuple(q)
            if q not in known:
                new.add(q)
    return sorted(new)


def _point_label(values: dict) -> str:
    def f(v):
        if isinstance(v, list):
            v = v[0] if len(set(v)) == 1 else v
        return f"{v:g}" if isinstance(v, float) else str(v)

    return ",".join(f"{k}={f(v)}" for k, v in values.items())


def point_spec(sweep: Sweep, point: SweepPoint) -> Spec:
    """The dispersion spec of one point: the sweep's spec around the point's base case.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    point : SweepPoint
        One of its design points.

    Returns
    -------
    Spec
        The spec every run of the point draws from (the same scatter, seed and design at every point).
    """
    return load_spec(sweep.spec_path, base=point.case)


def _base_of(sweep: Sweep) -> Case:
    """The sweep's undispersed base case (the spec's base, or the sweep's ``base``)."""
    return load_spec(sweep.spec_path, base=sweep.base).base
