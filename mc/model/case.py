"""Case definition: every physical and numerical parameter of one deployment.

A case is a TOML file parsed once into the frozen dataclass :class:`Case`.  Every
field carries its SI unit, its default and its source (Zabolotnov & Chen 2023,
table and row, or "our choice" with the reason) in the field metadata, so that
``mc params`` can list them and validation can name the offending key.

Per-satellite quantities are tuples of three values (satellite 1, 2, 3).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..constants import MU_EARTH_M3PS2, R_EARTH_M
from ..errors import InputError
from ..paths import is_path_ref, read_input_text

__all__ = [
    "Case",
    "Shape",
    "CaseError",
    "load_case",
    "case_from_dict",
    "apply_overrides",
    "parse_override",
    "builtin_case_names",
    "param_table",
]


class CaseError(InputError):
    """A one-line, user-facing error in a case: ``<file>: <key>: <reason>``."""


class Shape(enum.IntEnum):
    """Shape of a Case field's value (the field metadata ``vec``)."""

    SCALAR = 0
    """One number."""
    TRIPLE = 3
    """Three numbers: one per satellite, or the components of a 3-D vector."""
    DIRECTIONS = 33
    """Three 3-D directions, one per satellite (3 lists of 3 numbers)."""


def _p(
    default,
    unit: str,
    source: str,
    doc: str,
    *,
    vec: Shape = Shape.SCALAR,
    positive: bool = False,
    nonneg: bool = False,
    kind: type = float,
    inf_ok: bool = False,
):
    """A Case field; ``inf_ok``: +-inf is a meaningful value (an absent limit), NaN never is."""
    return field(
        default=default,
        metadata=dict(
            unit=unit, source=source, doc=doc, vec=vec, positive=positive, nonneg=nonneg, kind=kind, inf_ok=inf_ok
        ),
    )


T1 = "Zabolotnov & Chen 2023, Table 1"
T2 = "Zabolotnov & Chen 2023, Table 2"
S6 = "Zabolotnov & Chen 2023, section 6"


