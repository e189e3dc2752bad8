"""The driver's arrays, grouped by role (Stages, EventScratch, PeakScratch), what an integrate call records
(Record), its Controls (:func:`controls` from the tolerances and a ControlOptions) and the allocators (once
per integrate call)."""

from collections import namedtuple
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from ..jit import ALLOC, KERNEL
from ..models import (
    n_events as _n_events,
    n_work as _n_work,
    n_peaks as _n_peaks,
)
from .constants import N_RECUR, _N8_EXT, _N8_F


# ---------------------------------------------------------------- the driver's arrays, grouped by role
# Allocated once per integrate call (_alloc_*), passed to the kernels as namedtuples: under the no-NRT
# kernels (mc/core/jit.py) a namedtuple of arrays costs what its arrays passed one by one cost.
Stages = namedtuple("Stages", ["K", "y", "y_new", "f", "ytmp", "yint", "work", "K8", "F", "dk"])
"""The step's arrays (n = state size): K (7, n) the stage rows k_1..k_7 (K[6] = f(t_new, y_new), FSAL);
y, f the state and its derivative at the step's start; y_new its end; ytmp the stage argument (also the
error norm's squares and the initial step's y1); yint a dense-output state (also the initial step's
f1); work the model's scratch (models.n_work); for a DOP853 step (Controls.high_order) K8 (16, n) its
stage rows (K8[12] = f(t_new, y_new), also copied to K[6]; K8[13..15] the dense output's extra stages)
and F (7, n) its dense output's rows; dk int64[2]: dk[0] which dense output the step has (DENSE_K: K,
DENSE_F: F, DENSE_F_PENDING: F not yet computed), dk[1] rhs evaluations of extra stages not yet
counted by the driver."""


EventScratch = namedtuple("EventScratch", ["n", "g_cur", "g_new", "g_tmp", "armed", "fire", "order", "x_lin", "t_fire"])
"""The event arrays (models.n_events = n, at least 1 entry each): g at the step's start (g_cur) and end
(g_new), a scratch g (g_tmp), the armed and handled flags, the root finder's order and linear estimates,
and t_fire (n, N_RECUR) the last firing times per event, newest first."""

PeakScratch = namedtuple("PeakScratch", ["n", "q_a", "dq_a", "q_b", "dq_b", "q_s", "dq_s", "f_d"])
"""The peak arrays (models.n_peaks = n, 0 when integrate's peaks is off; at least 1 entry each): the peak
quantities and rates at the step's start (q_a, dq_a) and end (q_b, dq_b), the locator's scratch (q_s,
dq_s) and a dense derivative f_d (state size)."""

Problem = namedtuple("Problem", ["model", "modes", "params", "stats", "ctl"])
"""What is integrated, one bundle through the driver's phases: model the model id (an int dispatched by
mc/core/models.py: one compilation in the disk cache serves every model), modes int64[m] (held within a
step, changed by the handlers), params float64[p] (read only), stats float64[r] (the running
statistics, observe and on_event), ctl the Controls (None in integrate_fixed).  Under the no-NRT kernels
a namedtuple costs what its members passed one by one cost (numba passes them flattened): free inside the
inlined phases, but a kernel compiled apart pays for every member it is passed, needed or not.  Those that
need no Controls (the DOP853 step, the dense output, the peaks, the event location) get :func:`_slim`'s
Problem, ctl None (passing the whole Problem cost 3-5 % per step; docs/PERFORMANCE.md)."""


@njit(inline="always", **KERNEL)
def _slim(pb):
    """The Problem without its Controls (ctl None), for the kernels compiled apart (not inlined) that need only
    the model, its modes, parameters and statistics: numba passes a bundle to such a kernel member by member,
    and the Controls alone are 17 machine words (atol an array)."""
    return Problem(pb.model, pb.modes, pb.params, pb.stats, None)


Grid = namedtuple("Grid", ["t_stops", "t_out", "y_out"])
"""integrate's times: the stops t_stops float64[s], the output grid t_out float64[q] and its states
y_out float64[q, n]."""

Scratch = namedtuple("Scratch", ["S", "ev", "pk"])
"""The driver's work arrays by role: Stages, EventScratch, PeakScratch (allocated once per integrate)."""

Record = namedtuple("Record", ["t_stops", "t_out", "y_out", "stats", "trace"], defaults=(None,))
"""integrate's times and what a run records: t_stops float64[s] (sorted times in (t0, t_end] on which a step
lands exactly, then on_stop), the output grid t_out float64[q] and its states y_out float64[q, n], the
running statistics stats float64[r] (observe, on_event) and the step trace, float64[m, N_TRACE] or None
(the default: nothing recorded)."""

