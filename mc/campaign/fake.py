"""A cheap, deterministic stand-in for :func:`mc.model.simulate.run_case` (tests and benchmarks).

It lives in the package (not in tests/) so that process-pool and dask workers can import it.
:class:`FakeRunner` checks the campaign machinery (which values reach the runner, failures, budgets);
:class:`SyntheticRunner` makes datasets for the analysis tests: plausible values for every column of
the output contract with run-to-run scatter, and violations planted in given runs, so that a test knows
the number of failures of each requirement exactly.

FakeRunner's summary values are smooth functions of the case (masses, spins, thrust, ...) so that
sensitivity tools see structure; ``echo = True`` adds the full received case as JSON
(``case_json``, stored in the dataset's ``extra_json`` column) so tests can prove each dispersed
value reached the runner.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass

import numpy as np

from mc.outputs import SUMMARY

from .types import RunOutput

__all__ = [
    "FakeRunner",
    "SyntheticRunner",
    "ReferenceRunner",
    "REFERENCE_FUNCTIONS",
    "VIOLATIONS",
    "run_id_of",
    "LimitStateRunner",
    "LimitStateBatches",
    "LIMIT_STATES",
    "exact_pf",
    "beta_for",
]


def run_id_of(case) -> int:
    """The campaign run id encoded in the case name ``<spec>#<id>``.

    Parameters
    ----------
    case : Case
        A case built by :func:`mc.campaign.sampling.case_for_run`.

    Returns
    -------
    int
        The run id; -1 when the name has none.
    """
    name = getattr(case, "name", "")
    try:
        return int(name.rsplit("#", 1)[1])
    except (IndexError, ValueError):
        return -1


def _scalar_of(case, name: str) -> float:
    """A Case field as one number (a per-satellite triple: its first value)."""
    v = getattr(case, name)
    return float(v[0]) if isinstance(v, tuple) else float(v)


def _fake_omega(case) -> float:
    """FakeRunner's made-up "final spin": angular momentum grows with thrust impulse, shrinks with mass."""
    m = np.asarray(case.masses_kg, dtype=float)
    w0 = np.asarray(case.omega0_radps, dtype=float)
    F = np.asarray(case.thrust_N, dtype=float)
    phi = np.asarray(case.phi_deg, dtype=float)
    return float(
        np.linalg.norm(w0) * 0.2
        + 1e-3 * F.sum() * case.t_e_s / m.sum() * math.sin(math.radians(phi.mean())) / (1.0 + case.E_Pa / 1e12)
    )


