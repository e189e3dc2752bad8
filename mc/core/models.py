"""Model dispatch by integer id for the Runge-Kutta core (mc/core/rk/).

The integrator never receives a Python/numba function as an argument (a first-class
function argument would defeat numba's ``cache=True`` disk cache and force one
specialisation per model); instead it receives an integer ``model`` and calls the nine
dispatch functions below, each an if/elif chain on ``model``.

Interface a model implements (all arrays are C-contiguous; ``y``, ``dydt``, ``g`` float64,
``modes`` int64, ``params`` float64, ``stats`` float64):

rhs(t, y, modes, params, dydt, work)
    Fill dydt = f(t, y; modes, params). ``modes`` are held fixed during a step.
n_events() -> int
    Number of event functions (may be 0).
n_work() -> int
    Size of the float64 scratch array ``work`` the model needs (allocated once per
    integrate call and passed to rhs/events/on_event/observe; contents are undefined
    between calls -- no allocation in the hot loop).
events(t, y, modes, params, g, work[, fresh])
    Fill g[0:n_events]. ``fresh`` (dispatch argument): work holds what the previous
    rhs/events/observe call computed for this same y, which the model may reuse. Event j fires in a step when g_j > 0 at the start of the step
    ("armed") and g_j <= 0 at its end. Return a positive constant to make an event
    inactive (e.g. depending on modes).
on_event(j, t, y, modes, params, stats, work)
    Handle event j at the located time t: may change ``modes`` and components of ``y``
    in place (e.g. reverse a velocity), and count it in ``stats``. The integrator then
    recomputes f.
on_stop(i, t, y, modes, params)
    Called when the integrator lands exactly on t_stops[i] (e.g. engine cut-off).
event_one(k, t, y, modes, params, work) -> float   (optional)
    Event function k alone, for the root finder; the default evaluates all of them.
observe(t, y, modes, params, stats, work[, fresh])
    Called at t0, after every accepted step and after every event/stop handler (at a
    located switch only after the handlers, not also on the left limit); update
    running statistics (maxima, minima) in ``stats``. Must be cheap; must not write
    beyond stats.size.
n_peaks() -> int                                    (optional, default 0)
    Number of peak quantities: smooth functions q_i of the state whose maxima the statistics keep.
peak_rates(t, y, f, modes, params, work, q, dq, reuse)
    q[0:n_peaks] and their time derivatives dq along f = dy/dt (in the modes of the step); the driver
    locates an interior maximum of q_i on a step's dense output (dq_i = 0) where dq_i goes from > 0 to < 0
    over the step and the tangent lines at its ends allow a value above peak_threshold, and calls
    observe on the located state (docs/MODEL.md "Numerical soundness").  ``reuse`` is a sum of the flags
    of mc/core/reuse.py: REUSE_WORK, work holds what the previous rhs/events/observe call computed for this
    y (as ``fresh`` above); REUSE_PEAKS, called right after event handlers at the state whose values q, dq
    hold (recompute only what handlers change).  The model tests each with ``reuse & FLAG``.
peak_threshold(i, t, params, stats) -> float
    The value of q_i that an interior maximum at time t must exceed to move a statistic.
post_step(y, params) -> bool
    Projection after each accepted step (e.g. re-orthonormalising direction-cosine
    matrices); returns True when it changed y. The FSAL derivative is NOT recomputed after it (the change is assumed to
    be of the order of the local error).

Adding a model (e.g. MODEL_GEOCENTRIC = 10, whose kernels mc/core/geocentric.py re-exports):
import its functions at the top of this file and add ONE ``elif model == MODEL_...:``
branch to each of the nine dispatch functions (the places are marked ``# <- add``).

``work`` (rhs, events, on_event, observe) and ``stats`` (on_event) let the geocentric kernels
(geo_rhs(..., dydt, work), geo_on_event(..., stats, work)) run without per-call allocation.

Numba cache caveat: numba's cache invalidation only looks at the timestamp of the file
that defines a cached function, but compiled callers (this file, mc/core/rk/) embed the code
of their callees, and every kernel is compiled with the flags of jit.py, which is not its file either
(a change of those flags alone leaves every kernel on its old cached code).
``drop_stale_caches()`` below therefore deletes every in-tree cache index of mc/core that is older
than the newest mc/core/**/*.py (the next call recompiles). Importing this module changes nothing on disk: the model layer calls it once per
process before its first integration (mc.model.simulate), and tests/conftest.py before the tests. With a cache outside the tree (NUMBA_CACHE_DIR) delete it by hand after
editing a model file.
"""