Controls = namedtuple(
    "Controls",
    [
        "rtol",
        "atol",
        "h0",
        "h_max",
        "max_rhs",
        "max_events",
        "switch_dense",
        "anticipate",
        "micro",
        "peaks",
        "high_order",
    ],
)
"""What integrate is asked to do beyond the interval (build it with :func:`controls`): the tolerances and
the fields of :class:`ControlOptions`, with the canonical types."""


@dataclass(frozen=True)
class ControlOptions:
    """The options of an integrate call beyond its tolerances, with their defaults (:func:`controls` turns
    them and the tolerances into the :class:`Controls` the kernels read).

    Attributes
    ----------
    h0 : float
        Initial step, s (or the model's time unit); <= 0: automatic (HNW II.4).
    h_max : float
        Maximum step; <= 0: unlimited.
    max_rhs : int
        Budget of rhs evaluations (<= 0: unlimited); the integration stops with the status MAX_RHS_EVALS
        before an attempt that would exceed it.
    max_events : int
        Stop with TOO_MANY_EVENTS when event number max_events + 1 is located (its handler is not
        called); < 0: unlimited.
    switch_dense : bool
        State at a located switch from the dense output where the step's error estimate allows
        (default); False: always re-take the step (_end_at_switch).
    anticipate : bool
        End a step just past a crossing predicted from g's values (_anticipate, default); False: the
        step-size controller alone chooses every step.
    micro : bool
        An anticipated step <= MICRO_STEP_FRACTION of the controller's proposal is a micro-step
        (_micro_step) where its error estimate allows (default); False: every step is a DOPRI5 step.
    peaks : bool
        Locate the maxima of the model's peak quantities inside the steps on the dense output and
        observe them there (_refine_peaks, default); False: the statistics see the step ends only.
    high_order : bool
        Take the controller's steps with the DOP853 pair (8th order, 12 rhs per attempt, 7th-order
        dense output at 3 more where a step needs it) instead of DOPRI5; micro-steps and re-taken
        switch steps stay DOPRI5 steps.  Default False (docs/PERFORMANCE.md: where it pays).
    """

    h0: float = -1.0
    h_max: float = -1.0
    max_rhs: int = 0
    max_events: int = -1
    switch_dense: bool = True
    anticipate: bool = True
    micro: bool = True
    peaks: bool = True
    high_order: bool = False


def controls(rtol, atol, options=None, **changes):
    """The :class:`Controls` of an integrate call, with the canonical types (one numba specialisation).

    Parameters
    ----------
    rtol : float
        Relative tolerance (>= 0).
    atol : float64[n]
        Absolute tolerance per state component (> 0), in the component's unit.
    options : ControlOptions, optional
        The other options (default: ``ControlOptions()``, each field's default).
    **changes
        Fields of :class:`ControlOptions` to change (``controls(rtol, atol, max_rhs=10**6)``); an unknown
        name raises TypeError.

    Returns
    -------
    Controls
    """
    o = replace(ControlOptions() if options is None else options, **changes)
    return Controls(
        float(rtol),
        np.ascontiguousarray(atol, dtype=np.float64),
        float(o.h0),
        float(o.h_max),
        int(o.max_rhs),
        int(o.max_events),
        bool(o.switch_dense),
        bool(o.anticipate),
        bool(o.micro),
        bool(o.peaks),
        bool(o.high_order),
    )


@njit(**ALLOC)
def _alloc_stages(model, n):
    """Stages for a state of n components of model ``model`` (uninitialised)."""
    return Stages(
        np.empty((7, n)),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(max(_n_work(model), 1)),
        np.zeros((_N8_EXT, n)),
        np.zeros((_N8_F, n)),
        np.zeros(2, dtype=np.int64),
    )


@njit(**ALLOC)
def _alloc_events(model):
    """EventScratch of model ``model``: g = 1, nothing armed, no firing recorded."""
    ne = _n_events(model)
    ne1 = max(ne, 1)
    return EventScratch(
        ne,
        np.ones(ne1),
        np.ones(ne1),
        np.ones(ne1),
        np.zeros(ne1, dtype=np.bool_),
        np.zeros(ne1, dtype=np.bool_),
        np.zeros(ne1, dtype=np.int64),
        np.zeros(ne1),
        np.full((ne1, N_RECUR), np.nan),
    )


@njit(**ALLOC)
def _alloc_peaks(model, n, peaks):
    """PeakScratch of model ``model`` (n: state size); n_peaks = 0 when ``peaks`` is off."""
    n_pk = _n_peaks(model) if peaks else 0
    npk1 = max(n_pk, 1)
    return PeakScratch(
        n_pk,
        np.zeros(npk1),
        np.zeros(npk1),
        np.zeros(npk1),
        np.zeros(npk1),
        np.zeros(npk1),
        np.zeros(npk1),
        np.empty(n),
    )
