"""Pure-numba Runge-Kutta core: Dormand-Prince 5(4) and 8(5,3) with dense output, exact landing on stop
times, event location and status codes.

Method: the embedded pair RK5(4)7M of Dormand & Prince (1980) with local extrapolation (the 5th-order
solution is propagated), FSAL, error control on the embedded 4th-order solution, the 4th-order
continuous extension of Shampine (1986) for dense output; the step-size controller and the automatic
initial step follow Hairer, Norsett & Wanner, Solving ODEs I, 2nd ed., Sec. II.4 (also scipy.integrate
RK45); DOP853 (HNW II.5, SciPy DOP853) where Controls.high_order asks for it.  The model is dispatched by
integer id through mc/core/models.py (a function argument would defeat numba's disk cache).

Public functions (numba kernels, mc/core/jit.py, except ``controls`` and ``solve``):

controls(rtol, atol, options=None, **changes) -> Controls
    (what integrate is asked to do: the tolerances and a ControlOptions, h0, h_max, max_rhs, max_events,
    switch_dense, anticipate, micro, peaks, high_order, with changes to its fields)
Record(t_stops, t_out, y_out, stats, trace=None)   (the stops and what a run records)
integrate(model, y0, modes, params, t0, t_end, ctl, rec)
    -> (status, t_reached, n_accepted, n_rejected, n_rhs, n_events)
integrate_fixed(model, y0, modes, params, t0, t_end, n_steps, y_end) -> (status, n_rhs)
solve(model, y0, t_span, ...) -> Solution         (plain-Python convenience wrapper, as solve_ivp)

Files, lowest first (each imports only those above it):

=====================  ====================================================================================
tableau_dopri5.py      DOPRI5's Butcher tableau and controller constants, as data
tableau_dop853.py      DOP853's tableau, error weights and dense-output coefficients, as data
constants.py           named constants; trace columns TR_*/TRF_*; dense-output kinds; the tableaux frozen
bundles.py             the driver's arrays by role (Stages, EventScratch, PeakScratch), Record, Controls
steps.py               the steps and their error norms (_dp_step, _micro_step, _dp8_step, _error_norm[8])
dense.py               dense output (_dense, _dense8, _ensure_dense, _dense_any, their derivatives)
peaks.py               maxima of the peak quantities on the dense output (_refine_peaks, _locate_peak)
control.py             step-size controller (_initial_step, _attempt_step)
switching.py           event location, the step's end at a switch, anticipation, the handlers
phases.py              the driver's phases (inline kernels of the step loop)
driver.py              integrate (allocates once) -> _drive (the no-NRT step loop), integrate_fixed
solve.py               the plain-Python wrapper solve and its Solution
=====================  ====================================================================================

Kept as measured: the step loop (_drive and every kernel it calls) is compiled without reference
counting (jit.KERNEL, ``_nrt=False``); only integrate, integrate_fixed and the allocators use NRT.
"""

from .bundles import ControlOptions, Controls, EventScratch, PeakScratch, Record, Stages, controls
from .constants import (
    N_TRACE,
    TR_ERR,
    TR_EVENT,
    TR_FLAGS,
    TR_H,
    TR_H_CTRL,
    TR_REJECTED,
    TR_RHS,
    TR_T,
    TRF_ANTICIPATED,
    TRF_MICRO,
    TRF_PEAK,
    TRF_RETAKEN,
)
from .driver import integrate, integrate_fixed
from .solve import Solution, solve

__all__ = [
    "ControlOptions",
    "Controls",
    "Record",
    "EventScratch",
    "PeakScratch",
    "Stages",
    "controls",
    "integrate",
    "integrate_fixed",
    "solve",
    "Solution",
    "N_TRACE",
    "TR_T",
    "TR_H",
    "TR_H_CTRL",
    "TR_EVENT",
    "TR_FLAGS",
    "TR_RHS",
    "TR_ERR",
    "TR_REJECTED",
    "TRF_ANTICIPATED",
    "TRF_MICRO",
    "TRF_RETAKEN",
    "TRF_PEAK",
]
