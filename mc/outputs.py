"""The output contract: every summary column and history channel of a run, in one table.

Each entry gives the column's name, its Arrow dtype, its SI unit, a one-line description and where
the value comes from (``source``):

- ``stats:S_NAME``      a running statistic of the geocentric observer (mc/core/geo_layout.py, index
                        constant ``S_NAME``; ``stats:S_NAME+k`` is the entry of tether/reel k), with the
                        conversion ``conv`` (``deg``: rad -> deg; ``count``: float -> int; ``time``:
                        -1 (never) -> NaN);
- ``ext:EXT_NAME:min|max``  the minimum / maximum of a channel over each output interval, kept by
                        the observer (interval extremes; envelopes of peaks are exact whatever the grid);
- ``derived:NAME``      computed by the model layer from the integrator's output (mc/simulate.py);
- ``integrator:NAME``   a counter or status returned by the integrator;
- ``setup:NAME``        a value of the run's set-up.

The model (``run_case``) builds its summary and histories from this table, the campaign builds its
Parquet schemas from it (units in the field metadata), and the report takes its labels from it.  A
summary or history column that is not listed here is an error (tests/ground/test_outputs.py).  Ground layer:
no imports from mc.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "Output",
    "SUMMARY",
    "HISTORY",
    "SUMMARY_BY_NAME",
    "HISTORY_BY_NAME",
    "summary_names",
    "history_names",
    "unit_of",
    "label_of",
    "VECTOR_COMPONENTS",
    "input_component",
    "input_label",
    "input_axis_label",
    "describe",
    "REGIME_COLUMN",
    "STICKSLIP_RULE",
    "TETHERS",
    "KEY_OUTPUTS",
    "DIAGNOSTICS",
    "EXTREME_KEEP_BITS",
    "round_outward",
]

TETHERS = (1, 2, 3)


@dataclass(frozen=True)
class Output:
    name: str
    dtype: str  # Arrow type name: float64, float32, int64, int32, bool, string
    unit: str  # SI unit ("-" dimensionless, "count")
    description: str
    source: str  # see the module docstring
    conv: str = ""  # deg | count | time | "" (stats sources only)
    label: str = ""  # short label for plots and tables (default: the name)
    group: str = "output"  # meta | output | stickslip | reel | cost (report sections)
    keep_bits: int = 0  # float64 stored with this many mantissa bits, rounded outward (0: all 52)

    @property
    def title(self) -> str:
        """Plot label with unit, e.g. ``peak tension (N)``."""
        lab = self.label or self.name
        return lab if self.unit in ("-", "count", "") else f"{lab} ({self.unit})"


EXTREME_KEEP_BITS = 31
"""Mantissa bits the dataset keeps of an interval extreme (of 52): the stored maximum is rounded up and the
minimum down to 31 bits, so an envelope of peaks is never below the true one and exceeds it by at most
2^-31 = 4.7e-10 relative, while the zeroed low bits compress (N = 5000 runs stay under 500 MB)."""


def _per(fmt_name, dtype, unit, fmt_desc, source, conv="", label="", group="output"):
    """One entry per tether/reel k = 1..3; ``{k}`` in the texts, ``+k`` (0-based) appended to stats."""
    out = []
    for k in TETHERS:
        if source.startswith("stats:"):
            src = f"{source}+{k - 1}"
        elif source.startswith("ext:"):
            _, ch, side = source.split(":")
            src = f"ext:{ch}+{k - 1}:{side}"
        else:
            src = source.format(k=k)
        out.append(
            Output(
                fmt_name.format(k=k),
                dtype,
                unit,
                fmt_desc.format(k=k),
                src,
                conv,
                label.format(k=k),
                group,
                EXTREME_KEEP_BITS if src.startswith("ext:") else 0,
            )
        )
    return out


SUMMARY: tuple[Output, ...] = tuple(
    [
        Output(
            "status",
            "int32",
            "-",
            "0: the run reached t_end; else the integrator's (1..99) or the campaign's (100..) status code",
            "integrator:status",
            group="meta",
        ),
        Output(
            "fail_reason",
            "string",
            "-",
            "one-line reason of a non-zero status ('' when ok)",
            "integrator:status",
            group="meta",
        ),
        Output(
            "omega_final",
            "float64",
            "1/s",
            "formation spin about its centre of mass at t_end (absolute)",
            "derived:omega_final",
            label="final spin",
        ),
        Output(
            "omega_final_rel",
            "float64",
            "1/s",
            "formation spin at t_end relative to the orbital frame",
            "derived:omega_final_rel",
            label="final spin (orbital frame)",
        ),
        *_per(
            "side_final_{k}",
            "float64",
            "m",
            "length |Delta r_{k}| of side {k} at t_end",
            "derived:side_final_{k}",
            label="final side {k}",
        ),
        Output(
            "alpha_max_deg",
            "float64",
            "deg",
            "max alpha_k (4.10) over k after t_settle",
            "stats:S_ALPHA_MAX_AFTER",
            "deg",
            label="max alpha after t_settle",
        ),
        Output(
            "alpha_prev_dev_max_deg",
            "float64",
            "deg",
            "max |alpha_k^(k-1) - 60 deg| after t_settle",
            "stats:S_APREV_DEV_MAX_AFTER",
            "deg",
            label="max |alpha_prev - 60| after t_settle",
        ),
        Output(
            "alpha_max_all_deg",
            "float64",
            "deg",
            "max alpha_k over the whole run",
            "stats:S_ALPHA_MAX_ALL",
            "deg",
            label="max alpha (whole run)",
        ),
        Output(
            "alpha_prev_dev_max_all_deg",
            "float64",
            "deg",
            "max |alpha_k^(k-1) - 60 deg| over the whole run",
            "stats:S_APREV_DEV_MAX_ALL",
            "deg",
            label="max |alpha_prev - 60| (whole run)",
        ),
        Output(
            "wrap_max_after_deg",
            "float64",
            "deg",
            "max angle between a tether and the outward normal at its "
            "attachment points after t_settle (> 90: the tether would cut the sphere)",
            "stats:S_WRAP_MAX_AFTER",
            "deg",
            label="max wrap angle after t_settle",
        ),
        Output(
            "tension_max_N",
            "float64",
            "N",
            "peak tension over the tethers and the run (4.2)",
            "stats:S_TMAX",
            label="peak tension",
        ),
        Output(
            "tension_min_after_deploy_N",
            "float64",
            "N",
            "min tension over the tethers after t_settle",
            "stats:S_TMIN_AFTER",
            label="min tension after t_settle",
        ),
        Output(
            "tension_min_N",
            "float64",
            "N",
            "min tension over the tethers after separation (t > 0), at every accepted step, event and stop: "
            "0 once a tether goes slack (the onset of the stick-slip stall)",
            "stats:S_TMIN_ALL",
            label="min tension after separation",
        ),
        Output(
            "slack_events_after_deploy",
            "int64",
            "count",
            "taut -> slack switches after t_settle",
            "stats:S_SLACK_AFTER",
            "count",
            label="slack events after t_settle",
            group="stickslip",
        ),
        Output(
            "slack_events_total",
            "int64",
            "count",
            "taut -> slack switches over the run",
            "stats:S_SLACK_ALL",
            "count",
            label="slack events",
            group="stickslip",
        ),
        *_per(
            "slack_events_{k}",
            "int64",
            "count",
            "taut -> slack switches of tether {k}",
            "stats:S_SLACK_K",
            "count",
            label="slack events tether {k}",
            group="stickslip",
        ),
        Output(
            "first_slack_s",
            "float64",
            "s",
            "time of the first taut -> slack switch (NaN: never)",
            "stats:S_FIRST_SLACK_T",
            "time",
            label="first slack",
            group="stickslip",
        ),
        Output(
            "last_slack_s",
            "float64",
            "s",
            "time of the last taut -> slack switch (NaN: never)",
            "stats:S_LAST_SLACK_T",
            "time",
            label="last slack",
            group="stickslip",
        ),
        Output(
            "reel_stops",
            "int64",
            "count",
            "reel stops (L' = 0) over the reels and the run",
            "stats:S_LOCKS",
            "count",
            label="reel stops",
            group="stickslip",
        ),
        Output(
            "reel_restarts",
            "int64",
            "count",
            "reel restarts (T_k > U_k while stopped) over the reels",
            "stats:S_UNLOCKS",
            "count",
            label="reel restarts",
            group="stickslip",
        ),
        *_per(
            "reel_stops_{k}",
            "int64",
            "count",
            "stops of reel {k}",
            "stats:S_STOPS_K",
            "count",
            label="stops reel {k}",
            group="stickslip",
        ),
        *_per(
            "reel_restarts_{k}",
            "int64",
            "count",
            "restarts of reel {k}",
            "stats:S_RESTARTS_K",
            "count",
            label="restarts reel {k}",
            group="stickslip",
        ),
        Output(
            "stickslip_duration_s",
            "float64",
            "s",
            "duration of the stick-slip phase: last minus first taut -> slack switch (0: no slack)",
            "derived:stickslip_duration_s",
            label="stick-slip phase duration",
            group="stickslip",
        ),
        Output(
            "reel_cycling_span_s",
            "float64",
            "s",
            "last reel restart minus first reel stop (0: no restart); "
            "includes the ordinary stop/restart of a braked reel near L_d",
            "derived:reel_cycling_span_s",
            label="reel stop/restart span",
            group="stickslip",
        ),
        *_per(
            "tension_peak_{k}_N",
            "float64",
            "N",
            "peak tension of tether {k}",
            "stats:S_TMAX_K",
            label="peak tension tether {k}",
            group="stickslip",
        ),
        *_per(
            "tension_peak_t_{k}_s",
            "float64",
            "s",
            "time of the peak tension of tether {k}",
            "stats:S_TMAX_T_K",
            "time",
            label="time of peak tension tether {k}",
            group="stickslip",
        ),
        *_per(
            "reel_push_max_{k}_N",
            "float64",
            "N",
            "peak pushing force -U_{k} of (4.5) (U < 0: the reel must push "
            "tether out) while reel {k} pays out; 0: it only brakes",
            "stats:S_UPUSH_MAX_K",
            label="peak push force reel {k}",
            group="reel",
        ),
        *_per(
            "reel_brake_max_{k}_N",
            "float64",
            "N",
            "peak braking force U_{k} of (4.5) (U > 0) while reel {k} pays out",
            "stats:S_UBRAKE_MAX_K",
            label="peak brake force reel {k}",
            group="reel",
        ),
        *_per(
            "reel_rate_max_{k}_mps",
            "float64",
            "m/s",
            "peak payout rate L_{k}' of reel {k}",
            "stats:S_LDOT_MAX_K",
            label="peak payout rate reel {k}",
            group="reel",
        ),
        *_per(
            "reel_power_max_{k}_W",
            "float64",
            "W",
            "peak mechanical power |U_{k} L_{k}'| at reel {k}",
            "stats:S_POWER_MAX_K",
            label="peak reel power {k}",
            group="reel",
        ),
        Output(
            "body_rate_max_radps",
            "float64",
            "1/s",
            "max body angular rate magnitude over the satellites",
            "stats:S_WMAX",
            label="max body rate",
        ),
        Output(
            "dist_min_m",
            "float64",
            "m",
            "min distance between satellite centres of mass",
            "stats:S_DMIN",
            label="min distance",
        ),
        Output(
            "t_settle_s",
            "float64",
            "s",
            "start of the 'after deployment' statistics (nominal program's t99)",
            "setup:t_settle_s",
            label="t_settle",
        ),
        Output(
            "formed",
            "bool",
            "-",
            "status ok, final sides within 1 % of L_d, no slack after t_settle, wrap "
            "angle < 90 deg after t_settle (mc.simulate.FORMED_RULE)",
            "derived:formed",
            label="formed",
        ),
        Output("steps", "int64", "count", "accepted integrator steps", "integrator:n_accepted", group="cost"),
        Output("rejected", "int64", "count", "rejected integrator steps", "integrator:n_rejected", group="cost"),
        Output("rhs_evals", "int64", "count", "right-hand-side evaluations", "integrator:n_rhs", group="cost"),
        Output("events", "int64", "count", "located mode switches", "integrator:n_events", group="cost"),
        Output("t_reached_s", "float64", "s", "time the integration reached", "integrator:t_reached", group="cost"),
        Output(
            "budget_used_frac",
            "float64",
            "-",
            "largest fraction of a per-run budget used: max(rhs_evals / max_rhs_evals, events / max_events); "
            "a run that reaches 1 stops short of t_end",
            "derived:budget_used_frac",
            label="budget used",
            group="cost",
        ),
        Output(
            "wall_s", "float64", "s", "wall-clock time of the run (not deterministic)", "integrator:wall", group="cost"
        ),
    ]
)

HISTORY: tuple[Output, ...] = tuple(
    [
        Output("t", "float32", "s", "output time; interval extremes cover (previous t, t]", "setup:t_out"),
        *_per(
            "L_{k}",
            "float32",
            "m",
            "unstretched length L_{k} of tether {k} (reel state, 4.4) at t",
            "derived:L_{k}",
            label="L_{k}",
        ),
        Output("omega", "float32", "1/s", "formation spin (absolute) at t", "derived:omega", label="formation spin"),
        *_per(
            "T_{k}_min",
            "float64",
            "N",
            "min tension of tether {k} over the output interval",
            "ext:EXT_T:min",
            label="T_{k} min",
        ),
        *_per(
            "T_{k}_max",
            "float64",
            "N",
            "max tension of tether {k} over the output interval",
            "ext:EXT_T:max",
            label="T_{k} max",
        ),
        *_per(
            "alpha_{k}_min",
            "float64",
            "deg",
            "min alpha_{k} (4.10) over the output interval",
            "ext:EXT_ALPHA:min",
            "deg",
            label="alpha_{k} min",
        ),
        *_per(
            "alpha_{k}_max",
            "float64",
            "deg",
            "max alpha_{k} (4.10) over the output interval",
            "ext:EXT_ALPHA:max",
            "deg",
            label="alpha_{k} max",
        ),
        *_per(
            "alpha_prev_{k}_min",
            "float64",
            "deg",
            "min alpha_{k}^({k}-1) (4.10) over the output interval",
            "ext:EXT_APREV:min",
            "deg",
            label="alpha_prev_{k} min",
        ),
        *_per(
            "alpha_prev_{k}_max",
            "float64",
            "deg",
            "max alpha_{k}^({k}-1) (4.10) over the output interval",
            "ext:EXT_APREV:max",
            "deg",
            label="alpha_prev_{k} max",
        ),
    ]
)

SUMMARY_BY_NAME = {o.name: o for o in SUMMARY}
HISTORY_BY_NAME = {o.name: o for o in HISTORY}
assert len(SUMMARY_BY_NAME) == len(SUMMARY) and len(HISTORY_BY_NAME) == len(HISTORY)

REGIME_COLUMN = "slack_events_total"
STICKSLIP_RULE = (
    "a run stick-slips when a tether goes slack during the run (slack_events_total > 0): slack "
    "stops its reel, re-tensioning restarts it (docs/MODEL.md, findings 1 and 4); a braked reel's "
    "ordinary stops and restarts without slack do not count"
)
KEY_OUTPUTS = (
    "omega_final",
    "alpha_max_deg",
    "alpha_prev_dev_max_deg",
    "tension_max_N",
    "tension_min_after_deploy_N",
    "side_final_1",
)
"""Outputs the report's "what drives the results" section explains."""
DIAGNOSTICS = ("slack_events_total", "stickslip_duration_s", "tension_max_N", "reel_restarts")
"""Internal diagnostics ranked beside the inputs as drivers."""