from pathlib import Path

import numpy as np
from numba import njit

from .jit import KERNEL

from .testmodels import (
    MODEL_HARMONIC,
    MODEL_KEPLER,
    MODEL_BOUNCE,
    MODEL_BLOWUP,
    MODEL_POISON,
    harmonic_rhs,
    harmonic_events,
    harmonic_on_event,
    harmonic_observe,
    kepler_rhs,
    kepler_observe,
    bounce_rhs,
    bounce_events,
    bounce_on_event,
    bounce_on_stop,
    bounce_observe,
    blowup_rhs,
    poison_rhs,
)

from .geocentric import (
    N_EVENTS as GEO_N_EVENTS,
    N_PEAKS as GEO_N_PEAKS,
    N_WORK as GEO_N_WORK,
    geo_event_one,
    geo_events,
    geo_observe,
    geo_on_event,
    geo_on_stop,
    geo_peak_rates,
    geo_peak_threshold,
    geo_post_step,
    geo_rhs,
)

from .tether_chain_model import (
    MODEL_TETHER_CHAIN,
    TC_N_EVENTS,
    TC_N_WORK,
    chain_model_events,
    chain_model_observe,
    chain_model_on_event,
    chain_model_rhs,
)

from .geo_chain_model import (
    GC_N_EVENTS,
    GC_N_WORK,
    MODEL_GEOCENTRIC_CHAIN,
    chain_geo_events,
    chain_geo_on_event,
    chain_geo_rhs,
)
from .geo_chain_observer import chain_geo_observe

MODEL_GEOCENTRIC = 10


def drop_stale_caches():
    """Delete every cache index of mc/core older than its newest source file (see the module docstring).

    Call it before the first call of a jitted function in the process.  It takes no parameters.
    """
    core = Path(__file__).resolve().parent
    try:
        newest = max(p.stat().st_mtime for p in core.rglob("*.py"))  # mc/core/rk/ included
        for idx in core.rglob("__pycache__/*.nbi"):
            if idx.stat().st_mtime < newest:
                idx.unlink(missing_ok=True)
    except (OSError, ValueError):
        pass


__all__ = [
    "MODEL_HARMONIC",
    "MODEL_KEPLER",
    "MODEL_BOUNCE",
    "MODEL_BLOWUP",
    "MODEL_POISON",
    "MODEL_GEOCENTRIC",
    "MODEL_TETHER_CHAIN",
    "MODEL_GEOCENTRIC_CHAIN",
    "rhs",
    "n_events",
    "n_work",
    "events",
    "on_event",
    "on_stop",
    "observe",
    "post_step",
    "drop_stale_caches",
    "n_peaks",
    "peak_rates",
    "peak_threshold",
]

_JIT = KERNEL


@njit(**_JIT)
def rhs(model, t, y, modes, params, dydt, work):
    """Fill dydt with f(t, y) of ``model`` (NaN for an unknown model: the integrator then stops).

    Parameters
    ----------
    model : int
        Model id (MODEL_*).
    t : float
        Time, s (model units for the test models).
    y : float64[:]
        State.
    modes : int64[:]
        Modes held for the step.
    params : float64[:]
        Parameter vector of the model.
    dydt : float64[:]
        Output: dy/dt.
    work : float64[:]
        Scratch of n_work(model) entries.
    """
    if model == MODEL_HARMONIC:
        harmonic_rhs(t, y, modes, params, dydt)
    elif model == MODEL_KEPLER:
        kepler_rhs(t, y, modes, params, dydt)
    elif model == MODEL_BOUNCE:
        bounce_rhs(t, y, modes, params, dydt)
    elif model == MODEL_BLOWUP:
        blowup_rhs(t, y, modes, params, dydt)
    elif model == MODEL_POISON:
        poison_rhs(t, y, modes, params, dydt)
    elif model == MODEL_GEOCENTRIC:
        geo_rhs(t, y, modes, params, dydt, work)
    elif model == MODEL_TETHER_CHAIN:
        chain_model_rhs(t, y, modes, params, dydt, work)
    elif model == MODEL_GEOCENTRIC_CHAIN:
        chain_geo_rhs(t, y, modes, params, dydt, work)
    else:
        # unknown model: poison the derivative so the integrator stops (NONFINITE_STATE)
        for i in range(dydt.size):
            dydt[i] = np.nan


