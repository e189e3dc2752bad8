"""Rare-event estimation through the campaign engine (``mc rare``): subset simulation, cross-entropy and
non-parametric adaptive importance sampling (OpenTURNS), and crude Monte Carlo.

The input space is the spec's own: every dispersed parameter consumes unit-hypercube columns
(:meth:`mc.campaign.spec.Spec.unit_columns`) that its inverse CDFs turn into Case values.  A point z of
the standard normal space maps to them iso-probabilistically, ``u = Phi(L z)``, where L is the
Cholesky factor of the spec's rank correlations as a Gaussian copula (Pearson correlation of the normal
scores ``2 sin(pi rho / 6)``, the same target as the Iman-Conover rearrangement of sampled campaigns),
then ``x = F^-1(u)`` through the spec's marginals and truncations.  So the reliability methods work on
an independent standard normal vector of ``spec.dimension`` components.

Every model call runs through the campaign engine: OpenTURNS hands a whole sample to the function's
``func_sample`` hook, and that sample becomes one campaign of explicit input rows (design ``given``,
:mod:`mc.campaign.given_rows`) in ``OUT/calls/NNNN``, run in chunks on ``--jobs`` / ``--scheduler``
with the same per-run seeding, budgets, fault isolation and lock as ``mc run``; ``mc rerun
OUT/calls/NNNN --run i`` flies any call again.  The method's own random stream is seeded by the rare
seed, so the same command replays the same batches: a rerun with ``--resume`` keeps every batch already
flown (checked by the rows' sha256) and continues.

The limit state belongs to the analysis layer: the caller passes ``margins(summary) -> DataFrame`` (one
signed normalised margin per criterion, NaN when a run has none, and optionally the limit state itself
as a column ``g``); without a ``g`` column, g is the smallest margin and a criterion without a margin (a
failed integration) counts as :data:`FAIL_MARGIN`.  A call fails when g <= 0: with
the strict g < 0 (where the verdict puts a margin of exactly 0) OpenTURNS 1.28's SubsetSampling stopped
with "The variance estimate must be >= 0" on a 10-D linear limit state at p_f = 1e-6 (one of seeds 1-20,
plain OpenTURNS); for a continuous g the two events differ by a set of probability 0.

g must not saturate far from the failure: a margin of "x <= v" is at most 1 (at x = 0), so g = min over
criteria is flat wherever another criterion's margin is the smaller one.  When more than 1 - p0 of the
first level sits on such a plateau, the level's quantile is the plateau and subset simulation cannot
move (measured: a known linear limit state at 1e-6 scaled so that g saturated at 1 for 96 % of the
points never left level 0; an earlier version with the strict operator moved past it, biased to 0.53 x
the truth).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from scipy import stats

from . import dataset_store as ds
from .api import CampaignOptions
from .rare_space import (
    FAIL_MARGIN,
    DirectBatches,
    EngineBatches,
    RareError,
    StandardSpace,
    _BudgetExhausted,
    _Model,
)
from .spec import Spec

__all__ = [
    "METHODS",
    "FAIL_MARGIN",
    "RareError",
    "RareSettings",
    "RareResult",
    "StandardSpace",
    "EngineBatches",
    "DirectBatches",
    "estimate",
    "run_rare",
    "lognormal_ci",
]

METHODS = ("subset", "ce-is", "nais", "mc")
RARE_JSON = "rare.json"
CALLS_TABLE = "calls.parquet"


@dataclass(frozen=True)
class RareSettings:
    """What ``mc rare`` estimates and how.

    Parameters
    ----------
    method : str
        subset | ce-is | nais | mc.
    max_runs : int
        Most model calls (``--max-runs``); a batch that would exceed it is not flown.
    seed : int
        Seed of the method's random stream (and of the campaigns' per-run seed column).
    per_level : int
        Calls per subset level, or per cross-entropy / NAIS stage.
    p0 : float
        Conditional probability of a subset level; quantile level of CE-IS and NAIS.
    """

    method: str
    max_runs: int
    seed: int = 0
    per_level: int = 1000
    p0: float = 0.1

    def check(self) -> None:
        """Refuse bad settings before anything runs (one line)."""
        if self.method not in METHODS:
            raise RareError(f"--method: expected one of {', '.join(METHODS)}, got {self.method!r}")
        for name, v, lo in (("--max-runs", self.max_runs, 1), ("--per-level", self.per_level, 10)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise RareError(f"{name}: expected an integer >= {lo}, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise RareError(f"--seed: expected an integer >= 0, got {self.seed!r}")
        if not 0.0 < self.p0 < 0.5:
            raise RareError(f"--p0: expected a probability in (0, 0.5), got {self.p0!r}")
        if self.method == "subset" and round(self.per_level * self.p0) < 1:
            raise RareError(f"--per-level {self.per_level} x --p0 {self.p0} leaves no seed chain per level")
        if self.method != "mc" and self.max_runs < self.per_level:
            raise RareError(
                f"--max-runs {self.max_runs} is smaller than one level of {self.method} ({self.per_level} calls, "
                f"--per-level): no estimate is possible; raise --max-runs to at least {self.per_level} "
                f"(a level-by-level method needs several levels: ~{self._levels_hint()}) or lower --per-level"
            )

    def _levels_hint(self) -> str:
        return f"{self.per_level} x (log10(1/p_f) + 1) calls at p0 = 0.1"


def lognormal_ci(p: float, cov: float, level: float = 0.95) -> list[float]:
    """A two-sided interval for a positive estimate with coefficient of variation ``cov``, taken as
    log-normal: ``p exp(-+z s)``, ``s^2 = ln(1 + cov^2)`` (never below 0, unlike ``p (1 -+ z cov)``).

    Parameters
    ----------
    p : float
        The estimate (a probability), > 0.
    cov : float
        Its coefficient of variation.
    level : float, optional
        Two-sided confidence level (default 0.95).

    Returns
    -------
    list of float
        ``[lower, upper]``; ``[nan, nan]`` when p <= 0 or cov is not finite.
    """
    if not (p > 0 and math.isfinite(cov)):
        return [math.nan, math.nan]
    z = stats.norm.ppf(0.5 + level / 2.0)
    s = math.sqrt(math.log1p(cov * cov))
    return [p * math.exp(-z * s), p * math.exp(z * s)]


def _clopper_pearson(k: int, n: int, level: float = 0.95) -> list[float]:
    a = (1.0 - level) / 2.0
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1.0 - a, k + 1, n - k))
    return [lo, hi]


def zero_failure_bound(n: int, confidence: float = 0.95) -> float:
    """One-sided upper bound on p_f after n independent calls without a failure: ``1 - (1 - c)^(1/n)``."""
    return 1.0 - (1.0 - confidence) ** (1.0 / n)


# --- results ------------------------------------------------------------------------------------------
@dataclass
class RareResult:
    """What ``mc rare`` found (``rare.json``).

    ``status``: converged (an estimate), no_failure (no call failed: ``p_f_upper`` is a bound),
    budget_exhausted (the method stopped at ``--max-runs`` before reaching g = 0).
    """

    method: str
    status: str
    p_f: float
    cov: float
    ci95: list
    n_calls: int
    levels: list
    per_criterion: dict
    message: str
    seed: int
    settings: dict
    criteria: list = field(default_factory=list)
    p_f_upper: float | None = None
    batches: list = field(default_factory=list)
    wall_s: float = 0.0
    ci_kind: str = ""
    calls: Any = field(default=None, repr=False, compare=False)  # the call log (_Model), not in rare.json

    def to_dict(self) -> dict:
        return _jsonable({f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "calls"})


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def _event(model: _Model, dim: int):
    import openturns as ot

    g = ot.PythonFunction(dim, 1, func_sample=model)
    return ot.ThresholdEvent(ot.CompositeRandomVector(g, ot.RandomVector(ot.Normal(dim))), ot.LessOrEqual(), 0.0)


def _subset_levels(algo, model: _Model, n: int) -> list[dict]:
    thr = list(algo.getThresholdPerStep())
    cum = list(algo.getProbabilityEstimatePerStep())
    cvs = list(algo.getCoefficientOfVariationPerStep())
    _, G, _ = model.stacked()
    out = []
    for k in range(len(thr)):
        g = G[k * n : (k + 1) * n]
        acc = None if k == 0 or not len(g) else float(np.mean(g <= thr[k - 1]))
        out.append(
            {
                "level": k,
                "threshold": thr[k],
                "p_cumulative": cum[k],
                "cov": cvs[k],
                "acceptance": acc,
                "n_calls": int(len(g)),
            }
        )
    return out


def _stage_levels(algo, model: _Model, n: int) -> list[dict]:
    thr = list(algo.getThresholdPerStep())
    _, G, _ = model.stacked()
    out = []
    for k, t in enumerate(thr):
        g = G[k * n : (k + 1) * n]
        out.append(
            {
                "level": k,
                "threshold": t,
                "p_cumulative": float(np.mean(g <= t)) if len(g) else None,
                "cov": None,
                "acceptance": float(np.mean(g <= 0)) if len(g) else None,
                "n_calls": int(len(g)),
            }
        )
    return out


def _per_criterion_subset(p_f: float, model: _Model, n: int) -> dict:
    """P(F_c) = p_f P(F_c | F), P(F_c | F) from the last level's failing calls (distributed ~ phi given F)."""
    _, G, M = model.stacked()
    g, m = G[-n:], M[-n:]
    fail = g <= 0
    if not fail.any():
        return {}
    bad = np.where(np.isnan(m[fail]), True, m[fail] <= 0)
    return {c: p_f * float(bad[:, j].mean()) for j, c in enumerate(model.criteria)}


