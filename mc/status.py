"""Status codes of a run, as data, in one table (in the style of sgp4's error codes; ground layer).

Every run's ``status`` in a campaign dataset is one of these.  0..99 come from the integrator (the
numba core returns them); 100..199 are set by the campaign when a run could not give outputs of its
own (the runner raised, the case was invalid, the chunk's watchdog expired, the output broke the
contract).  The codes are plain module-level Python ints, so numba freezes them as compile-time
constants inside jitted code (``from mc.status import OK`` works in @njit functions).
"""

OK = 0  # reached t_end
STEP_UNDERFLOW = 1  # step size fell below MIN_STEP_ULPS ulps of t
MAX_RHS_EVALS = 2  # the next step would exceed the right-hand-side evaluation budget
NONFINITE_STATE = 3  # state, derivative or error estimate became NaN/inf and could not be avoided
TOO_MANY_EVENTS = 4  # more than max_events events were located
INVALID_INPUT = 5  # inconsistent array shapes / tolerances / time interval (checked, no exception)

# set by the campaign (mc/campaign/execute.py), never by the integrator
RUNNER_EXCEPTION = 100  # the runner raised; fail_reason = the exception's one-line text
INVALID_CASE = 101  # the drawn parameters do not make a valid Case (should not happen: the spec checks)
WATCHDOG = 102  # not run: its chunk's wall-clock watchdog had expired (the last resort; machine-dependent)
BAD_OUTPUT = 103  # the runner returned something that breaks the RunOutput contract

STATUS_MESSAGES = {
    OK: ("ok", "integration reached t_end"),
    STEP_UNDERFLOW: ("step_underflow", "step size fell below 10 ulps of t (stiff, singular or discontinuous rhs)"),
    MAX_RHS_EVALS: ("max_rhs_evals", "budget of right-hand-side evaluations (max_rhs) exhausted"),
    NONFINITE_STATE: ("nonfinite_state", "state, derivative or error estimate became NaN or infinite"),
    TOO_MANY_EVENTS: ("too_many_events", "more than max_events events located (chattering or Zeno behaviour)"),
    INVALID_INPUT: ("invalid_input", "inconsistent shapes, non-positive tolerances or t_end < t0"),
    RUNNER_EXCEPTION: ("exception", "the runner raised (fail_reason: its one-line message)"),
    INVALID_CASE: ("invalid_case", "the drawn parameters do not make a valid case"),
    WATCHDOG: ("watchdog", "not run: the chunk's wall-clock watchdog had expired"),
    BAD_OUTPUT: ("bad_output", "the runner's output breaks the output contract"),
}


def name(code: int) -> str:
    """Short name of a status code, e.g. ``name(1) == 'step_underflow'``."""
    return STATUS_MESSAGES.get(int(code), ("unknown", ""))[0]


def describe(code: int) -> str:
    """One-line human-readable description, e.g. ``'1 step_underflow: step size fell ...'``."""
    code = int(code)
    short, reason = STATUS_MESSAGES.get(code, ("unknown", "unknown status code"))
    return f"{code} {short}: {reason}"
