"""integrate in the shape of the checkout being measured, for the scripts that call it directly
(bench_simulate.py, switch_trace.py) or wrap it (anticipation_check.py, high_order.py, peak_bias.py).

Since issue 28 it takes ``integrate(model, y0, modes, params, t0, t_end, ctl, Record(t_stops, t_out, y_out,
stats, trace))``; an older checkout (``PYTHONPATH=OTHER``) took the Record's arrays one by one.  The
scripts write the new call; this module passes it on as the checkout asks."""

from __future__ import annotations

from collections import namedtuple

from mc.core import dopri5 as _dp

if hasattr(_dp, "Record"):
    Record = _dp.Record
    integrate = _dp.integrate
else:  # a checkout from before Record
    Record = namedtuple("Record", ["t_stops", "t_out", "y_out", "stats", "trace"], defaults=(None,))

    def integrate(model, y0, modes, params, t0, t_end, ctl, rec):
        """The old integrate, called with the Record's arrays one by one."""
        return _dp.integrate(
            model, y0, modes, params, t0, t_end, rec.t_stops, rec.t_out, ctl, rec.stats, rec.y_out, rec.trace
        )


controls = _dp.controls

__all__ = ["Record", "controls", "integrate", "replace_controls"]


def replace_controls(args, **changes):
    """integrate's positional arguments with the Controls among them changed (``ctl._replace(**changes)``),
    wherever the checkout's integrate takes them: for the scripts that wrap ``mc.model.simulate.integrate``."""
    return tuple(a._replace(**changes) if type(a).__name__ == "Controls" else a for a in args)
