"""Plain-Python convenience: :func:`solve` (canonical dtypes, one numba specialisation) and its
:class:`Solution`."""

from dataclasses import dataclass

import numpy as np

from ...status import OK, describe
from .bundles import Record, controls
from .driver import integrate


@dataclass(frozen=True)
class Solution:
    """Result of :func:`solve` (plain Python)."""

    status: int
    t_reached: float
    n_accepted: int
    n_rejected: int
    n_rhs: int
    n_events: int
    t_out: np.ndarray
    y_out: np.ndarray
    modes: np.ndarray
    stats: np.ndarray

    @property
    def success(self) -> bool:
        return self.status == OK

    @property
    def message(self) -> str:
        return describe(self.status)


def solve(model, y0, t_span, *, modes=None, params=(), t_stops=(), t_out=None, stats=None, trace=None, **options):
    """Convenience wrapper around :func:`integrate` (not jitted), shaped as ``scipy.integrate.solve_ivp``.

    Converts arguments to the canonical dtypes (one numba specialisation), broadcasts a scalar atol,
    defaults t_out to [t0, t_end], modes to int64 zeros(1) and stats to zeros(4); copies modes.

    Parameters
    ----------
    model : int
        Model id (mc.core.models).
    y0 : array_like, shape (n,)
        Initial state.
    t_span : float or (float, float)
        The interval (t0, t_end), or its end t_end alone (t0 = 0).
    modes : array_like of int, optional
        Initial modes.
    params : array_like of float
        Model parameters.
    t_stops : array_like of float
        Sorted stop times in (t0, t_end].
    t_out : array_like of float, optional
        Output grid (default [t0, t_end]).
    stats : array_like of float, optional
        Initial running statistics.
    trace : float64[m, N_TRACE], optional
        Step trace to fill.
    **options
        rtol (default 1e-6), atol (scalar or per component, default 1e-9) and the fields of
        :class:`ControlOptions` (h0, h_max, max_rhs, max_events, switch_dense, anticipate, micro, peaks,
        high_order).

    Returns
    -------
    Solution
    """
    t0, t_end = (0.0, t_span) if np.ndim(t_span) == 0 else t_span
    y0 = np.ascontiguousarray(y0, dtype=np.float64).ravel()
    n = y0.size
    modes = np.zeros(1, np.int64) if modes is None else np.array(modes, dtype=np.int64).ravel()
    params = np.ascontiguousarray(params, dtype=np.float64).ravel()
    t_stops = np.ascontiguousarray(t_stops, dtype=np.float64).ravel()
    t_out = (
        np.array([t0, t_end], dtype=np.float64)
        if t_out is None
        else np.ascontiguousarray(t_out, dtype=np.float64).ravel()
    )
    rtol = options.pop("rtol", 1e-6)
    atol = np.broadcast_to(np.asarray(options.pop("atol", 1e-9), dtype=np.float64), (n,))
    ctl = controls(rtol, atol, **{"h0": 0.0, "h_max": 0.0, **options})
    stats = np.zeros(4) if stats is None else np.array(stats, dtype=np.float64).ravel()
    y_out = np.empty((t_out.size, n))
    st, tr, na, nr, nf, nev = integrate(
        int(model), y0, modes, params, float(t0), float(t_end), ctl, Record(t_stops, t_out, y_out, stats, trace)
    )
    return Solution(int(st), float(tr), int(na), int(nr), int(nf), int(nev), t_out, y_out, modes, stats)
