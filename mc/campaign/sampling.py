"""Sampling designs: from (spec, seed, n, design) to one row of Case inputs per run.

Dimension bookkeeping: every dispersed parameter consumes named unit-hypercube columns
(:meth:`ParamSpec.unit_columns`, e.g. ``masses_kg_1``, ``omega0_radps:cos``, ``cm_offset_dir_2:psi``);
the design fills a matrix U (runs x columns) in [0, 1) and each parameter maps its columns to Case
values through inverse CDFs (:meth:`ParamSpec.transform`).

Reproducibility contract: run i's inputs depend only on (spec, seed, n, design, i), never on the
worker count, the chunking or the backend.  For ``random`` they depend on (spec, seed, i) alone
(generator ``numpy.random.default_rng([seed, i])``); ``lhs``, ``sobol`` and ``saltelli`` build the
whole n-point design once from the seed and take row i; so does a spec with rank correlations
(Iman-Conover rearranges whole columns).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
from scipy import stats
from scipy.stats import qmc

from mc.model.case import Case, case_from_dict

from .spec import DESIGNS, Spec, SpecError, _values_to_case

__all__ = [
    "DESIGNS",
    "unit_design",
    "sample",
    "case_for_run",
    "n_runs",
    "saltelli_problem",
    "resolve_design",
    "resolve_seed",
    "run_name",
]

_TAG_LHS, _TAG_SOBOL, _TAG_IC = 0x4C4853, 0x534F42, 0x4943  # stream keys: "LHS", "SOB", "IC"


def resolve_design(spec: Spec, design: str | None) -> str:
    """The campaign's sampling design: the option, else the spec's ``design``, else ``random``.

    Parameters
    ----------
    spec : Spec
        The dispersion spec.
    design : str or None
        The option (``--design``).

    Returns
    -------
    str
        One of :data:`mc.campaign.spec.DESIGNS`.

    Raises
    ------
    SpecError
        An unknown design, or ``saltelli`` with correlated inputs (one line).
    """
    d = design or spec.design or "random"
    if d not in DESIGNS:
        raise SpecError(f"{spec.origin}: design: expected one of {', '.join(DESIGNS)}, got {d!r}")
    if d == "saltelli" and spec.correlations:
        raise SpecError(f"{spec.origin}: correlation: variance-based (saltelli) designs need independent inputs")
    return d


def resolve_seed(spec: Spec, seed: int | None) -> int:
    """The campaign's seed: the option, else the spec's ``seed``, else 0.

    Parameters
    ----------
    spec : Spec
        The dispersion spec.
    seed : int or None
        The option (``--seed``).

    Returns
    -------
    int
        The seed, >= 0.

    Raises
    ------
    SpecError
        Not an integer >= 0 (one line).
    """
    s = spec.seed if seed is None else seed
    s = 0 if s is None else s
    if not isinstance(s, (int, np.integer)) or isinstance(s, bool) or s < 0:
        raise SpecError(f"{spec.origin}: seed: expected an integer >= 0, got {s!r}")
    return int(s)


def _groups(spec: Spec) -> list[str]:
    return list(dict.fromkeys(g for _c, g in spec.unit_columns()))


def saltelli_problem(spec: Spec) -> dict:
    """The SALib problem over the spec's unit columns; factor groups are the spec's draw groups.

    Parameters
    ----------
    spec : Spec
        The dispersion spec.

    Returns
    -------
    dict
        ``num_vars``, ``names`` and ``bounds`` as ``SALib.sample.sobol`` takes them, and ``groups`` when
        a draw group spans more than one column.
    """
    cols = spec.unit_columns()
    prob = {"num_vars": len(cols), "names": [c for c, _ in cols], "bounds": [[0.0, 1.0]] * len(cols)}
    if len(_groups(spec)) != len(cols):
        prob["groups"] = [g for _, g in cols]
    return prob


def n_runs(spec: Spec, n: int, design: str) -> int:
    """Number of runs of a campaign.

    Parameters
    ----------
    spec : Spec
        The dispersion spec.
    n : int
        Runs, or for design ``saltelli`` the base samples.
    design : str
        The sampling design.

    Returns
    -------
    int
        n, or for saltelli n*(2G+2) (n*(G+2) without second order), G = factor groups.
    """
    if design != "saltelli":
        return n
    g = len(_groups(spec))
    return n * (2 * g + 2 if spec.second_order else g + 2)


MAX_RUNS = 10_000_000
"""Most runs one campaign may plan: the sample table is held in memory (~8 bytes per input column and
run, ~2 GiB at this size for the default spec); beyond it, split the campaign (seeds / --out)."""


def _check_n(spec: Spec, n: int, design: str) -> None:
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise SpecError(f"{spec.origin}: n: expected a run count >= 1, got {n!r}")
    runs = n_runs(spec, int(n), design)
    if runs > MAX_RUNS:
        gib = runs * max(1, len(spec.input_columns())) * 8 / 2**30
        raise SpecError(
            f"{spec.origin}: n: {runs} runs exceed the limit of {MAX_RUNS} per campaign (the sample "
            f"table alone would need ~{gib:.0f} GiB); split it into several campaigns"
        )
    if design == "saltelli":
        if spec.dimension == 0:
            raise SpecError(f"{spec.origin}: params: saltelli needs at least one dispersed parameter")
        if n & (n - 1):
            raise SpecError(
                f"{spec.origin}: n: saltelli needs a power of 2 base samples (Sobol' sequence balance), got {n}"
            )


def unit_design(spec: Spec, seed: int, n: int, design: str) -> np.ndarray:
    """The unit-hypercube design U of a campaign (the reproducibility contract of this module).

    Parameters
    ----------
    spec : Spec
        The dispersion spec.
    seed : int
        The campaign seed.
    n : int
        Runs (saltelli: base samples).
    design : str
        random | lhs | sobol | saltelli.

    Returns
    -------
    ndarray, shape (n_runs, spec.dimension)
        Values in [0, 1), one row per run.
    """
    _check_n(spec, n, design)
    d = spec.dimension
    if design == "random":
        U = np.empty((n, d))
        for i in range(n):
            U[i] = np.random.default_rng([seed, i]).random(d)
    elif d == 0:
        U = np.empty((n_runs(spec, n, design), 0))
    elif design == "lhs":
        U = qmc.LatinHypercube(d, rng=np.random.default_rng([seed, _TAG_LHS])).random(n)
    elif design == "sobol":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # n not a power of 2: balance is lost, fine
            U = qmc.Sobol(d, scramble=True, rng=np.random.default_rng([seed, _TAG_SOBOL])).random(n)
    elif design == "saltelli":
        from SALib.sample import sobol as salib_sobol

        U = salib_sobol.sample(saltelli_problem(spec), n, calc_second_order=spec.second_order, scramble=True, seed=seed)
    else:
        raise SpecError(f"{spec.origin}: design: unknown design {design!r}")
    if spec.correlations:
        U = _iman_conover(spec, U, seed)
    return U


def _iman_conover(spec: Spec, U: np.ndarray, seed: int) -> np.ndarray:
    """Rearrange the correlated columns of U to the target rank correlation (Iman & Conover 1982).

    Marginals (hence the stratification of LHS/Sobol columns) are kept exactly: each column is only
    permuted.
    """
    names = [c for c, _ in spec.unit_columns()]
    corr_cols = sorted({c for a, b, _ in spec.correlations for c in (a, b)}, key=names.index)
    k, n = len(corr_cols), U.shape[0]
    if n < k + 2:
        return U
    R = np.eye(k)
    for a, b, r in spec.correlations:
        i, j = corr_cols.index(a), corr_cols.index(b)
        # Pearson correlation of normal scores that gives Spearman rho (the target is a rank correlation)
        R[i, j] = R[j, i] = 2.0 * math.sin(math.pi * r / 6.0)
    rng = np.random.default_rng([seed, _TAG_IC])
    scores = stats.norm.ppf(np.arange(1, n + 1) / (n + 1))
    M = np.column_stack([rng.permutation(scores) for _ in range(k)])
    E = np.corrcoef(M, rowvar=False)
    T = M @ np.linalg.inv(np.linalg.cholesky(E)).T @ np.linalg.cholesky(R).T
    U = U.copy()
    for j, c in enumerate(corr_cols):
        col = names.index(c)
        ranks = np.argsort(np.argsort(T[:, j], kind="stable"), kind="stable")
        U[:, col] = np.sort(U[:, col])[ranks]
    return U


def sample(spec: Spec, seed: int | None = None, n: int = 1, design: str | None = None) -> pd.DataFrame:
    """The sampled inputs of a campaign: one row per run.

    Parameters
    ----------
    spec : Spec
        The dispersion spec.
    seed : int, optional
        The campaign seed (default: the spec's, else 0).
    n : int
        Runs (saltelli: base samples).
    design : str, optional
        The sampling design (default: the spec's, else random).

    Returns
    -------
    pandas.DataFrame
        ``run_id`` then the sampled Case values (float64), columns ``spec.input_columns()`` (scalars by
        name, triples ``<field>_1..3``, directions ``<field>_<sat>_<x|y|z>``).
    """
    design = resolve_design(spec, design)
    seed = resolve_seed(spec, seed)
    U = unit_design(spec, seed, n, design)
    cols: dict[str, np.ndarray] = {"run_id": np.arange(U.shape[0], dtype=np.int64)}
    j = 0
    for p in spec.dispersed:
        k = len(p.unit_columns())
        vals = p.transform(U[:, j : j + k])
        j += k
        for c, v in zip(p.out_columns(), vals.T):
            cols[c] = np.ascontiguousarray(v, dtype=np.float64)
    return pd.DataFrame(cols)


def run_name(spec: Spec, run_id: int) -> str:
    """The Case name of run ``run_id``: ``<spec name>#<run_id>``.

    Parameters
    ----------
    spec : Spec
        The dispersion spec.
    run_id : int
        The run.

    Returns
    -------
    str
        The name.
    """
    return f"{spec.name}#{int(run_id)}"


def case_for_run(spec: Spec, row) -> Case:
    """The Case of one sampled row.

    Parameters
    ----------
    spec : Spec
        The dispersion spec.
    row : dict or pandas.Series
        A row of :func:`sample` (the spec's input columns, and ``run_id`` when known).

    Returns
    -------
    Case
        The base case with the row's values and the spec's fixed overrides, named by :func:`run_name`.

    Raises
    ------
    SpecError
        The row lacks a parameter's columns.
    mc.model.case.CaseError
        The values make an invalid Case (one line naming the run).
    """
    get = row.get if hasattr(row, "get") else row.__getitem__
    data = dict(spec.fixed_overrides)
    for p in spec.dispersed:
        try:
            vals = [float(get(c)) for c in p.out_columns()]
        except (KeyError, TypeError):
            raise SpecError(f"{spec.origin}: params.{p.name}: row lacks columns {p.out_columns()}") from None
        data[p.name] = _values_to_case(p, vals)
    run_id = get("run_id") if "run_id" in row else None
    data["name"] = run_name(spec, run_id) if run_id is not None else spec.name
    origin = f"{spec.origin} run {run_id}" if run_id is not None else spec.origin
    return case_from_dict(data, origin, spec.base)
