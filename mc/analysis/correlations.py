"""Rank correlations of the outputs with the inputs: Spearman and PRCC, with percentile-bootstrap intervals.

PRCC (partial rank correlation) is the correlation of the ranks of input j and the output after removing
the linear effect of the ranks of all other inputs, computed from the inverse of the rank-correlation
matrix.  The bootstrap re-ranks each resample (up to a sample size, then it reuses the sample's ranks)
and runs in blocks of bounded memory.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import stats


__all__ = ["rank_correlations", "prcc"]


_RERANK_MAX_N = 20000  # above: bootstrap reuses the sample's ranks (see _bootstrap)


def _ranks(a: np.ndarray) -> np.ndarray:
    return stats.rankdata(a, axis=0, method="average")


def _corr_with_last(R: np.ndarray) -> np.ndarray:
    """Pearson correlation of each of the first D columns with the last one."""
    Z = R - R.mean(axis=0)
    sd = np.sqrt((Z**2).sum(axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return (Z[:, :-1] * Z[:, -1:]).sum(axis=0) / (sd[:-1] * sd[-1])


def _prcc_from_ranks(R: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        C = np.corrcoef(R, rowvar=False)
    C = np.nan_to_num(C, nan=0.0)
    np.fill_diagonal(C, 1.0)
    try:
        P = np.linalg.inv(C)
    except np.linalg.LinAlgError:
        P = np.linalg.pinv(C)
    d = np.diag(P)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = -P[:-1, -1] / np.sqrt(d[:-1] * d[-1])
    return np.clip(r, -1.0, 1.0)


def rank_correlations(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman rho of each column of X with y.

    Parameters
    ----------
    X : ndarray, shape (n, d)
        The inputs, one column per input.
    y : ndarray, shape (n,)
        The output.

    Returns
    -------
    ndarray, shape (d,)
        The rank correlation of each input with the output (NaN for a constant column).
    """
    return _corr_with_last(_ranks(np.column_stack([X, y])))


def prcc(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Partial rank correlation coefficient of each column of X with y.

    The correlation of the ranks of input j and the output after removing the linear effect of the ranks
    of all other inputs, from the inverse of the rank-correlation matrix.

    Parameters
    ----------
    X : ndarray, shape (n, d)
        The inputs, one column per input.
    y : ndarray, shape (n,)
        The output.

    Returns
    -------
    ndarray, shape (d,)
        The PRCC of each input with the output.
    """
    return _prcc_from_ranks(_ranks(np.column_stack([X, y])))


def _tie_groups(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column j: the index of each row's value among the column's distinct values in ascending order
    (G[:, j]) and the number of distinct values (counts[j])."""
    n, p = A.shape
    G = np.empty((n, p), np.int64)
    counts = np.empty(p, np.int64)
    for j in range(p):
        order = np.argsort(A[:, j], kind="stable")
        v = A[order, j]
        gid = np.cumsum(np.r_[True, v[1:] != v[:-1]]) - 1
        G[order, j] = gid
        counts[j] = gid[-1] + 1 if n else 0
    return G, counts


def _resample_ranks(G: np.ndarray, counts: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Average ranks (as scipy.stats.rankdata(method='average')) of each resample ``A[idx[b]]`` along the
    rows, without sorting: a value's rank is the number of resampled values below its tie group plus
    (the group's size in the resample + 1) / 2.  O(B n) per column."""
    B, n = idx.shape
    p = G.shape[1]
    R = np.empty((B, p, n))  # (resample, column, row): rows contiguous for the matrix products
    off = np.arange(B)[:, None]
    for j in range(p):
        k = int(counts[j])
        g = G[idx, j]  # (B, n) tie group of each drawn row
        cnt = np.bincount((off * k + g).ravel(), minlength=B * k).reshape(B, k)
        avg = (np.cumsum(cnt, axis=1) - cnt) + (cnt + 1) / 2.0
        R[:, j, :] = np.take_along_axis(avg, g, axis=1)
    return R


def _boot_block(A, R0, idx, groups=None):
    """Spearman and PRCC of each input with the output for a block of resamples ``idx`` (B, n) at once
    (the resamples re-ranked exactly, see _resample_ranks; R0 is used above _RERANK_MAX_N runs)."""
    n = A.shape[0]
    if n <= _RERANK_MAX_N:
        G, counts = groups if groups is not None else _tie_groups(A)
        R = _resample_ranks(G, counts, idx)
    else:
        R = np.ascontiguousarray(R0[idx].transpose(0, 2, 1))
    Z = R - R.mean(axis=2, keepdims=True)
    C = np.einsum("bin,bjn->bij", Z, Z)  # (B, p, p) scatter matrices; einsum: no BLAS threads (they thrash
    # on a loaded 2-core machine: 25 s instead of 1 s for 200 resamples of 5000 x 31)
    d = np.sqrt(np.einsum("bii->bi", C))
    with np.errstate(invalid="ignore", divide="ignore"):
        C = C / (d[:, :, None] * d[:, None, :])
    sp = C[:, :-1, -1].copy()
    C = np.nan_to_num(C, nan=0.0)
    k = C.shape[1]
    C[:, np.arange(k), np.arange(k)] = 1.0
    try:
        P = np.linalg.inv(C)
    except np.linalg.LinAlgError:
        P = np.linalg.pinv(C)
    dp = np.einsum("bii->bi", P)
    with np.errstate(invalid="ignore", divide="ignore"):
        pr = -P[:, :-1, -1] / np.sqrt(dp[:, :-1] * dp[:, -1:])
    return sp, np.clip(pr, -1.0, 1.0)


_BOOT_BLOCK_BYTES = 64 * 2**20


def _bootstrap(X, y, n_boot, confidence, rng):
    """Percentile-bootstrap intervals of Spearman and PRCC.  The resamples are drawn at once and evaluated
    in blocks of ~64 MB: exact ranks of each resample from the sample's tie groups (no sort per resample),
    correlation matrices and their inverses batched in numpy."""
    n = len(y)
    A = np.column_stack([X, y])
    R0 = _ranks(A)
    sp0, pr0 = _corr_with_last(R0), _prcc_from_ranks(R0)
    idx = rng.integers(0, n, (n_boot, n))
    block = max(1, int(_BOOT_BLOCK_BYTES // (8 * A.size * 3)))
    groups = _tie_groups(A) if n <= _RERANK_MAX_N else None
    sps, prs = [], []
    for b0 in range(0, n_boot, block):
        sp, pr = _boot_block(A, R0, idx[b0 : b0 + block], groups)
        sps.append(sp)
        prs.append(pr)
    a = (1.0 - confidence) / 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sp_lo, sp_hi = np.nanquantile(np.concatenate(sps), [a, 1 - a], axis=0) if n_boot else (sp0 * np.nan,) * 2
        pr_lo, pr_hi = np.nanquantile(np.concatenate(prs), [a, 1 - a], axis=0) if n_boot else (pr0 * np.nan,) * 2
    return sp0, sp_lo, sp_hi, pr0, pr_lo, pr_hi
