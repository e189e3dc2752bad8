"""Small analytic test models for the DOPRI5 core (numba, nopython).

Each model provides the model-interface functions described in mc/core/models.py
(rhs, events, on_event, on_stop, observe; post_step is a no-op for all of them).
Every function writes into ``stats`` only after checking its length, so any
``stats`` array (even of length 0) is safe.

MODEL_HARMONIC  y = [x, v],  x'' = -w^2 x,  params = [w].
                Event 0 (only if modes[0] != 0): downward zero crossing of x (g = x);
                on_event increments modes[1]. Exact: x = x0 cos wt + (v0/w) sin wt.
                stats[0] = max |x|.
MODEL_KEPLER    y = [x, y, vx, vy], planar two-body r'' = -mu r/|r|^3, params = [mu].
                No events. stats[0] = max r, stats[1] = min r.
MODEL_BOUNCE    y = [z, v], ball under gravity: z' = v, v' = -g * modes[0],
                params = [g, e] or [g, e, apex_flag]; modes = [gravity_on, n_bounces, n_apex].
                Event 0: impact, g0 = z while v <= 0 and z + v^2/(2g) (apex height)
                while v > 0, so the bounce handler re-arms it (fires when z -> <= 0);
                on_event(0): v <- -e v, modes[1] += 1.
                Event 1 (only if params[2] != 0): apex, g1 = v; on_event(1): modes[2] += 1.
                on_stop(i): toggles gravity (modes[0] <- 1 - modes[0]).
                stats[0] = max z, stats[1] = min z.
                Exact (z0 > 0, v0 = 0): first impact at sqrt(2 z0 / g), impact speed
                u1 = sqrt(2 g z0); the k-th flight after that lasts 2 e^k u1 / g
                (Zeno point at t1 + 2 e u1 / (g (1 - e))).
MODEL_BLOWUP    y' = params[0] * y^2 (componentwise); y0 = 1, params = [1] blows up at t = 1.
MODEL_POISON    y' = 1 for t < params[0], NaN for t >= params[0]  (nonfinite rhs test).
"""

import numpy as np
from numba import njit

from .jit import KERNEL

MODEL_HARMONIC = 0
MODEL_KEPLER = 1
MODEL_BOUNCE = 2
MODEL_BLOWUP = 3
MODEL_POISON = 4

_JIT = KERNEL


# ------------------------------------------------------------------ harmonic oscillator
@njit(**_JIT)
def harmonic_rhs(t, y, modes, params, dydt):
    """MODEL_HARMONIC: x'' = -w^2 x, into dydt.

    Parameters
    ----------
    t : float
        Time (model units).
    y : float64[:]
        State [x, v].
    modes : int64[:]
        Modes (see the module docstring).
    params : float64[:]
        [w], the angular frequency.
    dydt : float64[:]
        Output: dy/dt.
    """
    w = params[0]
    dydt[0] = y[1]
    dydt[1] = -w * w * y[0]


@njit(**_JIT)
def harmonic_events(t, y, modes, params, g):
    """MODEL_HARMONIC: event functions into g (g0 = x, a downward zero crossing, only while modes[0] != 0).

    Parameters
    ----------
    t : float
        Time.
    y : float64[:]
        State.
    modes : int64[:]
        Modes.
    params : float64[:]
        Parameters (see the module docstring).
    g : float64[:]
        Output: the event functions; a positive constant when inactive.
    """
    if modes.size > 0 and modes[0] != 0:
        g[0] = y[0]
    else:
        g[0] = 1.0  # inactive: positive constant


@njit(**_JIT)
def harmonic_on_event(j, t, y, modes, params):
    """MODEL_HARMONIC: handle event j (counts the crossings in modes[1]).

    Parameters
    ----------
    j : int
        Event.
    t : float
        Time of the event.
    y : float64[:]
        State, changed in place.
    modes : int64[:]
        Modes, changed in place.
    params : float64[:]
        Parameters.
    """
    if modes.size > 1:
        modes[1] += 1


@njit(**_JIT)
def harmonic_observe(t, y, modes, params, stats):
    """MODEL_HARMONIC: running statistics (stats[0] = max |x|), written only where stats is long enough.

    Parameters
    ----------
    t : float
        Time.
    y : float64[:]
        State.
    modes : int64[:]
        Modes.
    params : float64[:]
        Parameters.
    stats : float64[:]
        Running statistics, updated in place (any length, even 0).
    """
    if stats.size > 0:
        a = abs(y[0])
        if a > stats[0]:
            stats[0] = a


# ------------------------------------------------------------------ Kepler (planar)
@njit(**_JIT)
def kepler_rhs(t, y, modes, params, dydt):
    """MODEL_KEPLER: planar two-body r'' = -mu r / |r|^3, into dydt.

    Parameters
    ----------
    t : float
        Time (model units).
    y : float64[:]
        State [x, y, vx, vy].
    modes : int64[:]
        Modes (see the module docstring).
    params : float64[:]
        [mu], the gravitational parameter.
    dydt : float64[:]
        Output: dy/dt.
    """
    mu = params[0]
    r2 = y[0] * y[0] + y[1] * y[1]
    k = -mu / (r2 * np.sqrt(r2))
    dydt[0] = y[2]
    dydt[1] = y[3]
    dydt[2] = k * y[0]
    dydt[3] = k * y[1]