def _per_criterion_is(result, model: _Model, n: int) -> dict:
    """Importance-sampling estimates of every criterion on the final stage's weighted sample."""
    import openturns as ot

    Z, G, M = model.stacked()
    z, m = Z[-n:], M[-n:]
    aux = result.getAuxiliaryDistribution()
    logw = np.asarray(ot.Normal(model.space.dim).computeLogPDF(z)).ravel() - np.asarray(aux.computeLogPDF(z)).ravel()
    w = np.exp(logw)
    bad = np.where(np.isnan(m), True, m <= 0)
    return {c: float(np.mean(w * bad[:, j])) for j, c in enumerate(model.criteria)}


def _algorithm(event, st: RareSettings):
    import openturns as ot

    if st.method == "subset":
        algo = ot.SubsetSampling(event)
        algo.setConditionalProbability(st.p0)
        chains = max(1, int(round(st.per_level * st.p0)))
        # a block of one step of every seed chain: OpenTURNS's chains are those of block size 1 (a block of
        # the whole level runs one Markov step per level and underestimates the CV ~2x, measured)
        algo.setBlockSize(chains)
        algo.setMaximumOuterSampling(max(1, st.per_level // chains))
        return algo
    cls = ot.StandardSpaceCrossEntropyImportanceSampling if st.method == "ce-is" else ot.NAIS
    algo = cls(event, st.p0)
    algo.setBlockSize(st.per_level)
    algo.setMaximumOuterSampling(1)
    return algo


def estimate(spec: Spec, margins: Callable, settings: RareSettings, batches, log: Callable | None = None) -> RareResult:
    """Run one reliability method on ``margins`` of the spec's model, every call through ``batches``.

    Parameters
    ----------
    spec : Spec
        The dispersion spec (the input space).
    margins : callable
        ``margins(summary DataFrame) -> DataFrame`` of per-criterion signed margins (analysis layer).
    settings : RareSettings
        Method, budget, seed, level size.
    batches : EngineBatches or DirectBatches
        Where each batch of calls is flown.
    log : callable, optional
        Receives one line per batch.

    Returns
    -------
    RareResult
    """
    settings.check()
    t0 = time.monotonic()
    space = StandardSpace(spec)
    if space.dim == 0:
        raise RareError(f"{spec.origin}: params: the spec disperses nothing; p_f is 0 or 1 (fly it with mc run -n 1)")
    model = _Model(space, batches, margins, settings.max_runs, settings.seed, log)
    res = _crude(model, settings, t0) if settings.method == "mc" else _reliability(model, settings, batches, t0)
    res.calls = model
    return res


def _reliability(model: _Model, settings: RareSettings, batches, t0: float) -> RareResult:
    """Subset, CE-IS or NAIS (OpenTURNS) on the model."""
    import openturns as ot

    space = model.space
    ot.RandomGenerator.SetSeed(int(settings.seed))
    algo = _algorithm(_event(model, space.dim), settings)
    try:
        algo.run()
    except _BudgetExhausted:
        return _exhausted(model, settings, batches, t0)
    result = algo.getResult()
    p, cov = float(result.getProbabilityEstimate()), float(result.getCoefficientOfVariation())
    n = settings.per_level
    if settings.method == "subset":
        levels, per = _subset_levels(algo, model, n), _per_criterion_subset(p, model, n)
    else:
        levels, per = _stage_levels(algo, model, n), _per_criterion_is(result, model, n)
    _, G, _ = model.stacked()
    if p <= 0 or not (G <= 0).any():
        return _no_failure(model, settings, batches, t0, levels)
    return RareResult(
        method=settings.method,
        status="converged",
        p_f=p,
        cov=cov,
        ci95=lognormal_ci(p, cov),
        ci_kind="log-normal with the method's CV",
        n_calls=model.n_calls,
        levels=levels,
        per_criterion=per,
        message=f"p_f = {p:.3e}, CV {cov:.3f} in {model.n_calls} calls",
        seed=settings.seed,
        settings=dataclasses.asdict(settings),
        criteria=list(model.criteria),
        batches=_batch_records(model, batches),
        wall_s=time.monotonic() - t0,
    )


def _batch_records(model: _Model, batches) -> list[dict]:
    return [{"batch": k, "n": int(n), "dir": batches.folder(k)} for k, n in enumerate(model.batch_sizes)]


def _crude(model: _Model, st: RareSettings, t0: float) -> RareResult:
    """Crude Monte Carlo: max_runs iid standard-normal points (the seed's stream) in batches of per_level."""
    rng = np.random.default_rng([st.seed, 0x52415245])  # "RARE"
    Z = rng.standard_normal((st.max_runs, model.space.dim))
    for a in range(0, st.max_runs, st.per_level):
        model(Z[a : a + st.per_level])
    _, G, M = model.stacked()
    n, k = len(G), int((G <= 0).sum())
    p = k / n
    bad = np.where(np.isnan(M), True, M <= 0)
    per = {c: float(bad[:, j].mean()) for j, c in enumerate(model.criteria)}
    common = dict(
        method="mc",
        n_calls=n,
        levels=[],
        per_criterion=per,
        seed=st.seed,
        settings=dataclasses.asdict(st),
        criteria=list(model.criteria),
        batches=_batch_records(model, model.batches),
        wall_s=time.monotonic() - t0,
        ci_kind="Clopper-Pearson (exact binomial)",
    )
    if k == 0:
        ub = zero_failure_bound(n)
        return RareResult(
            status="no_failure",
            p_f=0.0,
            cov=math.nan,
            ci95=[0.0, ub],
            p_f_upper=ub,
            message=f"no call failed in {n}: p_f <= {ub:.3e} (one-sided 95 %, the calls made); "
            f"smallest g {G.min():+.4g}",
            **common,
        )
    cov = math.sqrt((1.0 - p) / (n * p))
    return RareResult(
        status="converged",
        p_f=p,
        cov=cov,
        ci95=_clopper_pearson(k, n),
        message=f"{k} of {n} calls failed: p_f = {p:.3e}, CV {cov:.3f}",
        **common,
    )


def _first_level_bound(model: _Model, st: RareSettings) -> tuple[float, int]:
    """The rigorous bound from the first level's iid draws (subset level 0, or CE/NAIS stage 0 from phi)."""
    n0 = model.batch_sizes[0] if model.batch_sizes else 0
    if st.method == "subset":
        n0 = min(st.per_level, model.n_calls)
    return (zero_failure_bound(n0) if n0 else 1.0), n0


def _exhausted(model: _Model, st: RareSettings, batches, t0: float) -> RareResult:
    """The method stopped at --max-runs before g reached 0: say how far it got (no estimate)."""
    _, G, _ = model.stacked()
    n = model.n_calls
    levels_done = n // st.per_level
    ub0, n0 = _first_level_bound(model, st)
    k = int((G <= 0).sum()) if len(G) else 0
    gmin = float(G.min()) if len(G) else math.nan
    why = _flat_text(G) or f"after {levels_done} level(s) the smallest g is {gmin:+.4g} ({k} failing calls)"
    msg = (
        f"budget exhausted: the next batch would exceed --max-runs {st.max_runs} ({n} calls flown); {why}; "
        f"p_f ~< {st.p0:g}^{levels_done} = {st.p0**levels_done:.1e} (level estimate, not a bound); the first "
        f"{n0} calls are iid: p_f <= {ub0:.3e} at 95 %; raise --max-runs and rerun with --resume"
    )
    return RareResult(
        method=st.method,
        status="budget_exhausted",
        p_f=math.nan,
        cov=math.nan,
        ci95=[0.0, ub0],
        p_f_upper=ub0,
        n_calls=n,
        levels=[],
        per_criterion={},
        message=msg,
        seed=st.seed,
        settings=dataclasses.asdict(st),
        criteria=list(model.criteria),
        batches=_batch_records(model, batches),
        wall_s=time.monotonic() - t0,
        ci_kind="one-sided 95 % zero-failure bound of the first level's iid calls",
    )


def _flat_text(G: np.ndarray) -> str:
    """The sentence for a limit state that did not vary over the calls ('' when it did)."""
    if len(G) and float(np.ptp(G)) == 0.0:
        return (
            f"g is the same ({G[0]:+.4g}) for every call: a flat limit state (a pass/fail flag?) gives the method "
            "nothing to follow"
        )
    return ""


def _no_failure(model: _Model, st: RareSettings, batches, t0: float, levels: list) -> RareResult:
    _, G, _ = model.stacked()
    ub0, n0 = _first_level_bound(model, st)
    flat = _flat_text(G)
    msg = (
        f"no call failed in {model.n_calls} calls (smallest g {G.min():+.4g}): p_f <= {ub0:.3e} "
        f"(one-sided 95 %, from the {n0} iid calls of the first level; the method gives no estimate)"
        + (f"; {flat}" if flat else "")
    )
    return RareResult(
        method=st.method,
        status="no_failure",
        p_f=0.0,
        cov=math.nan,
        ci95=[0.0, ub0],
        p_f_upper=ub0,
        n_calls=model.n_calls,
        levels=levels,
        per_criterion={},
        message=msg,
        seed=st.seed,
        settings=dataclasses.asdict(st),
        criteria=list(model.criteria),
        batches=_batch_records(model, batches),
        wall_s=time.monotonic() - t0,
        ci_kind="one-sided 95 % zero-failure bound",
    )


# --- the command's core -------------------------------------------------------------------------------
def _identity(spec: Spec, st: RareSettings) -> dict:
    return {
        "spec_identity": spec.identity(),
        "method": st.method,
        "seed": st.seed,
        "per_level": st.per_level,
        "p0": st.p0,
    }


def _check_out(out: Path, ident: dict, resume: bool) -> None:
    rj = out / RARE_JSON
    if out.exists() and not out.is_dir():
        raise RareError(f"{out}: exists and is not a folder; choose another --out")
    if not out.exists() or not any(p.name != ds.LOCK for p in out.iterdir()):
        return
    if not resume:
        raise RareError(f"{out}: already holds a rare-event estimate; pass --resume to continue it, or another --out")
    try:
        old = json.loads(rj.read_text()).get("identity") if rj.is_file() else None
    except (OSError, ValueError):
        old = None
    if old is not None and old != ident:
        diff = next(k for k in ident if old.get(k) != ident[k])
        raise RareError(
            f"{out}: {diff}: made with {old.get(diff)!r}, not {ident[diff]!r}; use the same options, or another --out"
        )


def run_rare(
    spec_path,
    out_dir,
    margins: Callable,
    settings: RareSettings,
    options: CampaignOptions | None = None,
    *,
    runner=None,
    resume: bool = False,
    log: Callable | None = None,
) -> RareResult:
    """``mc rare``: estimate P(g <= 0) with every call a campaign batch under ``out_dir``; write rare.json.

    Parameters
    ----------
    spec_path : str, Path or Spec
        The dispersion spec (``options.base`` overrides its base case).
    out_dir : str or Path
        The rare-event folder (``OUT/calls/NNNN`` campaigns, ``OUT/calls.parquet``, ``OUT/rare.json``).
    margins : callable
        ``margins(summary) -> DataFrame`` of per-criterion signed margins (the analysis layer's).
    settings : RareSettings
        Method, budget, seed, level size.
    options : CampaignOptions, optional
        Execution of every batch (jobs, backend, scheduler, run_budget, history, chunk_size, base).
    runner : callable, optional
        ``runner(Case) -> RunOutput`` (default: the simulator).
    resume : bool
        Continue an estimate in ``out_dir`` (same spec, method, seed, level size): flown batches are kept.
    log : callable, optional
        One line per batch.

    Returns
    -------
    RareResult
    """
    from mc.paths import check_output_dir, make_dirs

    from .plan import _spec_with_budget

    settings.check()
    o = options if options is not None else CampaignOptions(history="none")
    spec = _spec_with_budget(spec_path, o)
    o = dataclasses.replace(o, run_budget=None, base=None)  # applied to spec.base above
    out = check_output_dir(out_dir)
    ident = _identity(spec, settings)
    _check_out(out, ident, resume)
    if StandardSpace(spec).dim == 0:
        raise RareError(f"{spec.origin}: params: the spec disperses nothing; p_f is 0 or 1 (fly it with mc run -n 1)")
    make_dirs(out)
    with ds.campaign_lock(out, "mc rare"):
        batches = EngineBatches(spec, out, o, runner)
        res = estimate(spec, margins, settings, batches, log)
        _write_outputs(out, res, ident, spec, batches)
    return res


def _write_outputs(out: Path, res: RareResult, ident: dict, spec: Spec, batches: EngineBatches) -> None:
    """rare.json, and calls.parquet (batch, run_id, z, g and each criterion's margin of every call)."""
    doc = {"format": 1, "identity": ident, "spec": {"origin": spec.origin, "name": spec.name}, **res.to_dict()}
    model = res.calls
    if model is not None:
        _write_calls_table(out, *model.stacked(), model.criteria, model.batch_sizes)
    ds.write_json_atomic(doc, out / RARE_JSON)


def _write_calls_table(out: Path, model_Z: np.ndarray, G: np.ndarray, M: np.ndarray, criteria: list, sizes: list):
    """The call log as one table (for the report's plot and for scripts)."""
    import pyarrow as pa

    batch = np.repeat(np.arange(len(sizes)), sizes)
    run_id = np.concatenate([np.arange(n) for n in sizes]) if sizes else np.empty(0, dtype=int)
    cols = {"batch": batch.astype(np.int32), "run_id": run_id.astype(np.int64), "g": G}
    for j in range(model_Z.shape[1]):
        cols[f"z_{j + 1}"] = model_Z[:, j]
    for j, c in enumerate(criteria):
        cols[f"margin_{c}"] = M[:, j]
    ds.write_parquet_atomic(pa.table(cols), out / CALLS_TABLE)