@dataclass(frozen=True)
class FakeRunner:
    sleep_s: float = 0.0  # sleep per run (kill/progress tests)
    fail_ids: frozenset = frozenset()  # runs that return status 3 (a simulator-level failure)
    raise_ids: frozenset = frozenset()  # runs that raise RuntimeError
    slow_ids: frozenset = frozenset()  # runs that sleep slow_s instead of sleep_s
    slow_s: float = 0.0
    n_out: int | None = 21  # history length (None: the case's n_out)
    echo: bool = False  # add case_json to the summary
    busy_s: float = 0.0  # burn this much CPU per run (benchmarks: a stand-in for work)
    fail_if_below: tuple = ()  # (a, b): the run does not form when case.a < case.b -- with a
    # uniform(0, 1) draw of a and a design value b, P(fail) = b exactly
    fail_above_line: tuple = ()  # (a, b, c): the run does not form when case.a + case.b > c -- a known
    # straight PASS/FAIL boundary in the plane of two design values
    exit_ids: frozenset = frozenset()  # runs that end their process (os._exit(70)): a crash a backend must report

    def program_summary(self, base) -> dict:
        """The fake "nominal program" of the campaign's base case (what requirements' ``nominal.X`` name)."""
        return {"omega_final": _fake_omega(base)}

    def __call__(self, case) -> RunOutput:
        rid = run_id_of(case)
        if rid in self.exit_ids:
            import os

            os._exit(70)
        if rid in self.raise_ids:
            raise RuntimeError(f"fake failure in run {rid}\nsecond line that must not reach the table")
        delay = self.slow_s if rid in self.slow_ids else self.sleep_s
        if delay:
            time.sleep(delay)
        if self.busy_s:
            t_end = time.perf_counter() + self.busy_s
            x = 0.0
            while time.perf_counter() < t_end:
                x += math.sqrt(x + 1.0)
        m = np.asarray(case.masses_kg, dtype=float)
        w0 = np.asarray(case.omega0_radps, dtype=float)
        F = np.asarray(case.thrust_N, dtype=float)
        dD = np.asarray(case.dD_over_D, dtype=float)
        asym = np.asarray(case.inertia_asym, dtype=float)
        omega_final = _fake_omega(case)
        side = case.L_d_m * (1.0 + 0.01 * (F - F.mean()) + 1e-3 * (m - m.mean()))
        alpha_max = float(5.0 + 100.0 * dD.sum() + 20.0 * asym.sum() + 50.0 * abs(w0[0]) + 50.0 * abs(w0[1]))
        failed = rid in self.fail_ids
        below = bool(self.fail_if_below) and getattr(case, self.fail_if_below[0]) < getattr(case, self.fail_if_below[1])
        if self.fail_above_line:
            a, b, c = self.fail_above_line
            below = below or _scalar_of(case, a) + _scalar_of(case, b) > c
        n = self.n_out or case.n_out or 21  # case.n_out = 0: the two-step grid, not known here
        t = np.linspace(0.0, case.t_end_s, n)
        summary = {
            "status": 3 if failed else 0,
            "fail_reason": "fake: integration failure" if failed else "",
            "omega_final": omega_final,
            "omega_final_rel": omega_final / 0.02,
            "side_final_1": float(side[0]),
            "side_final_2": float(side[1]),
            "side_final_3": float(side[2]),
            "alpha_max_deg": alpha_max,
            "alpha_prev_dev_max_deg": 0.5 * alpha_max,
            "alpha_max_all_deg": 1.5 * alpha_max,
            "alpha_prev_dev_max_all_deg": 0.75 * alpha_max,
            "tension_max_N": float(F.max() * 3.0 + case.m_e_kg),
            "tension_min_after_deploy_N": float(0.01 + 0.001 * m.min()),
            "slack_events_after_deploy": int(alpha_max > 10.0),
            "dist_min_m": float(case.l0_m + 0.01 * case.v_sep_mps),
            "formed": not failed and not below and alpha_max < 30.0,
            "steps": 1000 + rid % 7,
            "rejected": rid % 3,
            "rhs_evals": 6000 + 6 * (rid % 7),
            "wall_s": 1e-3 + self.busy_s,  # nominal, deterministic (tests compare it)
        }
        for o in SUMMARY:  # every other contract column: a deterministic made-up value
            if o.name not in summary:
                summary[o.name] = (
                    rid % 5
                    if o.dtype.startswith("int")
                    else (rid % 2 == 0)
                    if o.dtype == "bool"
                    else float(rid % 11) * 0.1
                )
        if self.echo:
            summary["case_json"] = json.dumps(dataclasses.asdict(case))
        hist = {"t": t, "omega": omega_final * (1.0 - np.exp(-t / 100.0))}
        for k in (1, 2, 3):
            a = alpha_max * np.sin(t / 50.0 + k) * np.exp(-t / 500.0)
            T = F[k - 1] * (1.0 + 0.1 * np.cos(t / 30.0))
            for name, v in ((f"alpha_{k}", a), (f"alpha_prev_{k}", 60.0 + 0.5 * a), (f"T_{k}", T)):
                hist[f"{name}_min"] = v - 0.01 * abs(v)
                hist[f"{name}_max"] = v + 0.01 * abs(v)
            hist[f"L_{k}"] = case.l0_m + (case.L_d_m - case.l0_m) * (1.0 - np.exp(-t / 200.0))
        return RunOutput(summary=summary, history=hist)


OMEGA_NOM_RADPS = 0.0151
"""SyntheticRunner's typical final spin (1/s), near the nominal programs' 0.0149."""