def summary_names(group: str | None = None) -> list[str]:
    return [o.name for o in SUMMARY if group is None or o.group == group]


def history_names() -> list[str]:
    return [o.name for o in HISTORY]


def unit_of(name: str, default: str = "-") -> str:
    o = SUMMARY_BY_NAME.get(name) or HISTORY_BY_NAME.get(name)
    return o.unit if o else default


def label_of(name: str) -> str:
    """Label with unit for plots, e.g. ``peak tension (N)``; unknown names are returned as they are."""
    o = SUMMARY_BY_NAME.get(name) or HISTORY_BY_NAME.get(name)
    return o.title if o else name


VECTOR_COMPONENTS = {
    "dv_r1_mps": ("radial", "along-track", "normal"),  # the initial orbital frame (mc params: dv_r1_mps)
    "dv_r3_mps": ("radial", "along-track", "normal"),
    "omega0_radps": ("x along tether 1", "y", "z orbit normal"),  # the triangle frame (mc params)
}
"""Names of the components _1.._3 of the 3-D vector inputs, in the frame the case field states."""


def input_component(col: str) -> str:
    """What component ``_1.._3`` of a sampled-input column is: ``dv_r1_mps_2`` -> ``along-track``,
    ``masses_kg_1`` -> ``satellite 1``, ``thrust_N_2`` -> ``engine 2``; '' for other names."""
    stem, _, k = col.rpartition("_")
    if stem in VECTOR_COMPONENTS and k in ("1", "2", "3"):
        return VECTOR_COMPONENTS[stem][int(k) - 1]
    if k in ("1", "2", "3") and stem.endswith(("_kg", "_N", "_deg", "D_over_D", "_asym")):
        return f"{'engine' if stem.endswith(('thrust_N', 'phi_deg')) else 'satellite'} {k}"
    return ""