@njit(**_JIT)
def n_events(model):
    """Number of event functions of ``model``.

    Parameters
    ----------
    model : int
        Model id (MODEL_*).

    Returns
    -------
    int
    """
    if model == MODEL_HARMONIC:
        return 1
    elif model == MODEL_BOUNCE:
        return 2
    elif model == MODEL_GEOCENTRIC:
        return GEO_N_EVENTS
    elif model == MODEL_TETHER_CHAIN:
        return TC_N_EVENTS
    elif model == MODEL_GEOCENTRIC_CHAIN:
        return GC_N_EVENTS
    return 0


@njit(**_JIT)
def n_work(model):
    """Length of the float64 scratch array ``work`` of ``model`` (0: none needed).

    Parameters
    ----------
    model : int
        Model id (MODEL_*).

    Returns
    -------
    int
    """
    if model == MODEL_GEOCENTRIC:
        return GEO_N_WORK
    elif model == MODEL_TETHER_CHAIN:
        return TC_N_WORK
    elif model == MODEL_GEOCENTRIC_CHAIN:
        return GC_N_WORK
    return 0


@njit(**_JIT)
def events(model, t, y, modes, params, g, work, fresh):
    """Fill g[0:n_events(model)] with the event functions at (t, y).

    Parameters
    ----------
    model : int
        Model id (MODEL_*).
    t : float
        Time, s (model units for the test models).
    y : float64[:]
        State.
    modes : int64[:]
        Modes held for the step.
    params : float64[:]
        Parameter vector of the model.
    g : float64[:]
        Output: the event functions (an event fires when its g goes from > 0 to <= 0).
    work : float64[:]
        Scratch of n_work(model) entries.
    fresh : bool
        work holds what the previous rhs/events/observe call computed for this very y (may be reused).
    """
    if model == MODEL_HARMONIC:
        harmonic_events(t, y, modes, params, g)
    elif model == MODEL_BOUNCE:
        bounce_events(t, y, modes, params, g)
    elif model == MODEL_GEOCENTRIC:
        geo_events(t, y, modes, params, g, work, fresh)
    elif model == MODEL_TETHER_CHAIN:
        chain_model_events(t, y, modes, params, g, work)
    elif model == MODEL_GEOCENTRIC_CHAIN:
        chain_geo_events(t, y, modes, params, g, work)


@njit(**_JIT)
def event_one(model, k, t, y, modes, params, g, work):
    """Event function k alone at (t, y), for the root finder.

    Parameters
    ----------
    model : int
        Model id (MODEL_*).
    k : int
        Event.
    t : float
        Time, s (model units for the test models).
    y : float64[:]
        State.
    modes : int64[:]
        Modes held for the step.
    params : float64[:]
        Parameter vector of the model.
    g : float64[:]
        Scratch of n_events(model) entries.
    work : float64[:]
        Scratch of n_work(model) entries.

    Returns
    -------
    float
        g_k.
    """
    if model == MODEL_GEOCENTRIC:
        return geo_event_one(k, t, y, modes, params, work)
    events(model, t, y, modes, params, g, work, False)
    return g[k]


@njit(**_JIT)
def on_event(model, j, t, y, modes, params, stats, work):
    """Handle event j at time t (may modify modes and y in place).

    Parameters
    ----------
    model : int
        Model id (MODEL_*).
    j : int
        Event.
    t : float
        Time, s (model units for the test models).
    y : float64[:]
        State.
    modes : int64[:]
        Modes held for the step.
    params : float64[:]
        Parameter vector of the model.
    stats : float64[:]
        Running statistics, updated in place.
    work : float64[:]
        Scratch of n_work(model) entries.
    """
    if model == MODEL_HARMONIC:
        harmonic_on_event(j, t, y, modes, params)
    elif model == MODEL_BOUNCE:
        bounce_on_event(j, t, y, modes, params)
    elif model == MODEL_GEOCENTRIC:
        geo_on_event(j, t, y, modes, params, stats, work)
    elif model == MODEL_TETHER_CHAIN:
        chain_model_on_event(j, t, y, modes, params, work)
    elif model == MODEL_GEOCENTRIC_CHAIN:
        chain_geo_on_event(j, t, y, modes, params, stats, work)


