"""The input space and the calls of ``mc rare`` (mc.campaign.rare): the iso-probabilistic map from the
standard normal space to the spec's input rows, where a batch of calls is flown (the campaign engine, or this
process), and the limit-state hook OpenTURNS calls.  See mc.campaign.rare's docstring for the method."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd
from scipy import stats

from . import dataset_store as ds
from .api import CampaignOptions, run_campaign
from .execute import CampaignError, run_one
from .sampling import case_for_run
from .spec import Spec

__all__ = ["FAIL_MARGIN", "CALLS_DIR", "RareError", "StandardSpace", "EngineBatches", "DirectBatches"]

FAIL_MARGIN = -1.0
"""g of a call without any margin (status != 0, or a non-finite value): a failure of unit depth."""
_NOT_CRITERIA = ("run_id", "g", "governing", "failed")
"""Columns of a margins frame that are not a criterion's margin."""
CALLS_DIR = "calls"


class RareError(CampaignError):
    """A one-line, user-facing error of ``mc rare`` (exit 2, nothing flown)."""


class _BudgetExhausted(Exception):
    """Raised inside the model hook when the next batch would exceed ``--max-runs``."""


# --- the input space ----------------------------------------------------------------------------------
class StandardSpace:
    """The iso-probabilistic map from the standard normal space to the spec's input rows.

    Parameters
    ----------
    spec : Spec
        The dispersion spec (its dispersed parameters, their marginals, truncations and correlations).
    """

    def __init__(self, spec: Spec):
        self.spec = spec
        self.columns = [c for c, _ in spec.unit_columns()]
        self.dim = len(self.columns)
        R = np.eye(self.dim)
        for a, b, rho in spec.correlations:
            i, j = self.columns.index(a), self.columns.index(b)
            R[i, j] = R[j, i] = 2.0 * math.sin(math.pi * rho / 6.0)
        try:
            self.L = np.linalg.cholesky(R)
        except np.linalg.LinAlgError:
            raise RareError(f"{spec.origin}: correlation: the rank correlations are not positive definite") from None

    def unit(self, Z: np.ndarray) -> np.ndarray:
        """u = Phi(L z) per row (the unit-hypercube design of these points)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=float))
        return stats.norm.cdf(Z @ self.L.T)

    def rows(self, Z: np.ndarray) -> pd.DataFrame:
        """The Case input values of the points Z (rows), columns ``spec.input_columns()``."""
        return self.rows_from_unit(self.unit(Z))

    def rows_from_unit(self, U: np.ndarray) -> pd.DataFrame:
        """The Case input values of unit-hypercube points U (rows, each column in [0, 1]).

        The spec's support is the image of the closed cube: a truncated normal's 0 and 1 are its
        truncation bounds, a uniform's are its low and high (the worst-case search walks this cube).
        """
        U = np.atleast_2d(np.asarray(U, dtype=float))
        if U.shape[1] != self.dim or not np.all((U >= 0.0) & (U <= 1.0)):
            raise RareError(f"unit points: expected {self.dim} columns in [0, 1], got shape {U.shape}")
        cols: dict[str, np.ndarray] = {}
        j = 0
        for p in self.spec.dispersed:
            k = len(p.unit_columns())
            vals = p.transform(U[:, j : j + k])
            j += k
            for c, v in zip(p.out_columns(), vals.T):
                cols[c] = np.ascontiguousarray(v, dtype=np.float64)
        return pd.DataFrame(cols)


# --- where a batch of calls is flown ------------------------------------------------------------------
@dataclass
class EngineBatches:
    """Each batch is a campaign of the given rows in ``out/calls/NNNN`` (resumed when it is there).

    Parameters
    ----------
    spec : Spec
        The spec (and its base case, with the run budget of ``options``).
    out : Path
        The rare-event folder.
    options : CampaignOptions
        jobs, backend, scheduler, run_budget, history, chunk_size of every batch campaign.
    runner : callable, optional
        ``runner(Case) -> RunOutput`` (default: the simulator).
    """

    spec: Spec
    out: Path
    options: CampaignOptions
    runner: Any = None
    n_batches: int = 0

    def __call__(self, rows: pd.DataFrame, seed: int) -> pd.DataFrame:
        d = self.out / CALLS_DIR / f"{self.n_batches:04d}"
        self.n_batches += 1
        opts = dataclasses.replace(
            self.options, rows=rows, seed=seed, resume=(d / ds.MANIFEST).is_file(), nominal=False
        )
        res = run_campaign(self.spec, len(rows), d, opts, runner=self.runner, progress="none")
        if res.interrupted:
            raise KeyboardInterrupt
        if not res.complete:  # pragma: no cover - a lost scheduler raises; this is a safety net
            raise CampaignError(f"{d}: batch incomplete ({res.n_done}/{res.n_runs} runs)")
        return res.summary().sort_values("run_id", kind="stable").reset_index(drop=True)

    def folder(self, k: int) -> str:
        return f"{CALLS_DIR}/{k:04d}"


@dataclass
class DirectBatches:
    """The same calls in this process without writing anything (benchmarks over many seeds): each row's
    Case, the runner and the normalisation of its summary are the engine's own
    (:func:`mc.campaign.execute.run_one`), so the margins are those the engine would store."""

    spec: Spec
    runner: Any
    n_batches: int = 0

    def __call__(self, rows: pd.DataFrame, seed: int) -> pd.DataFrame:
        self.n_batches += 1
        recs = []
        for i, row in enumerate(rows.to_dict("records")):
            row["run_id"] = i
            rec, _h, _ = run_one(self.runner, case_for_run(self.spec, row), i, want_history=False)
            recs.append({**row, **rec, "seed": seed})
        return pd.DataFrame(recs)

    def folder(self, k: int) -> str | None:
        return None


# --- the limit state the methods see ------------------------------------------------------------------
@dataclass
class _Model:
    """OpenTURNS's ``func_sample``: points z -> the batch's g, each call logged."""

    space: StandardSpace
    batches: Any
    margins: Callable
    max_runs: int
    seed: int
    log: Callable | None = None
    Z: list = field(default_factory=list)
    G: list = field(default_factory=list)
    M: list = field(default_factory=list)
    batch_sizes: list = field(default_factory=list)
    criteria: list = field(default_factory=list)

    @property
    def n_calls(self) -> int:
        return int(sum(self.batch_sizes))

    def __call__(self, X) -> np.ndarray:
        Z = np.asarray(X, dtype=float)
        if self.n_calls + len(Z) > self.max_runs:
            raise _BudgetExhausted
        summ = self.batches(self.space.rows(Z), self.seed)
        m = self.margins(summ)
        if not self.criteria:
            self.criteria = [c for c in m.columns if c not in _NOT_CRITERIA]
        M = m[self.criteria].to_numpy(dtype=float)
        if "g" in m.columns:  # the analysis layer's own g (mc.analysis.limit_state)
            g = m["g"].to_numpy(dtype=float)
        else:
            g = np.where(np.isnan(M), FAIL_MARGIN, M).min(axis=1) if M.shape[1] else np.full(len(Z), FAIL_MARGIN)
        self.Z.append(Z)
        self.G.append(g)
        self.M.append(M)
        self.batch_sizes.append(len(Z))
        if self.log is not None:
            self.log(
                f"batch {len(self.batch_sizes) - 1}: {len(Z)} calls (total {self.n_calls}), "
                f"{int((g <= 0).sum())} failing, min g {g.min():+.4g}"
            )
        return g[:, None]

    def stacked(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self.Z:
            return np.empty((0, self.space.dim)), np.empty(0), np.empty((0, len(self.criteria)))
        return np.vstack(self.Z), np.concatenate(self.G), np.vstack(self.M)