def input_label(col: str) -> str:
    """A sampled-input column with its component named (the label of text, tables and figure ticks):
    ``dv_r1_mps_2`` -> ``dv_r1_mps_2 (along-track)``, ``masses_kg_1`` -> ``masses_kg_1 (satellite 1)``;
    other names as they are."""
    c = input_component(col)
    return f"{col} ({c})" if c else col


def input_axis_label(col: str, unit: str) -> str:
    """A sampled input's axis label, component and unit in one parenthesis: ``dv_r1_mps_2 (along-track,
    m/s)``, ``t_e_s (s)``."""
    inner = ", ".join(x for x in (input_component(col), unit) if x)
    return f"{col} ({inner})" if inner else col


def describe(name: str) -> str:
    o = SUMMARY_BY_NAME.get(name) or HISTORY_BY_NAME.get(name)
    return o.description if o else ""


def round_outward(values, keep_bits: int, side: str):
    """float64 values with only ``keep_bits`` mantissa bits, rounded away from the inside of the envelope:
    ``side='max'`` towards +inf, ``'min'`` towards -inf (relative change < 2^-keep_bits; NaN and inf kept)."""
    import numpy as np

    a = np.ascontiguousarray(values, dtype=np.float64)
    drop = 52 - int(keep_bits)
    if drop <= 0:
        return a.copy()
    u = a.view(np.uint64)
    mask = np.uint64((1 << drop) - 1)
    magnitude_up = (a >= 0) == (side == "max")  # rounding the magnitude up moves away from 0
    r = np.where(magnitude_up, (u + mask) & ~mask, u & ~mask).view(np.float64)
    return np.where(np.isfinite(a), r, a)