@njit(**_JIT)
def on_stop(model, i, t, y, modes, params):
    """Handle the landing on t_stops[i] (may modify modes and y in place).

    Parameters
    ----------
    model : int
        Model id (MODEL_*).
    i : int
        Stop.
    t : float
        Time, s (model units for the test models).
    y : float64[:]
        State.
    modes : int64[:]
        Modes held for the step.
    params : float64[:]
        Parameter vector of the model.
    """
    if model == MODEL_BOUNCE:
        bounce_on_stop(i, t, y, modes, params)
    elif model == MODEL_GEOCENTRIC or model == MODEL_GEOCENTRIC_CHAIN:
        geo_on_stop(i, t, y, modes, params)


@njit(**_JIT)
def observe(model, t, y, modes, params, stats, work, fresh):
    """Update the running statistics after an accepted step, event or stop.

    Parameters
    ----------
    model : int
        Model id (MODEL_*).
    t : float
        Time, s (model units for the test models).
    y : float64[:]
        State.
    modes : int64[:]
        Modes held for the step.
    params : float64[:]
        Parameter vector of the model.
    stats : float64[:]
        Running statistics, updated in place.
    work : float64[:]
        Scratch of n_work(model) entries.
    fresh : bool
        work holds what the previous rhs/events/observe call computed for this very y (may be reused).
    """
    if model == MODEL_HARMONIC:
        harmonic_observe(t, y, modes, params, stats)
    elif model == MODEL_KEPLER:
        kepler_observe(t, y, modes, params, stats)
    elif model == MODEL_BOUNCE:
        bounce_observe(t, y, modes, params, stats)
    elif model == MODEL_GEOCENTRIC:
        geo_observe(t, y, modes, params, stats, work, fresh)
    elif model == MODEL_TETHER_CHAIN:
        chain_model_observe(t, y, modes, params, stats, work)
    elif model == MODEL_GEOCENTRIC_CHAIN:
        chain_geo_observe(t, y, modes, params, stats, work)


@njit(**_JIT)
def post_step(model, y, params):
    """Projection of the accepted state (no-op for the test models).

    Parameters
    ----------
    model : int
        Model id (MODEL_*).
    y : float64[:]
        Accepted state, changed in place.
    params : float64[:]
        Parameter vector of the model.

    Returns
    -------
    bool
        True if y was changed.
    """
    if model == MODEL_GEOCENTRIC or model == MODEL_GEOCENTRIC_CHAIN:
        return geo_post_step(y, params)
    return False


@njit(**_JIT)
def n_peaks(model):
    """Number of peak quantities of ``model`` (0: none located).

    Parameters
    ----------
    model : int
        Model id (MODEL_*).

    Returns
    -------
    int
    """
    if model == MODEL_GEOCENTRIC:
        return GEO_N_PEAKS
    return 0


@njit(**_JIT)
def peak_rates(model, t, y, f, modes, params, work, q, dq, reuse):
    """The peak quantities q and their rates dq along f at (t, y).

    Parameters
    ----------
    model : int
        Model id (MODEL_*).
    t : float
        Time, s (model units for the test models).
    y : float64[:]
        State.
    f : float64[:]
        dy/dt at (t, y) in the modes of the step.
    modes : int64[:]
        Modes held for the step.
    params : float64[:]
        Parameter vector of the model.
    work : float64[:]
        Scratch of n_work(model) entries.
    q : float64[:]
        Output: the n_peaks(model) peak quantities.
    dq : float64[:]
        Output: their time derivatives.
    reuse : int
        Sum of the flags of mc/core/reuse.py: REUSE_WORK, work holds what the previous rhs/events/observe
        call computed for this very y; REUSE_PEAKS, called right after event handlers at the state (t, y)
        whose values q, dq hold (the model recomputes what the handlers change).  REUSE_NONE: neither.
    """
    if model == MODEL_GEOCENTRIC:
        geo_peak_rates(t, y, f, modes, params, work, q, dq, reuse)


@njit(**_JIT)
def peak_threshold(model, i, t, params, stats):
    """The value an interior maximum of peak quantity i must exceed to move a statistic.

    Parameters
    ----------
    model : int
        Model id (MODEL_*).
    i : int
        Peak quantity.
    t : float
        Time, s (model units for the test models).
    params : float64[:]
        Parameter vector of the model.
    stats : float64[:]
        Running statistics.

    Returns
    -------
    float
        +inf where no statistic can move.
    """
    if model == MODEL_GEOCENTRIC:
        return geo_peak_threshold(i, t, params, stats)
    return np.inf