VIOLATIONS = {
    "failed": "status 3 (integration failure): no outputs, history truncated; fails every requirement",
    "not_formed": "formed = False",
    "short_tether": "all three sides 10 % short (equal, so the triangle stays equilateral)",
    "spread": "side 1 is 2 % short, sides 2-3 at L_d: 2.04 % spread (the tether_length and equilateral checks)",
    "spin": "omega_final 25 % below the typical final spin (the synthetic nominal program's): margin -25 % of the 20 % band",
    "alpha": "alpha_max_deg = 45",
    "alpha_prev": "alpha_prev_dev_max_deg = 40",
    "slack": "slack_events_after_deploy = 2",
    "collision": "dist_min_m = 0.1",
    "reel_push": "reel 1 pushes tether out with 300 N (the unclamped (4.5) in stick-slip)",
    "reel_brake": "reel 2 brakes with 12 N",
    "reel_power": "reel 3 absorbs 2300 W",
}
"""Kinds of planted violation of :class:`SyntheticRunner` -> what the run reports."""

_PLANTED = {
    "not_formed": lambda L_d: {"formed": False},
    "short_tether": lambda L_d: {"side_final_1": 0.9 * L_d, "side_final_2": 0.9 * L_d, "side_final_3": 0.9 * L_d},
    "spread": lambda L_d: {"side_final_1": 0.98 * L_d, "side_final_2": L_d, "side_final_3": L_d},
    "spin": lambda L_d: {"omega_final": 0.75 * OMEGA_NOM_RADPS},
    "alpha": lambda L_d: {"alpha_max_deg": 45.0},
    "alpha_prev": lambda L_d: {"alpha_prev_dev_max_deg": 40.0},
    "slack": lambda L_d: {"slack_events_after_deploy": 2},
    "collision": lambda L_d: {"dist_min_m": 0.1},
    "reel_push": lambda L_d: {"reel_push_max_1_N": 300.0},
    "reel_brake": lambda L_d: {"reel_brake_max_2_N": 12.0},
    "reel_power": lambda L_d: {"reel_power_max_3_W": 2300.0},
}
"""The summary values each planted violation (other than "failed") sets, given L_d (m)."""