@dataclass(frozen=True)
class Case:
    """One deployment of the three-satellite tethered triangle (SI units throughout)."""

    name: str = field(
        default="unnamed",
        metadata=dict(unit="-", source="-", doc="case name", vec=Shape.SCALAR, positive=False, nonneg=False, kind=str),
    )
    program_case: str = field(
        default="",
        metadata=dict(
            unit="-",
            source="our choice (section 6 keeps the nominal program under perturbations)",
            doc="case whose nominal program the reels track (4.5); empty: this case itself",
            vec=Shape.SCALAR,
            positive=False,
            nonneg=False,
            kind=str,
        ),
    )
    # --- formation and orbit -------------------------------------------------------------
    masses_kg: tuple = _p(
        (10.0, 10.0, 10.0),
        "kg",
        T1 + ", row 'mass of microsatellites'",
        "satellite masses m1, m2, m3",
        vec=Shape.TRIPLE,
        positive=True,
    )
    altitude_m: float = _p(
        500e3,
        "m",
        T1 + ", row 'altitude of the initial circular orbit'",
        "altitude of the circular orbit of the formation's centre of mass",
        positive=True,
    )
    inclination_deg: float = _p(
        0.0,
        "deg",
        "our choice: the paper writes OXY as the equator and "
        "the nominal motion in the orbit plane; 0 makes OXY the orbit plane",
        "orbit inclination",
    )
    L_d_m: float = _p(500.0, "m", T1 + ", row 'final tether length L_d'", "final tether length", positive=True)
    l0_m: float = _p(
        0.25,
        "m",
        "our choice (paper gives none): one satellite diameter of "
        "separation-mechanism gap between attachment points; see docs/MODEL.md D4",
        "initial tether length = distance between attachment points of the rigid triangle",
        positive=True,
    )
    theta0_deg: float = _p(
        0.0,
        "deg",
        "our choice (paper gives none; the result does not depend on it "
        "to first order because the equilateral triangle feels no gravity-gradient torque)",
        "initial angle of tether 1 (satellite 1 -> 2) from the local vertical",
    )
    # --- separation ------------------------------------------------------------------------
    v_sep_mps: float = _p(
        0.05,
        "m/s",
        T1 + ", row 'relative separation velocities'",
        "magnitude of V_r1 and V_r3 (satellites 1 and 3 relative to satellite 2, along the sides)",
        nonneg=True,
    )
    dv_r1_mps: tuple = _p(
        (0.0, 0.0, 0.0),
        "m/s",
        "our choice: dispersion hook (nominal 0)",
        "perturbation of V_r1 in the initial orbital frame (x radial, y along-track, z normal)",
        vec=Shape.TRIPLE,
    )
    dv_r3_mps: tuple = _p(
        (0.0, 0.0, 0.0),
        "m/s",
        "our choice: dispersion hook (nominal 0)",
        "perturbation of V_r3 in the initial orbital frame",
        vec=Shape.TRIPLE,
    )
    sep_impulse_at_attachment: bool = _p(
        False,
        "-",
        "our reading of (5.2) vs the text of section 5, docs/MODEL.md D11",
        "apply the separation impulses (5.3) at the tether "
        "attachment points (literal (5.2)); false: along lines through the "
        "sphere centres, so that only the static asymmetry makes a moment",
        kind=bool,
    )
    omega0_radps: tuple = _p(
        (0.0, 0.0, 0.1),
        "1/s",
        T2 + ", row 'initial angular velocities omega_x,y,z' (Table 1 gives the magnitude 0.1)",
        "absolute angular velocity of the rigid triangle before separation, in the "
        "triangle frame (x along tether 1, z along the orbit normal)",
        vec=Shape.TRIPLE,
    )
    # --- thrust ------------------------------------------------------------------------------
    thrust_N: tuple = _p(
        (1.0, 1.0, 1.0),
        "N",
        T1 + ", row 'engine thrust F'",
        "thrust magnitudes F1, F2, F3",
        vec=Shape.TRIPLE,
        nonneg=True,
    )
    phi_deg: tuple = _p(
        (100.0, 100.0, 100.0),
        "deg",
        T1 + ", row 'angles phi_1,2,3' (sign: docs/MODEL.md D2)",
        "thrust angle from the satellite's tether (body x axis), measured away from the "
        "other tether, i.e. against the spin",
        vec=Shape.TRIPLE,
    )
    t_e_s: float = _p(150.0, "s", T1 + ", row 'engine cut-off time t_e'", "engine cut-off time", positive=True)
    isp_mps: float = _p(
        20000.0,
        "m/s",
        "Zabolotnov & Chen 2023, section 3 (I_y = 20000 m/s)",
        "effective exhaust velocity (specific impulse I_y)",
        positive=True,
    )
    # --- nominal program tension law (3.1) ---------------------------------------------------
    p_kgps2: float = _p(
        0.15,
        "kg/s^2",
        T1 + ", row 'feedback coefficients p' printed as 15; read as 0.15 "
        "(p and w swapped in print), see docs/MODEL.md D1",
        "stiffness feedback p of (3.1)",
        nonneg=True,
    )
    w_kgps: float = _p(
        15.0,
        "kg/s",
        T1 + ", row 'feedback coefficients w' printed as 0.15; read as 15, see docs/MODEL.md D1",
        "damping feedback w of (3.1)",
        positive=True,
    )
    T_min_N: float = _p(
        0.01, "N", T1 + ", row 'tension limit T_min'", "tension floor of the nominal program", nonneg=True
    )
    # --- tethers and reels (section 4) -------------------------------------------------------
    tether_diameter_m: float = _p(0.6e-3, "m", T2 + ", row 'tether diameter'", "tether diameter", positive=True)
    E_Pa: float = _p(25e9, "Pa", T2 + ", row 'Young modulus'", "Young's modulus of the tether", positive=True)
    m_e_kg: float = _p(
        0.2, "kg", T2 + ", row 'inertia coefficient m_e'", "reel inertia coefficient of (4.4)", positive=True
    )
    p_g_kgps2: float = _p(7.8, "kg/s^2", T2 + ", row 'feedback p_g'", "reel position feedback of (4.5)", nonneg=True)
    w_g_kgps: float = _p(1.5, "kg/s", T2 + ", row 'feedback w_g'", "reel rate feedback of (4.5)", nonneg=True)
    reel_stop_on_slack: bool = _p(
        True,
        "-",
        "Zabolotnov & Chen 2023, section 4 ('if L_k' <= 0 or T_k <= 0 the release stops: L_k' = L_k'' = 0')",
        "stop a reel (L' = 0) when its tether goes slack; false: stop only when L' reaches 0",
        kind=bool,
    )
    U_min_N: float = _p(
        -math.inf,
        "N",
        "Zabolotnov & Chen 2023, (4.5) as printed (unlimited); our extension, docs/MODEL.md D12 (0: a pure brake, D10)",
        "lower limit of the reel force U_k of (4.5): "
        "-U_min_N is the largest force with which the mechanism can push tether out",
        inf_ok=True,
    )
    U_max_N: float = _p(
        math.inf,
        "N",
        "Zabolotnov & Chen 2023, (4.5) as printed (unlimited); our extension, docs/MODEL.md D12",
        "upper limit of the reel force U_k of (4.5): the largest braking force of the mechanism",
        inf_ok=True,
    )
    tether_damping_Ns: float = _p(
        0.0,
        "N s",
        "Zabolotnov & Chen 2023, (4.2) is purely elastic (0); our extension, "
        "docs/MODEL.md D16: braided tethers damp (Kelvin-Voigt)",
        "tether material damping c_d = eta S: T = C_s eps + c_d eps' while taut "
        "(eps the strain); the breathing triangle's damping ratio is "
        "c_d / (2 sqrt(C_s m_k L / 3)), m_k a satellite's mass (343 N s: 0.05 at L = 500 m)",
        nonneg=True,
    )
    tether_nodes: int = _p(
        0,
        "-",
        "our extension (issue 27; the paper neglects the tethers' mass, section 2): 0 is the paper's "
        "massless tether (4.2); docs/MODEL.md D20",
        "interior nodes per tether of the lumped-mass tether (0: massless, the paper); the nodes are "
        "switched on at the deployer as the reel pays tether out",
        nonneg=True,
        kind=int,
    )
    tether_density_kg_m: float = _p(
        2.13e-4,
        "kg/m",
        "braided Dyneema SK75 line, 592 g per 1000 m at 1 mm (R. Moore, kitesite.com.au/kiterecord/"
        "Dyneema.html) scaled by d^2 to 0.6 mm; docs/MODEL.md D20",
        "linear density rho of the tethers (used when tether_nodes > 0)",
        positive=True,
    )
    # --- satellites ---------------------------------------------------------------------------
    D_m: float = _p(
        0.25,
        "m",
        "our choice (paper gives none): sphere of 10 kg at ~1.2 g/cm^3 bulk density, "
        "like a CubeSat's 1.33 kg per litre; see docs/MODEL.md D4",
        "satellite sphere diameter",
        positive=True,
    )
    dD_over_D: tuple = _p(
        (0.0, 0.0, 0.0),
        "-",
        S6 + " (perturbed case uses 0.1)",
        "static asymmetry: centre-of-mass offset from the sphere centre over D",
        vec=Shape.TRIPLE,
        nonneg=True,
    )
    cm_offset_dir: tuple = _p(
        ((0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0)),
        "-",
        "our choice (paper gives no direction): body +y; normalised on use",
        "direction of the centre-of-mass offset in each satellite's body axes",
        vec=Shape.DIRECTIONS,
    )
    inertia_asym: tuple = _p(
        (0.0, 0.0, 0.0),
        "-",
        S6 + " (perturbed case uses |Jz-Jy|/Js = 0.1)",
        "inertial asymmetry |J_z - J_y| / J_s (J_y = J_s(1-a/2), J_z = J_s(1+a/2))",
        vec=Shape.TRIPLE,
        nonneg=True,
    )
    # --- run control --------------------------------------------------------------------------
    t_end_s: float = _p(
        2000.0,
        "s",
        "our choice: > t99 of the nominal program plus several tension "
        "oscillation periods, so that the settled formation is seen (>= 1500 s)",
        "end time of the simulation",
        positive=True,
    )
    n_out: int = _p(
        0,
        "-",
        "our choice: 0 selects the two-step grid below (dense during deployment)",
        "number of points of a uniform output grid on [0, t_end]; 0: steps dt_out_deploy_s up to "
        "t_settle, then dt_out_settled_s",
        nonneg=True,
        kind=int,
    )
    dt_out_deploy_s: float = _p(
        0.5,
        "s",
        "our choice: resolves the stick-slip cycles and snap loads of the "
        "deployment phase (interval extremes are kept anyway)",
        "largest output step up to t_settle (with n_out = 0)",
        positive=True,
    )
    dt_out_settled_s: float = _p(
        10.0,
        "s",
        "our choice: several points per tension oscillation period of the "
        "settled triangle (interval extremes are kept anyway)",
        "largest output step after t_settle (with n_out = 0)",
        positive=True,
    )
    rtol: float = _p(
        1e-7,
        "-",
        "our choice: the tolerance sweep of benchmarks/bench_simulate.py (docs/MODEL.md); "
        "at 1e-6 one stick-slipping run in 100 ends on a different branch",
        "relative tolerance of the integrator",
        positive=True,
    )
    high_order: bool = _p(
        True,
        "-",
        "our choice (docs/MODEL.md D19): benchmarks/high_order.py measured DOP853 "
        "for the controller's steps at 0.73-0.76x the integrator time of DOPRI5 on clean runs, 0.85x "
        "on nominal, 0.93-0.99x on stick-slipping ones, results within the tolerance",
        "take the step-size controller's steps with the DOP853 pair (false: DOPRI5 only); steps cut "
        "to an anticipated switch are DOPRI5 steps either way",
        kind=bool,
    )
    atol_pos_m: float = _p(
        1e-6,
        "m",
        "our choice: positions relative to the reference orbit (Encke); "
        "velocities and reel rates get 1e-2 of it per second, DCM entries and body rates "
        "1e-3 of it (per m, per s), see docs/MODEL.md",
        "absolute tolerance on positions relative to the reference orbit",
        positive=True,
    )
    # --- per-run budgets: deterministic (counts, not seconds), so a run gets the same status on any machine
    max_rhs_evals: int = _p(
        100_000_000,
        "-",
        "our choice: ~37x the ~2.7e6 evaluations of the paper_table run "
        "at the default tolerance (docs/MODEL.md cost figures); a run that needs more is a "
        "failed row (status 2 max_rhs_evals), never an endless one",
        "budget of right-hand-side evaluations of one geocentric run",
        positive=True,
        kind=int,
    )
    max_events: int = _p(
        2_000_000,
        "-",
        "our choice: ~18x the ~1.1e5 located mode switches of the paper_table "
        "run; more means chatter (Zeno-like), a failed row (status 4 too_many_events)",
        "budget of located events (reel lock/unlock, taut/slack) of one geocentric run",
        positive=True,
        kind=int,
    )
    nominal_max_rhs_evals: int = _p(
        1_000_000,
        "-",
        "our choice: ~9x the ~1.1e5 evaluations of the built-in "
        "cases' nominal programs (t_end_s = 2000 s); SciPy DOP853 spends ~10 us each, "
        "so a program that cannot be built fails in ~10 s with a one-line error",
        "budget of right-hand-side evaluations of the nominal program (planar Lagrange model)",
        positive=True,
        kind=int,
    )

    # ------------------------------------------------------------------------------------------
    @property
    def m_total_kg(self) -> float:
        return float(sum(self.masses_kg))

    @property
    def R0_m(self) -> float:
        """Radius of the reference circular orbit, m."""
        return R_EARTH_M + self.altitude_m

    @property
    def omega_orb_radps(self) -> float:
        """Orbital rate sqrt(mu/R^3) of the circular orbit, 1/s (section 2, eq 2.4)."""
        return math.sqrt(MU_EARTH_M3PS2 / self.R0_m**3)

    @property
    def C_s_N(self) -> float:
        """Tether stiffness C_s = E S (eq 4.2), N."""
        return self.E_Pa * math.pi * self.tether_diameter_m**2 / 4.0

    def replace(self, **kw) -> "Case":
        return dataclasses.replace(self, **kw)


