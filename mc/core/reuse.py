"""The flags of the model interface's ``reuse`` argument (``peak_rates``, mc/core/models.py): what a model
kernel called again at the same state may take from its previous calls instead of recomputing it.

A call passes their sum (bitwise or); a model tests each flag with ``reuse & FLAG``.  The integer is
model-independent: every model's ``peak_rates`` reads the same two flags.
"""

REUSE_NONE = 0
"""Nothing: compute everything from (t, y, f)."""

REUSE_WORK = 1
"""``work`` holds what the previous rhs/events/observe call computed for this very y (the geocentric model's
tether geometry)."""

REUSE_PEAKS = 2
"""``q`` and ``dq`` hold this state's values from before the event handlers that just ran: recompute only
what a handler can change (the geocentric model's tensions, after a mode switch or L' = 0, and body rates,
after a tension torque changed; its angles depend on positions, velocities and DCMs only, which no handler
changes)."""

__all__ = ["REUSE_NONE", "REUSE_WORK", "REUSE_PEAKS"]