@njit(**_JIT)
def kepler_observe(t, y, modes, params, stats):
    """MODEL_KEPLER: running statistics (stats[0] = max r, stats[1] = min r), written only where stats is long enough.

    Parameters
    ----------
    t : float
        Time.
    y : float64[:]
        State.
    modes : int64[:]
        Modes.
    params : float64[:]
        Parameters.
    stats : float64[:]
        Running statistics, updated in place (any length, even 0).
    """
    r = np.sqrt(y[0] * y[0] + y[1] * y[1])
    if stats.size > 0 and r > stats[0]:
        stats[0] = r
    if stats.size > 1 and r < stats[1]:
        stats[1] = r


# ------------------------------------------------------------------ bouncing ball
@njit(**_JIT)
def bounce_rhs(t, y, modes, params, dydt):
    """MODEL_BOUNCE: ball under gravity, z' = v, v' = -g modes[0], into dydt.

    Parameters
    ----------
    t : float
        Time (model units).
    y : float64[:]
        State [z, v].
    modes : int64[:]
        Modes (see the module docstring).
    params : float64[:]
        [g, e] or [g, e, apex_flag].
    dydt : float64[:]
        Output: dy/dt.
    """
    dydt[0] = y[1]
    dydt[1] = -params[0] * modes[0]


@njit(**_JIT)
def bounce_events(t, y, modes, params, g):
    """MODEL_BOUNCE: event functions into g (impact and, with params[2] != 0, apex).

    Parameters
    ----------
    t : float
        Time.
    y : float64[:]
        State.
    modes : int64[:]
        Modes.
    params : float64[:]
        Parameters (see the module docstring).
    g : float64[:]
        Output: the event functions; a positive constant when inactive.
    """
    if y[1] <= 0.0:
        g[0] = y[0]
    else:
        # rising: the apex height, > 0 after a bounce; = z at the apex (C1 in time), so
        # the impact is armed again right after the handler has reversed v
        g[0] = y[0] + y[1] * y[1] / (2.0 * params[0])
    if params.size > 2 and params[2] != 0.0:
        g[1] = y[1]
    else:
        g[1] = 1.0  # apex event inactive


@njit(**_JIT)
def bounce_on_event(j, t, y, modes, params):
    """MODEL_BOUNCE: handle event j (impact: v <- -e v, modes[1] += 1; apex: modes[2] += 1).

    Parameters
    ----------
    j : int
        Event.
    t : float
        Time of the event.
    y : float64[:]
        State, changed in place.
    modes : int64[:]
        Modes, changed in place.
    params : float64[:]
        Parameters.
    """
    if j == 0:
        y[1] = -params[1] * y[1]
        modes[1] += 1
    elif j == 1:
        modes[2] += 1


@njit(**_JIT)
def bounce_on_stop(i, t, y, modes, params):
    """MODEL_BOUNCE: the landing on stop i toggles gravity (modes[0] <- 1 - modes[0]).

    Parameters
    ----------
    i : int
        Stop.
    t : float
        Time of the stop.
    y : float64[:]
        State.
    modes : int64[:]
        Modes, changed in place.
    params : float64[:]
        Parameters.
    """
    modes[0] = 1 - modes[0]


@njit(**_JIT)
def bounce_observe(t, y, modes, params, stats):
    """MODEL_BOUNCE: running statistics (stats[0] = max z, stats[1] = min z), written only where stats is long enough.

    Parameters
    ----------
    t : float
        Time.
    y : float64[:]
        State.
    modes : int64[:]
        Modes.
    params : float64[:]
        Parameters.
    stats : float64[:]
        Running statistics, updated in place (any length, even 0).
    """
    if stats.size > 0 and y[0] > stats[0]:
        stats[0] = y[0]
    if stats.size > 1 and y[0] < stats[1]:
        stats[1] = y[0]


# ------------------------------------------------------------------ failure models
@njit(**_JIT)
def blowup_rhs(t, y, modes, params, dydt):
    """MODEL_BLOWUP: y' = params[0] y^2 componentwise (y0 = 1, params = [1] blows up at t = 1), into dydt.

    Parameters
    ----------
    t : float
        Time (model units).
    y : float64[:]
        State y.
    modes : int64[:]
        Modes (see the module docstring).
    params : float64[:]
        [a], the coefficient.
    dydt : float64[:]
        Output: dy/dt.
    """
    for i in range(y.size):
        dydt[i] = params[0] * y[i] * y[i]


@njit(**_JIT)
def poison_rhs(t, y, modes, params, dydt):
    """MODEL_POISON: y' = 1 for t < params[0], NaN after (the non-finite right-hand side test), into dydt.

    Parameters
    ----------
    t : float
        Time (model units).
    y : float64[:]
        State y.
    modes : int64[:]
        Modes (see the module docstring).
    params : float64[:]
        [t_nan], the time the derivative turns NaN.
    dydt : float64[:]
        Output: dy/dt.
    """
    v = 1.0 if t < params[0] else np.nan
    for i in range(y.size):
        dydt[i] = v