@dataclass(frozen=True)
class SyntheticRunner:
    """Plausible outputs for every column of the output contract (mc/outputs.py), without simulating.

    Each run's values are smooth functions of its case (final spin driven by the spin-up rate
    omega0_radps[2], the mean thrust and the cut-off time t_e_s; alpha by dD_over_D; alpha_prev by
    inertia_asym; stick-slip and reel demand by the thrust scatter) plus scatter from a generator seeded by
    (seed, run id), so a run gives the same outputs whichever chunk or worker flies it.  ``violate`` plants
    known violations: pairs (kind, run ids) with the kinds of :data:`VIOLATIONS`.  Histories: ``n_out``
    points on [0, t_end_s] of every history channel, consistent with the summary (degrees for angles).
    """

    seed: int = 0
    n_out: int = 41
    violate: tuple = ()  # ((kind, (run ids...)), ...)

    T_SETTLE_S = 250.0 * math.log(100.0)  # where the synthetic tether length reaches 0.99 L_d

    def __post_init__(self):
        for kind, _ in self.violate:
            if kind not in VIOLATIONS:
                raise ValueError(f"SyntheticRunner: unknown violation {kind!r} (one of {', '.join(VIOLATIONS)})")

    def kinds(self, rid: int) -> set:
        return {kind for kind, ids in self.violate if rid in ids}

    def program_summary(self, base) -> dict:  # noqa: ARG002 - the same for every base case
        """The synthetic "nominal program" (what requirements' ``nominal.X`` name): its final spin is the
        typical one of the runs and its t99 their settling time."""
        return {"omega_final": OMEGA_NOM_RADPS, "t99_s": self.T_SETTLE_S}

    def __call__(self, case) -> RunOutput:
        rid = run_id_of(case)
        rng = np.random.default_rng([self.seed, rid + 1])
        F = np.asarray(case.thrust_N, dtype=float)
        thrust = F.mean()
        omega = OMEGA_NOM_RADPS * (
            1.0
            + 0.6 * (case.omega0_radps[2] - 0.1) / 0.1
            + 0.8 * (thrust - 1.0)
            + 0.6 * (case.t_e_s - 150.0) / 150.0
            + 0.004 * rng.standard_normal()
        )
        L_d = case.L_d_m
        sides = L_d * (1.0 + 0.0015 * rng.standard_normal(3))
        amax = 4.0 + 80.0 * float(np.mean(case.dD_over_D)) + abs(rng.normal(0, 1.0))
        apmax = 2.0 + 60.0 * float(np.mean(case.inertia_asym)) + abs(rng.normal(0, 1.0))
        slack = int(rng.poisson(3e4)) if F.std() > 0.01 else 0
        s = {
            "status": 0,
            "fail_reason": "",
            "omega_final": omega,
            "omega_final_rel": omega - 1.1068e-3,
            "side_final_1": sides[0],
            "side_final_2": sides[1],
            "side_final_3": sides[2],
            "alpha_max_deg": amax,
            "alpha_prev_dev_max_deg": apmax,
            "alpha_max_all_deg": amax + 20.0,
            "alpha_prev_dev_max_all_deg": apmax + 15.0,
            "tension_max_N": 1.0 + 0.5 * (thrust - 1.0) + 0.05 * abs(rng.standard_normal()),
            "tension_min_after_deploy_N": 0.05 + 2.0 * (omega - OMEGA_NOM_RADPS) + 0.002 * rng.standard_normal(),
            "slack_events_after_deploy": 0,
            "dist_min_m": 0.6 + 0.05 * rng.standard_normal(),
            "formed": True,
            "steps": int(rng.integers(2000, 4000)),
            "rejected": int(rng.integers(0, 50)),
            "rhs_evals": int(rng.integers(12000, 24000)),
            "wall_s": float(rng.uniform(1.0, 3.0)),
            "slack_events_total": slack,
            "stickslip_duration_s": float(rng.uniform(100.0, 200.0)) if slack else 0.0,
            "reel_restarts": slack + int(rng.integers(50, 250)),
        }
        s.update(
            {
                "wrap_max_after_deg": float(rng.uniform(20.0, 60.0)),
                "first_slack_s": float(rng.uniform(5.0, 50.0)) if slack else math.nan,
                "last_slack_s": float(rng.uniform(200.0, 300.0)) if slack else math.nan,
                "reel_stops": s["reel_restarts"] + int(rng.integers(0, 3)),
                "reel_cycling_span_s": float(rng.uniform(100.0, 250.0)),
                "body_rate_max_radps": float(np.abs(case.omega0_radps).max() + abs(rng.normal(0.0, 0.01))),
                "t_settle_s": self.T_SETTLE_S,  # the nominal program's t99: the same for every run
                "events": slack + int(rng.integers(10, 100)),
                "t_reached_s": float(case.t_end_s),
            }
        )
        for k, share in zip((1, 2, 3), rng.dirichlet(np.ones(3))):
            s[f"slack_events_{k}"] = int(round(slack * share))
        for k in (1, 2, 3):
            # a brake-only deployer within its rating (pipelines/requirements.toml: push 0, brake 10 N, 20 W);
            # the planted reel_* violations exceed it
            s[f"reel_push_max_{k}_N"] = 0.0
            s[f"reel_brake_max_{k}_N"] = float(rng.uniform(1.0, 5.0))
            s[f"reel_rate_max_{k}_mps"] = float(rng.uniform(1.0, 2.5))
            s[f"reel_power_max_{k}_W"] = float(rng.uniform(1.0, 15.0))
        for o in SUMMARY:  # contract columns without a model here: a plausible deterministic value
            if o.name not in s:
                s[o.name] = (
                    int(rng.integers(0, 5))
                    if o.dtype.startswith("int")
                    else True
                    if o.dtype == "bool"
                    else float(rng.uniform(0.0, 1.0))
                )
        kinds = self.kinds(rid)
        self._plant(s, kinds, L_d)
        hist = self._history(case, s, rng, truncated="failed" in kinds)
        return RunOutput(summary=s, history=hist)

    @staticmethod
    def _plant(s: dict, kinds: set, L_d: float) -> None:
        if "failed" in kinds:
            keep = {"formed", "steps", "rejected", "rhs_evals", "wall_s", "slack_events_after_deploy"}
            for o in SUMMARY:
                if o.name not in keep and o.dtype.startswith("float"):
                    s[o.name] = math.nan
            s.update(
                status=3,
                fail_reason="max_steps exceeded (synthetic)",
                formed=False,
                t_settle_s=SyntheticRunner.T_SETTLE_S,
            )
        for kind, values in _PLANTED.items():  # in the table's order, as the planted kinds overlap
            if kind in kinds:  # (short_tether then spread on the sides)
                s.update(values(L_d))

    def _history(self, case, s: dict, rng, truncated: bool) -> dict:
        from mc.outputs import HISTORY_BY_NAME

        t = np.linspace(0.0, case.t_end_s, self.n_out)
        if truncated:  # a failed run stops early
            t = t[: self.n_out // 3 + (run_id_of(case) % max(1, self.n_out // 3))]
        om_f = s["omega_final"] if math.isfinite(s["omega_final"]) else OMEGA_NOM_RADPS
        amax = s["alpha_max_deg"] if math.isfinite(s["alpha_max_deg"]) else 10.0
        L_d = case.L_d_m
        L = case.l0_m + (L_d - case.l0_m) * (1.0 - np.exp(-t / (250.0 * (1.0 + 0.05 * rng.standard_normal()))))
        h = {"t": t}
        for k in (1, 2, 3):
            ph = rng.uniform(0, 2 * np.pi)
            a = np.abs(amax * np.exp(-t / 700.0) * np.sin(2 * np.pi * t / 310.0 + ph))
            ap = 60.0 + 0.5 * amax * np.exp(-t / 900.0) * np.cos(2 * np.pi * t / 270.0 + ph)
            for name, v in ((f"alpha_{k}", a), (f"alpha_prev_{k}", ap)):
                h[f"{name}_min"] = v - 0.02 * np.abs(v)
                h[f"{name}_max"] = v + 0.02 * np.abs(v)
        for k in (1, 2, 3):
            Lk = L * (1.0 + 0.001 * rng.standard_normal())
            h[f"L_{k}"] = Lk
            T = 0.01 + 3.0 * om_f**2 * Lk * (1.0 + 0.3 * np.exp(-t / 400.0) * np.sin(2 * np.pi * t / 120.0 + k))
            h[f"T_{k}_min"] = 0.9 * T
            h[f"T_{k}_max"] = 1.1 * T
        h["omega"] = om_f + (0.1 - om_f) * np.exp(-t / 200.0)
        return {c: (v if c == "t" else v.astype(HISTORY_BY_NAME[c].dtype)) for c, v in h.items()}


# --- known limit states (mc rare's validation) --------------------------------------------------------
LIMIT_STATES = {
    "linear": "g = beta - sum(z)/sqrt(d): a hyperplane at distance beta; p_f = Phi(-beta)",
    "parabolic": "g = beta - z_1 + (c/2) sum_{i>=2} z_i^2: curved (c > 0 shrinks the failure region, c < 0 wraps it "
    "around the design point); p_f = E[Phi(-(beta + c Q/2))], Q ~ chi2(d-1)",
    "two_sided": "g = min(beta - z_1, beta + z_1): two failure regions (criteria alpha and alpha_prev); p_f = 2 Phi(-beta)",
    "flag": "the linear limit state seen as pass/fail only (g = +-1): no distance for a method to follow",
}
"""Known limit states of :class:`LimitStateRunner`, in the standard normal space of its spec."""


def exact_pf(kind: str, beta: float, d: int, curvature: float = 0.0) -> float:
    """The exact failure probability P(g < 0) of a known limit state (:data:`LIMIT_STATES`).

    The parabolic one is a 1-D integral over the chi-square density, by adaptive quadrature
    (scipy.integrate.quad, relative error < 1e-10).

    Parameters
    ----------
    kind : str
        One of :data:`LIMIT_STATES`.
    beta : float
        The reliability index (distance of the limit state from the origin in standard normal space).
    d : int
        Dimension of the standard normal inputs.
    curvature : float
        c of the parabolic limit state.

    Returns
    -------
    float
        p_f.
    """
    from scipy import integrate, stats

    if kind in ("linear", "flag"):
        return float(stats.norm.sf(beta))
    if kind == "two_sided":
        return float(2.0 * stats.norm.sf(beta))
    if kind == "parabolic":
        if curvature == 0.0 or d < 2:
            return float(stats.norm.sf(beta))

        def f(q):
            return stats.norm.sf(beta + 0.5 * curvature * q) * stats.chi2.pdf(q, d - 1)

        q_star = -2.0 * beta / curvature
        if curvature > 0 or q_star <= 0:
            val, _ = integrate.quad(f, 0.0, np.inf, epsrel=1e-11, limit=200)
        else:  # the integrand tends to the chi2 tail beyond q* = -2 beta / c
            a, _ = integrate.quad(f, 0.0, q_star, epsrel=1e-11, limit=200)
            b, _ = integrate.quad(f, q_star, np.inf, epsrel=1e-11, limit=200)
            val = a + b
        return float(val)
    raise ValueError(f"unknown limit state {kind!r} (one of {', '.join(LIMIT_STATES)})")


def beta_for(kind: str, p_f: float, d: int, curvature: float = 0.0) -> float:
    """The beta that gives the limit state ``kind`` the failure probability ``p_f`` (root of :func:`exact_pf`).

    Parameters
    ----------
    kind : str
        One of :data:`LIMIT_STATES`.
    p_f : float
        The failure probability (0..1).
    d : int
        Dimension of the standard normal inputs.
    curvature : float
        c of the parabolic limit state.

    Returns
    -------
    float
        beta.
    """
    from scipy import optimize

    return float(optimize.brentq(lambda b: math.log(exact_pf(kind, b, d, curvature)) - math.log(p_f), -5.0, 20.0))


_NEVER_DEG = -3e6
"""alpha_prev_dev_max_deg of a single-criterion limit state: a margin of 1e5 that is never the smallest."""

_PASSING = {
    "omega_final": 0.01493,  # omega_nominal of pipelines/requirements.toml
    "dist_min_m": 1.0,
    "budget_used_frac": 0.1,
    "tension_min_after_deploy_N": 1.0,
    "tension_min_N": 1.0,
    "wrap_max_after_deg": 10.0,
    "slack_events_after_deploy": 0,
    **{f"reel_brake_max_{k}_N": 1.0 for k in (1, 2, 3)},
    **{f"reel_power_max_{k}_W": 1.0 for k in (1, 2, 3)},
}
"""Values of :class:`LimitStateRunner` that pass every other criterion of pipelines/requirements.toml."""


@dataclass(frozen=True)
class LimitStateRunner:
    """A known limit state g(z) in the standard normal space of a spec of untruncated normals.

    The runner recovers each call's standard normal point from its case, ``z_i = (x_i - mean_i) /
    sigma_i``, and reports ``alpha_max_deg = 30 - g_1`` and ``alpha_prev_dev_max_deg = 30 - g_2`` (deg),
    so that the requirements ``alpha_bounded`` and ``alpha_prev_bounded`` (<= 30 deg) have the signed
    margins g_1 / 30 and g_2 / 30 (g_2 = +inf but for two_sided: its margin is then 1e5, never the
    smallest).  The scale keeps g below the other criteria's margins (<= 1) for |g_1| < 27, so that
    the smallest margin never saturates where the methods search; every other contract column is a fixed,
    value that passes every other criterion of pipelines/requirements.toml.  Build it with :meth:`for_spec`.
    """

    kind: str
    beta: float
    z_of: tuple  # ((field, component or -1, mean, sigma), ...) in the spec's unit-column order
    curvature: float = 0.0

    @classmethod
    def for_spec(cls, spec, kind: str, beta: float, curvature: float = 0.0) -> "LimitStateRunner":
        """The runner for ``spec`` (every dispersed parameter an untruncated, uncorrelated normal)."""
        if kind not in LIMIT_STATES:
            raise ValueError(f"unknown limit state {kind!r} (one of {', '.join(LIMIT_STATES)})")
        if spec.correlations:
            raise ValueError(f"{spec.origin}: a known limit state needs uncorrelated inputs")
        z_of = []
        for p in spec.dispersed:
            if p.dist != "normal" or any(math.isfinite(c.low) or math.isfinite(c.high) for c in p.comps):
                raise ValueError(f"{spec.origin}: params.{p.name}: a known limit state needs untruncated normals")
            comps = [0] if p.shared else [i for i, c in enumerate(p.comps) if c.random]
            for i in comps:
                c = p.comps[i]
                z_of.append((p.name, i if len(p.comps) > 1 else -1, c.mean, c.sigma))
        return cls(kind=kind, beta=float(beta), z_of=tuple(z_of), curvature=float(curvature))

    @property
    def dim(self) -> int:
        return len(self.z_of)

    def exact_pf(self) -> float:
        return exact_pf(self.kind, self.beta, self.dim, self.curvature)

    def z(self, case) -> np.ndarray:
        out = np.empty(self.dim)
        for j, (name, i, mean, sigma) in enumerate(self.z_of):
            v = getattr(case, name)
            out[j] = ((v[i] if i >= 0 else v) - mean) / sigma
        return out

    def g(self, z: np.ndarray) -> tuple[float, float]:
        b, d = self.beta, len(z)
        if self.kind == "linear":
            return b - float(z.sum()) / math.sqrt(d), math.inf
        if self.kind == "flag":
            return (1.0 if b - float(z.sum()) / math.sqrt(d) >= 0 else -1.0), math.inf
        if self.kind == "parabolic":
            return b - float(z[0]) + 0.5 * self.curvature * float((z[1:] ** 2).sum()), math.inf
        return b - float(z[0]), b + float(z[0])  # two_sided

    def __call__(self, case) -> RunOutput:
        g1, g2 = self.g(self.z(case))
        s = {"status": 0, "fail_reason": "", "formed": True}
        for o in SUMMARY:
            if o.name not in s:
                s[o.name] = 0 if o.dtype.startswith("int") else True if o.dtype == "bool" else 0.0
        s.update(_PASSING)
        for k in (1, 2, 3):
            s[f"side_final_{k}"] = float(case.L_d_m)
        s["alpha_max_deg"] = 30.0 - g1
        s["alpha_prev_dev_max_deg"] = 30.0 - g2 if math.isfinite(g2) else _NEVER_DEG
        return RunOutput(summary=s, history={"t": np.zeros(1)})

    def column(self, j: int) -> str:
        """The sampled-input column of standard normal component j."""
        name, i, _m, _s = self.z_of[j]
        return name if i < 0 else f"{name}_{i + 1}"

    def summary_of_rows(self, rows, seed: int = 0):
        """What the engine would store for these input rows, computed at once (no Case, no per-call
        Python): the same z and g as :meth:`__call__` gives call by call (tests check it), for the
        many-seed validation of ``benchmarks/rare_validation.py``."""
        import pandas as pd

        Z = np.column_stack(
            [(rows[self.column(j)].to_numpy(float) - m) / s for j, (_n, _i, m, s) in enumerate(self.z_of)]
        )
        b, d = self.beta, Z.shape[1]
        lin = b - Z.sum(axis=1) / math.sqrt(d)
        g2 = np.full(len(Z), math.inf)
        if self.kind == "linear":
            g1 = lin
        elif self.kind == "flag":
            g1 = np.where(lin >= 0, 1.0, -1.0)
        elif self.kind == "parabolic":
            g1 = b - Z[:, 0] + 0.5 * self.curvature * (Z[:, 1:] ** 2).sum(axis=1)
        else:
            g1, g2 = b - Z[:, 0], b + Z[:, 0]
        df = pd.DataFrame({"run_id": np.arange(len(Z)), "status": 0, "seed": seed})
        df["alpha_max_deg"] = 30.0 - g1
        df["alpha_prev_dev_max_deg"] = np.where(np.isfinite(g2), 30.0 - g2, _NEVER_DEG)
        return df


@dataclass
class LimitStateBatches:
    """``mc.campaign.rare`` batches of a :class:`LimitStateRunner` computed at once (the fast path of the
    rare-event validation; :class:`mc.campaign.rare.DirectBatches` and the engine give the same margins)."""

    runner: LimitStateRunner
    n_batches: int = 0

    def __call__(self, rows, seed: int):
        self.n_batches += 1
        return self.runner.summary_of_rows(rows, seed)

    def folder(self, k: int):
        return None


def ishigami(u, a: float = 7.0, b: float = 0.1) -> float:
    """The Ishigami function of u in [0, 1]^3 (x = -pi + 2 pi u)."""
    x = -math.pi + 2.0 * math.pi * np.asarray(u, float)
    return float(math.sin(x[0]) + a * math.sin(x[1]) ** 2 + b * x[2] ** 4 * math.sin(x[0]))


SOBOL_G_A = (0.0, 1.0, 4.5, 9.0, 99.0, 99.0)
"""The coefficients of the Sobol' G function of :class:`ReferenceRunner` (Saltelli et al. 2010)."""


def sobol_g(u, a=SOBOL_G_A) -> float:
    """Sobol' G: prod (|4 u_i - 2| + a_i) / (1 + a_i) of u in [0, 1]^d."""
    u = np.asarray(u, float)
    a = np.asarray(a, float)
    return float(np.prod((np.abs(4.0 * u - 2.0) + a) / (1.0 + a)))


REFERENCE_FUNCTIONS = {"ishigami": (ishigami, 3), "sobol_g": (sobol_g, len(SOBOL_G_A))}
"""name -> (function of u in [0, 1]^d, d)."""


@dataclass(frozen=True)
class ReferenceRunner:
    """SyntheticRunner's outputs with ``omega_final`` replaced by a sensitivity test function (Ishigami or
    Sobol' G, :data:`REFERENCE_FUNCTIONS`) of dispersed case inputs, so that the sensitivity methods can
    be checked against exact indices through the whole campaign machinery.

    ``inputs``: (field, component, low, high) per function argument: the case value (component of a
    per-satellite field) mapped linearly from [low, high] (the spec's uniform bounds) to [0, 1].
    ``outlier_share``: each run, by a draw seeded by (seed, run id), is in a planted rare regime with this
    probability: its omega_final is multiplied by ``outlier_factor`` and it stick-slips
    (slack_events_total = 1); every other run has slack_events_total = 0.
    """

    function: str = "ishigami"
    inputs: tuple = (("dD_over_D", 0, 0.0, 0.1), ("dD_over_D", 1, 0.0, 0.1), ("dD_over_D", 2, 0.0, 0.1))
    seed: int = 0
    outlier_share: float = 0.0
    outlier_factor: float = 1000.0

    def __call__(self, case) -> RunOutput:
        f, d = REFERENCE_FUNCTIONS[self.function]
        if len(self.inputs) != d:
            raise ValueError(f"ReferenceRunner: {self.function} takes {d} inputs, got {len(self.inputs)}")
        out = SyntheticRunner(seed=self.seed, n_out=5)(case)
        u = []
        for name, k, lo, hi in self.inputs:
            v = getattr(case, name)
            u.append(((float(v[k]) if isinstance(v, tuple) else float(v)) - lo) / (hi - lo))
        y = f(u)
        rare = bool(np.random.default_rng([self.seed, run_id_of(case) + 1, 7]).uniform() < self.outlier_share)
        s = dict(out.summary)
        s["omega_final"] = y * (self.outlier_factor if rare else 1.0)
        s["slack_events_total"] = int(rare)
        return RunOutput(summary=s, history=out.history)
