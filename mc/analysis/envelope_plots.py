"""The report's envelope figures (matplotlib, Agg): per channel group the deployment phase beside the whole
run, bands over the completed runs, the nominal program, the worst and failed runs, the requirement limits
and the change of output step.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


from .envelopes import Envelope  # noqa: E402

from . import figure_io

__all__ = ["plot_envelopes", "grid_change", "ENVELOPE_GROUPS", "DEPLOY_ZOOM_S", "MAX_WORST_TRACES", "LIMITS"]


DEPLOY_ZOOM_S = 160.0
"""The left panels of the envelopes: 0..160 s, the thrust phase and the first swing of the tethers."""


MAX_WORST_TRACES = 3


# figure name -> (title, channels, display unit)
ENVELOPE_GROUPS = {
    "alpha": (
        "tether angle alpha_k to the satellite axis (max per output interval)",
        ["alpha_1_max", "alpha_2_max", "alpha_3_max"],
        "deg",
    ),
    "alpha_prev": (
        "angle alpha_prev_k to the previous tether (max and min per output interval)",
        ["alpha_prev_1_max", "alpha_prev_2_max", "alpha_prev_3_max"],
        "deg",
    ),
    "tension": ("tether tension T_k (peak per output interval)", ["T_1_max", "T_2_max", "T_3_max"], "N"),
    "length": ("unstretched tether length L_k", ["L_1", "L_2", "L_3"], "m"),
    "omega": ("formation spin omega (absolute) against the nominal program", ["omega"], "1/s"),
}


LIMITS = {
    # summary column of a requirement -> (envelope group, how it bounds the history)
    "alpha_max_deg": ("alpha", "upper_after"),
    "alpha_max_all_deg": ("alpha", "upper_all"),
    "alpha_prev_dev_max_deg": ("alpha_prev", "dev60_after"),
    "alpha_prev_dev_max_all_deg": ("alpha_prev", "dev60_all"),
    "tension_max_N": ("tension", "upper_all"),
    "tension_min_after_deploy_N": ("tension", "lower_after"),
    "omega_final": ("omega", "final_abs"),
}
"""Which requirement limits are drawn on which envelope (and over which part of the run)."""


_BAND_COLORS = {0.99: "#c6dbef", 0.90: "#9ecae1", 0.50: "#4292c6"}


WORST_COLORS = ("#e6550d", "#a63603", "#fd8d3c")


def _tau_axis(ax, omega_orb: float, what: str = ""):
    w = float(omega_orb)
    sec = ax.secondary_xaxis("top", functions=(lambda t: t * w, lambda tau: tau / w))
    sec.set_xlabel(what + r"$\tau = \omega_{orb} t$  (rad)", fontsize=8)
    sec.tick_params(labelsize=7)


def grid_change(t) -> tuple[float, float, float] | None:
    """Where the output step of a two-step time grid changes.

    The default output grid is 0.5 s to t_settle and 10 s after.  Interval extremes are taken over the
    output interval, so they jump there by construction: the envelopes mark it.

    Parameters
    ----------
    t : array_like
        The time grid, s.

    Returns
    -------
    tuple of (float, float, float) or None
        (t where the step changes, step before, step after), s; None when the grid has one step.
    """
    t = np.asarray(t, float)
    if t.size < 4:
        return None
    dt = np.diff(t)
    dt = dt[dt > 0]
    if dt.size < 3:
        return None
    lo, hi = np.median(dt[: max(1, dt.size // 10)]), np.median(dt[-max(1, dt.size // 10) :])
    if hi < 1.5 * lo:
        return None
    d = np.diff(t)
    j = int(np.argmax(d > 1.5 * lo))
    return float(t[j]), float(lo), float(hi)


def _limits_for(reqs, group: str) -> list[tuple[str, object, str]]:
    """(kind, value, label) of the requirement limits drawn on an envelope group (generic: any criterion
    on a column of LIMITS, whatever its name)."""
    out = []
    for c in getattr(reqs, "criteria", ()):
        for col in c.columns:
            if col not in LIMITS or LIMITS[col][0] != group or isinstance(c.value, bool):
                continue
            kind = LIMITS[col][1]
            if kind == "final_abs":
                out.append((kind, tuple(c.thresholds()), f"{c.name}: {c.limit_text()} {c.unit} at t_end"))
            else:
                out.append((kind, float(c.value), f"{c.name}: {c.label}"))
    return out


def _draw_limits(ax, limits, t_settle, t_end, show_label, t_lo=0.0):
    for kind, v, _lab in limits:
        if kind == "final_abs":
            span = max(t_end - t_lo, 1.0)
            for y in v:
                ax.plot(
                    [t_end - 0.04 * span, t_end],
                    [y, y],
                    color="#d62728",
                    lw=2.2,
                    zorder=8,
                    label=("requirement" if show_label and y == v[0] else None),
                )
            continue
        t0 = t_settle if kind.endswith("_after") else 0.0
        if t0 is None:
            t0 = 0.0
        ys = {
            "upper_after": [v],
            "upper_all": [v],
            "lower_after": [v],
            "dev60_after": [60.0 - v, 60.0 + v],
            "dev60_all": [60.0 - v, 60.0 + v],
        }[kind]
        for i, y in enumerate(ys):
            if t0 < t_end:
                ax.plot(
                    [max(t0, t_lo), t_end],
                    [y, y],
                    color="#d62728",
                    lw=1.3,
                    ls="--",
                    zorder=7,
                    label=("requirement" if show_label and i == 0 else None),
                )
            if kind.endswith("_after") and t0 > t_lo:  # the same limit where no requirement applies
                ax.plot(
                    [t_lo, t0],
                    [y, y],
                    color="#d62728",
                    lw=0.9,
                    ls=":",
                    alpha=0.7,
                    zorder=7,
                    label=("limit, not required before t_settle" if show_label and i == 0 else None),
                )


@dataclass(frozen=True)
class _EnvelopeOptions:
    """The per-call options of :func:`plot_envelopes` that every panel reads."""

    failed_ids: list
    worst_ids: list
    max_traces: int
    t_settle: float | None
    t_min: float | None
    zoom_s: float


def plot_envelopes(
    envs: dict[str, Envelope],
    out_dir,
    omega_orb: float,
    *,
    failed_ids=(),
    worst_ids=(),
    max_traces: int = MAX_WORST_TRACES,
    reqs=None,
    t_settle: float | None = None,
    t_min: float | None = None,
    zoom_s: float = DEPLOY_ZOOM_S,
) -> list[tuple[str, str]]:
    """One figure per channel group: the deployment phase (left) beside the whole run (right).

    Bands over the completed runs, the nominal program thin black, at most ``max_traces`` worst and failed
    runs, requirement limits (dotted where they do not apply), the controller's tension floor T_min on the
    tension panels, t_settle and, on the interval-extreme channels, the change of output step.

    Parameters
    ----------
    envs : dict
        Channel -> :class:`mc.analysis.envelopes.Envelope`.
    out_dir : str or Path
        Where the PNGs are written.
    omega_orb : float
        Orbital rate, 1/s (the top axis tau = omega_orb t).
    failed_ids : sequence of int
        Failed runs traced.
    worst_ids : sequence of int
        Worst completed runs traced.
    max_traces : int
        Traces drawn at most of each kind.
    reqs : Requirements, optional
        The criteria whose limits are drawn.
    t_settle : float, optional
        End of the deployment, s.
    t_min : float, optional
        The controller's tension floor, N.
    zoom_s : float
        Length of the deployment panel, s.

    Returns
    -------
    list of tuple of (str, str)
        (file name, caption) per figure written.
    """
    out_dir = Path(out_dir)
    failed_ids, worst_ids = [int(i) for i in failed_ids], [int(i) for i in worst_ids]
    opt = _EnvelopeOptions(failed_ids, worst_ids, max_traces, t_settle, t_min, zoom_s)
    made = []
    for key, (title, chans, unit) in ENVELOPE_GROUPS.items():
        chans = [c for c in chans if c in envs]
        if not chans:
            continue
        limits = _limits_for(reqs, key) if reqs is not None else []
        fig, axes = plt.subplots(
            len(chans),
            2,
            figsize=(11, 2.3 * len(chans) + 0.9),
            squeeze=False,
            sharex="col",
            gridspec_kw=dict(width_ratios=(1, 1.35)),
        )
        extremes = any(c.endswith(("_max", "_min")) for c in chans)
        change = None
        for row, c in enumerate(chans):
            change = _envelope_row(axes, row, envs, c, unit, key, limits, extremes, opt)
        _envelope_finish(fig, axes, envs, chans, title, omega_orb)
        made.append(
            (
                figure_io.save_figure(fig, out_dir, f"envelope_{key}.png"),
                _envelope_caption(title, key, limits, change, opt),
            )
        )
    return made


def _envelope_row(axes, row, envs, c, unit, key, limits, extremes, opt) -> tuple[float, float, float] | None:
    """Draw channel ``c``'s row of an envelope figure (both panels); return its change of output step."""
    e = envs[c]
    t = e.t
    t_end = float(np.nanmax(t)) if t.size else 1.0
    t_settle = opt.t_settle
    ts = t_settle if (t_settle is not None and 0 < t_settle < t_end) else None
    change = grid_change(t) if extremes else None
    partner = envs.get(c.replace("_max", "_min")) if c.endswith("_max") else None
    for col, ax in enumerate(axes[row]):
        t_hi = min(opt.zoom_s, t_end) if col == 0 else t_end
        sel = t <= t_hi
        _envelope_curves(ax, e, partner, sel, row, col, opt)
        _envelope_marks(ax, ts, t_hi, change, row, col)
        _draw_limits(ax, [lm for lm in limits if col == 1 or lm[0] != "final_abs"], ts, t_hi, col == 1 and row == 0)
        if key == "tension" and opt.t_min is not None and np.isfinite(opt.t_min):
            ax.axhline(
                opt.t_min,
                color="#31a354",
                lw=1.0,
                ls="--",
                zorder=7,
                label=f"T_min = {opt.t_min:g} N (controller floor)" if col == 1 and row == 0 else None,
            )
        ax.set_xlim(0.0, t_hi * 1.005)
        if key == "omega":
            _spin_log_axis(ax, e, sel, col, limits)
        ax.set_ylabel(f"{c} ({unit})", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[row, 0].set_title(f"deployment phase 0 .. {opt.zoom_s:g} s" if row == 0 else "", fontsize=8)
    axes[row, 1].set_title("", fontsize=8)
    return change


def _envelope_curves(ax, e: Envelope, partner, sel, row, col, opt) -> None:
    """Draw one envelope panel's bands, min/max, median, nominal program and failed and worst runs."""
    t = e.t
    for lv, lo, hi in ((0.99, 0.005, 0.995), (0.90, 0.05, 0.95), (0.50, 0.25, 0.75)):
        if lo in e.q and hi in e.q:
            ax.fill_between(
                t[sel],
                e.q[lo][sel],
                e.q[hi][sel],
                color=_BAND_COLORS[lv],
                lw=0,
                label=f"{lv:.0%} band" if col == 0 else None,
            )
    lo_line = partner.min if partner is not None else e.min
    ax.plot(t[sel], e.max[sel], color="#6baed6", lw=0.6, ls=":", label="min / max" if col == 0 else None)
    ax.plot(t[sel], lo_line[sel], color="#6baed6", lw=0.6, ls=":")
    ax.plot(t[sel], e.median[sel], color="#08306b", lw=1.2, label="median" if col == 0 else None, zorder=5)
    if e.nominal is not None:
        ax.plot(
            t[sel],
            e.nominal[sel],
            color="k",
            lw=0.6,
            label="nominal program" if col == 0 else None,
            zorder=6,
        )
    failed_ids, max_traces = opt.failed_ids, opt.max_traces
    shown = [r for r in failed_ids if r in e.traces][:max_traces]
    for rid in shown:
        ax.plot(
            t[sel],
            e.traces[rid][sel],
            color="#d62728",
            lw=0.8,
            label=(f"failed run {rid}" if col == 0 else None),
        )
    for i, rid in enumerate(w for w in opt.worst_ids if w not in failed_ids and w in e.traces):
        if i >= max_traces:
            break
        ax.plot(
            t[sel],
            e.traces[rid][sel],
            color=WORST_COLORS[i % 3],
            lw=0.8,
            label=(f"worst run {rid}" if col == 0 and row == 0 else None),
            zorder=6,
        )


def _envelope_marks(ax, ts, t_hi, change, row, col) -> None:
    """Mark t_settle and, from the change of output step on, the interval-extreme shading on one panel."""
    if ts is not None and ts <= t_hi:
        ax.axvline(ts, color="#555", lw=1.0, ls="-.", zorder=6, label="t_settle" if col == 1 and row == 0 else None)
    if change is not None and change[0] < t_hi:  # extremes over longer intervals from here on
        ax.axvspan(
            change[0],
            t_hi,
            color="#fdd0a2",
            alpha=0.35,
            lw=0,
            zorder=0,
            label=(
                f"output step {change[1]:g} -> {change[2]:g} s: extremes over {change[2]:g} s intervals"
                if col == 1 and row == 0
                else None
            ),
        )
        ax.annotate(
            f"step {change[1]:g} -> {change[2]:g} s",
            (change[0], 0.02),
            xycoords=("data", "axes fraction"),
            xytext=(3, 0),
            textcoords="offset points",
            fontsize=6.5,
            color="#a63603",
        )


def _spin_log_axis(ax, e: Envelope, sel, col, limits) -> None:
    """Put a spin panel on a log axis spanning its positive values (and, right, the final-spin band)."""
    vals = [e.min[sel], e.max[sel], e.q[0.005][sel], e.q[0.995][sel]]
    if e.nominal is not None:
        vals.append(e.nominal[sel])
    if col == 1:
        vals += [np.asarray(v, float) for k_, v, _ in limits if k_ == "final_abs"]
    allv = np.concatenate([np.ravel(v) for v in vals])
    allv = allv[np.isfinite(allv) & (allv > 0)]
    if allv.size:
        ax.set_yscale("log")
        ax.set_ylim(allv.min() / 1.08, allv.max() * 1.08)


def _envelope_finish(fig, axes, envs, chans, title, omega_orb) -> None:
    """Legends, time axes, title and margins of one envelope figure."""
    axes[0, 0].legend(fontsize=6.5, ncol=2, loc="best")
    if any(h.get_label() and not h.get_label().startswith("_") for h in axes[0, 1].get_lines() + axes[0, 1].patches):
        axes[0, 1].legend(fontsize=6.5, loc="best")
    _tau_axis(axes[0, 1], omega_orb, "whole run;  ")
    axes[-1, 0].set_xlabel("t (s)", fontsize=8)
    axes[-1, 1].set_xlabel("t (s)", fontsize=8)
    n = int(np.nanmax(envs[chans[0]].count)) if envs[chans[0]].count.size else 0
    fig.suptitle(f"{title}: envelopes over {n} completed runs", fontsize=10)
    h = fig.get_figheight()
    fig.subplots_adjust(left=0.08, right=0.975, top=1.0 - 0.75 / h, bottom=0.45 / h, hspace=0.22, wspace=0.16)


def _envelope_caption(title, key, limits, change, opt) -> str:
    """The caption of one envelope figure."""
    spin = key == "omega"
    max_traces, t_min, zoom_s = opt.max_traces, opt.t_min, opt.zoom_s
    lim_txt = "; requirement limits red dashed where they apply, dotted where they do not" if limits else ""
    step_txt = (
        f" The output step changes from {change[1]:g} s to {change[2]:g} s at t = {change[0]:g} s "
        f"(shaded from there on): these channels are extremes over each output interval, so they step up there "
        f"by construction, not by physics."
        if change is not None
        else ""
    )
    return (
        f"{title}: median, 50/90/99 % bands and min/max over completed runs, the nominal program thin "
        f"black; at most {max_traces} worst runs (smallest margin over all criteria) and failed runs"
        + (", spin on a log axis in 1/s (no clipping), the final-spin band at t_end in red" if spin else "")
        + (", T_min green dashed" if key == "tension" and t_min is not None else "")
        + f"{lim_txt}; t_settle dash-dotted. Left: 0 .. {zoom_s:g} s; right: the whole run."
        + step_txt
    )