_FIELDS = {f.name: f for f in dataclasses.fields(Case)}


def _coerce(key: str, value: Any, origin: str):
    f = _FIELDS[key]
    md = f.metadata
    vec = md["vec"]
    kind = md["kind"]

    def num(v, k=key):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise CaseError(f"{origin}: {k}: expected a number, got {v!r}")
        x = float(v)
        if not math.isfinite(x) and not (md.get("inf_ok") and not math.isnan(x)):
            raise CaseError(f"{origin}: {k}: must be finite, got {v!r}")
        if md["positive"] and x <= 0:
            raise CaseError(f"{origin}: {k}: must be > 0 ({md['unit']}), got {v!r}")
        if md["nonneg"] and x < 0:
            raise CaseError(f"{origin}: {k}: must be >= 0 ({md['unit']}), got {v!r}")
        return x

    if kind is str:
        if not isinstance(value, str):
            raise CaseError(f"{origin}: {key}: expected a string, got {value!r}")
        return value
    if kind is bool:
        if not isinstance(value, bool):
            raise CaseError(f"{origin}: {key}: expected true or false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, float) and value.is_integer():  # 5e6 in TOML is a float
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise CaseError(f"{origin}: {key}: expected an integer, got {value!r}")
        if md["positive"] and value <= 0:
            raise CaseError(f"{origin}: {key}: must be > 0, got {value!r}")
        if md["nonneg"] and value < 0:
            raise CaseError(f"{origin}: {key}: must be >= 0, got {value!r}")
        return int(value)
    if vec == Shape.SCALAR:
        return num(value)
    if vec == Shape.TRIPLE:
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise CaseError(f"{origin}: {key}: expected a list of 3 numbers ({md['unit']}), got {value!r}")
        return tuple(num(v, f"{key}[{i}]") for i, v in enumerate(value))
    if vec == Shape.DIRECTIONS:
        if (
            not isinstance(value, (list, tuple))
            or len(value) != 3
            or not all(isinstance(r, (list, tuple)) and len(r) == 3 for r in value)
        ):
            raise CaseError(f"{origin}: {key}: expected 3 lists of 3 numbers, got {value!r}")
        rows = tuple(tuple(num(v, f"{key}[{i}][{j}]") for j, v in enumerate(r)) for i, r in enumerate(value))
        for i, r in enumerate(rows):
            if math.sqrt(sum(c * c for c in r)) < 1e-12:
                raise CaseError(f"{origin}: {key}[{i}]: direction must be non-zero")
        return rows
    raise AssertionError(vec)  # pragma: no cover


def _check_consistency(case: Case, origin: str) -> None:
    if case.l0_m >= case.L_d_m:
        raise CaseError(f"{origin}: l0_m: initial tether length must be below L_d_m ({case.l0_m} >= {case.L_d_m})")
    if case.t_e_s >= case.t_end_s:
        raise CaseError(f"{origin}: t_e_s: cut-off time must precede t_end_s ({case.t_e_s} >= {case.t_end_s})")
    if case.n_out == 1:
        raise CaseError(f"{origin}: n_out: need 0 (two-step grid) or at least 2 output points, got 1")
    if not case.U_min_N <= case.U_max_N or case.U_min_N == math.inf or case.U_max_N == -math.inf:
        raise CaseError(
            f"{origin}: U_min_N: reel force limits need U_min_N <= U_max_N, U_min_N < inf and "
            f"U_max_N > -inf (got {case.U_min_N}, {case.U_max_N})"
        )
    for i, a in enumerate(case.inertia_asym):
        if a >= 2.0:
            raise CaseError(f"{origin}: inertia_asym[{i}]: must be < 2 so that J_y > 0, got {a}")
    for i, a in enumerate(case.dD_over_D):
        if a >= 0.5:
            raise CaseError(f"{origin}: dD_over_D[{i}]: centre of mass must stay inside the sphere (< 0.5), got {a}")


def case_from_dict(data: dict, origin: str = "<dict>", base: Case | None = None) -> Case:
    """Build a validated :class:`Case` from a flat mapping; unknown keys are errors."""
    kw = {}
    for key, value in data.items():
        if key == "brake_only_force":
            raise CaseError(
                f"{origin}: {key}: replaced by the reel force limits; a pure brake is "
                f"U_min_N = 0 (see `mc params`, docs/MODEL.md D12)"
            )
        if key not in _FIELDS:
            raise CaseError(f"{origin}: {key}: unknown parameter (see `mc params`)")
        kw[key] = _coerce(key, value, origin)
    case = dataclasses.replace(base, **kw) if base is not None else Case(**kw)
    _check_consistency(case, origin)
    return case


def _case_dir():
    return resources.files("mc.model") / "data" / "cases"


def builtin_case_names() -> list[str]:
    return sorted(p.name[:-5] for p in _case_dir().iterdir() if p.name.endswith(".toml"))


def load_case(name_or_path: str | Path) -> Case:
    """Load a built-in case by name or a TOML case file by path.

    A case file may say ``base = "<builtin name>"`` to start from another case.

    Parameters
    ----------
    name_or_path : str or Path
        A built-in case name (``mc params`` lists the fields; built-in: nominal, paper_table, ...) or the
        path of a TOML case file.

    Returns
    -------
    Case
        The validated case (SI units throughout).

    Raises
    ------
    CaseError
        One line ``<file>: <key>: <reason>`` (an unknown name lists the built-in cases).
    """
    s = str(name_or_path)
    p = Path(s)
    if s.endswith(".toml") or p.exists():
        origin, text = str(p), read_input_text(p, "file", CaseError)
    else:
        res = _case_dir() / f"{s}.toml"
        if not res.is_file():
            raise CaseError(f"{s}: unknown case (built-in: {', '.join(builtin_case_names())})")
        origin, text = f"case:{s}", res.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{origin}: invalid TOML: {exc}") from None
    base = None
    if "base" in data:
        bname = data.pop("base")
        if not isinstance(bname, str):
            raise CaseError(f"{origin}: base: expected a case name")
        if origin == str(p) and is_path_ref(bname) and not Path(bname).is_absolute():
            bname = str(p.parent / bname)  # one path rule: relative to the case file that names it
        try:
            base = load_case(bname)
        except CaseError as exc:
            raise CaseError(f"{origin}: base: {exc}") from None
    data.setdefault("name", p.stem if origin == str(p) else s)
    return case_from_dict(data, origin, base)


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``key=value`` where value is a TOML value (``t_e_s=140``, ``masses_kg=[8,10,12]``)."""
    if "=" not in text:
        raise CaseError(f"--set {text}: expected key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # bare word -> string
    return key, value


def apply_overrides(case: Case, overrides: list[str]) -> Case:
    data = dict(parse_override(o) for o in overrides)
    return case_from_dict(data, "--set", base=case) if data else case


def param_table(case: Case) -> list[dict]:
    """Rows (name, value, unit, default, source, doc) for ``mc params``."""
    defaults = Case()
    rows = []
    for f in dataclasses.fields(Case):
        rows.append(
            dict(
                name=f.name,
                value=getattr(case, f.name),
                unit=f.metadata["unit"],
                default=getattr(defaults, f.name),
                source=f.metadata["source"],
                doc=f.metadata["doc"],
            )
        )
    return rows
