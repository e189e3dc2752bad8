"""PNG figures of the report (matplotlib, Agg backend).  Each function writes files into
``out_dir`` and returns a list of (file name, caption)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mc.outputs import input_axis_label, input_label, label_of, unit_of  # noqa: E402

from .envelopes import Envelope  # noqa: E402
from .gsa import share_text  # noqa: E402

__all__ = [
    "plot_envelopes",
    "plot_histograms",
    "plot_scatter",
    "plot_tornado",
    "plot_sobol",
    "plot_drivers",
    "plot_inputs",
    "plot_effects",
    "plot_convergence",
    "grid_change",
    "informative",
    "ENVELOPE_GROUPS",
]

DPI = 130
"""Figures are drawn at about their display size (1 inch ~ 100 px) and saved at 1.3x for sharp text."""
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


def _save(fig, out_dir: Path, name: str) -> str:
    fig.savefig(out_dir / name, dpi=DPI)
    plt.close(fig)
    return name


def _tau_axis(ax, omega_orb: float, what: str = ""):
    w = float(omega_orb)
    sec = ax.secondary_xaxis("top", functions=(lambda t: t * w, lambda tau: tau / w))
    sec.set_xlabel(what + r"$\tau = \omega_{orb} t$  (rad)", fontsize=8)
    sec.tick_params(labelsize=7)


def grid_change(t) -> tuple[float, float, float] | None:
    """(t where the output step changes, step before, step after) when the time grid has two steps (the
    default output grid: 0.5 s to t_settle, 10 s after), else None.  Interval extremes are taken over the
    output interval, so they jump there by construction: the envelopes mark it."""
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
    """One figure per channel group: the deployment phase 0..``zoom_s`` (left) beside the whole run
    (right); bands over completed runs, the nominal program thin black, at most ``max_traces`` worst and
    failed runs, requirement limits (dotted where they do not apply), the controller's tension floor T_min
    on the tension panels, t_settle and, on the interval-extreme channels, the change of output step."""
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
                _save(fig, out_dir, f"envelope_{key}.png"),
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


def _ecdf(ax, x, color):
    xs = np.sort(x)
    ax.step(xs, np.arange(1, xs.size + 1) / xs.size, where="post", color=color, lw=1.0)


def _hist_items(summary, reqs, extra):
    items = []
    for c in reqs.criteria:
        if isinstance(c.value, bool) or c.columns == ("status",) or not c.graded:
            continue
        if any(col not in summary for col in c.columns):
            continue
        items.append((c.name, c))
    have = {col for _, c in items for col in c.columns}
    for col in extra:
        if col in summary and col not in have:
            items.append((col, None))
    return items


def extra_limits(reqs) -> dict:
    """Column -> [(value, label)] limits drawn on the histograms of outputs that are no criterion's column:
    a criterion's limit on the same quantity over the whole run (check.WHOLE_RUN_OF: it does not apply
    before t_settle) and the [parameters] ratings (check.PARAMETER_LIMITS)."""
    from .check import PARAMETER_LIMITS, WHOLE_RUN_OF

    out: dict = {}
    for c in getattr(reqs, "criteria", ()):
        for col in c.columns:
            if col in WHOLE_RUN_OF and c.graded:
                whole, _ = WHOLE_RUN_OF[col]
                out.setdefault(whole, []).append((float(c.value), f"{c.name} limit (after t_settle only)"))
    par = getattr(reqs, "parameters", {}) or {}
    for key, (_what, cols, _unit) in PARAMETER_LIMITS.items():
        if key in par:
            for col in cols:
                out.setdefault(col, []).append((float(par[key]), f"rating {key}"))
    return out


def axis_label(col: str) -> str:
    """The contract's label of a column with its unit in parentheses, e.g. ``slack events (count)``."""
    lab = label_of(col)
    return lab if lab.rstrip().endswith(")") else f"{lab} ({unit_of(col)})"


def _x_label(c, col):
    if c is None or c.reduce == "all" or len(c.columns) == 1:
        return axis_label(col)
    if c.reduce == "spread":
        return "side spread max/min - 1 (-)"
    return f"{c.reduce}({', '.join(c.columns)}) ({unit_of(c.columns[0])})"


def informative(values) -> bool:
    """False when a histogram of the values would be a single bar (fewer than two distinct finite values,
    or a spread below 1e-9 of their magnitude)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size < 2:
        return False
    span = float(np.ptp(v))
    return span > 1e-9 * max(float(np.max(np.abs(v))), 1e-300)


def plot_histograms(
    summary: pd.DataFrame,
    ok: np.ndarray,
    reqs,
    out_dir,
    *,
    extra=(),
    nominal=None,
    flat: list | None = None,
    ncol: int = 3,
    t_min: float | None = None,
) -> list[tuple[str, str]]:
    """Histograms + ECDF in two grids: one panel per graded requirement (``hist_criteria.png``, limits red
    dashed) and one per ``extra`` output (``hist_outputs.png``, limits that do not apply to it dotted, see
    :func:`extra_limits`); the nominal run's value black dotted.  An output whose histogram would be one bar
    gets no panel: its one-line statistic is appended to ``flat``."""
    out_dir = Path(out_dir)
    made = []
    colors = ["#1f77b4", "#2ca02c", "#9467bd"]
    groups = _hist_groups(summary, ok, reqs, extra, nominal, flat, t_min)
    nf = int((~np.asarray(ok, bool)).sum())
    for gname, panels in groups.items():
        if not panels:
            continue
        nrow = int(np.ceil(len(panels) / ncol))
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.8 * ncol, 2.75 * nrow + 0.4), squeeze=False)
        for ax, pn in zip(axes.ravel(), panels):
            _hist_panel(ax, pn, colors)
        for ax in axes.ravel()[len(panels) :]:
            ax.axis("off")
        what = "requirement values" if gname == "criteria" else "other outputs"
        fig.suptitle(
            f"{what}: histograms (bars) and ECDF (lines) over completed runs"
            + (f" ({nf} failed runs not shown)" if nf else ""),
            fontsize=9,
        )
        h = fig.get_figheight()  # fixed margins: tight_layout costs a third of these figures' time
        fig.subplots_adjust(left=0.055, right=0.955, bottom=0.5 / h, top=1 - 0.62 / h, hspace=0.62, wspace=0.5)
        made.append(
            (
                _save(fig, out_dir, f"hist_{gname}.png"),
                f"{what}: "
                + (
                    "limits red dashed"
                    if gname == "criteria"
                    else "limits that do not apply to these outputs red dotted (a criterion's limit after "
                    "t_settle drawn on the whole-run quantity; mechanism ratings)"
                )
                + "; the nominal run's value black dotted",
            )
        )
    return made


def _hist_groups(summary, ok, reqs, extra, nominal, flat, t_min) -> dict:
    """The histogram panels (values, labels, limits, nominal values) of the criteria and of the other outputs."""
    xlim_extra = extra_limits(reqs)
    if t_min is not None and np.isfinite(t_min):  # the controller's tension floor, where tensions are shown
        xlim_extra.setdefault("tension_min_after_deploy_N", []).append((float(t_min), "T_min (controller floor)"))
    groups = {"criteria": [], "outputs": []}
    for name, c in _hist_items(summary, reqs, extra):
        if c is not None:
            vals = c.values(summary)
            vals = vals[:, None] if vals.ndim == 1 else vals
            labels = (
                list(c.columns)
                if c.reduce == "all"
                else [f"{c.reduce}({', '.join(c.columns)})" if c.reduce != "spread" else "side spread"]
            )
            thr = [(x, "requirement") for x in c.thresholds()]
            title = f"{c.name}: {c.label}"
        else:
            vals = pd.to_numeric(summary[name], errors="coerce").to_numpy(float)[:, None]
            labels, title = [name], name
            thr = xlim_extra.get(name, [])
        vals = vals[ok]
        fin = [v[np.isfinite(v)] for v in vals.T]
        if not any(f.size for f in fin):
            continue
        allfin = np.concatenate(fin)
        if not informative(allfin):
            if flat is not None:
                u = unit_of(c.columns[0] if c is not None else name)
                flat.append(
                    f"{title}: {allfin[0]:.6g} {'' if u == '-' else u} in all {allfin.size} completed runs "
                    f"(no spread: no histogram)"
                )
            continue
        cols = list(c.columns) if c is not None else [name]
        nom = [
            float(nominal[col])
            for col in cols
            if nominal
            and isinstance(nominal.get(col), (int, float))
            and not isinstance(nominal.get(col), bool)
            and np.isfinite(nominal.get(col))
        ]
        if c is not None and c.reduce == "spread":
            nom = []
        if c is not None and c.reduce not in ("all",):
            nom = nom[:1]
        groups["criteria" if c is not None else "outputs"].append(
            dict(name=name, c=c, fin=fin, labels=labels, thr=thr, title=title, nom=nom, col=cols[0])
        )
    return groups


def _hist_panel(ax, pn: dict, colors: list) -> None:
    """Draw one histogram + ECDF panel with its limits and nominal values."""
    fin, thr, nom = pn["fin"], pn["thr"], pn["nom"]
    data = np.concatenate([f for f in fin if f.size])
    lo, hi = float(np.min(data)), float(np.max(data))
    integer = all(np.allclose(f, np.round(f)) for f in fin if f.size) and hi - lo < 60
    bins = np.arange(np.floor(lo) - 0.5, np.ceil(hi) + 1.5) if integer else np.linspace(lo, hi, 41)
    ax2 = ax.twinx()
    for k, (f, lab) in enumerate(zip(fin, pn["labels"])):
        if f.size:
            ax.hist(f, bins=bins, alpha=0.5 if len(fin) > 1 else 0.8, color=colors[k % 3], label=lab)
            _ecdf(ax2, f, colors[k % 3])
    for i, (x, lab) in enumerate(thr):
        ls = "--" if lab == "requirement" else ":"
        color = "#31a354" if lab.startswith("T_min") else "#d62728"
        ax.axvline(x, color=color, lw=1.4, ls=ls, label=lab if lab not in [t[1] for t in thr[:i]] else None)
    for i, x in enumerate(nom):
        ax.axvline(x, color="k", lw=1.0, ls=":", label="nominal run" if i == 0 else None)
    span = [lo, hi] + [x for x, _ in thr] + nom
    pad = 0.04 * (max(span) - min(span) or 1.0)
    ax.set_xlim(min(span) - pad, max(span) + pad)
    ax.set_xlabel(_x_label(pn["c"], pn["col"]), fontsize=7.5)
    ax2.set_ylim(0, 1.02)
    ax2.set_ylabel("ECDF (-)", fontsize=7)
    ax.set_ylabel("runs (count)", fontsize=7)
    ax.set_title(pn["title"] if len(pn["title"]) < 58 else pn["title"][:55] + "...", fontsize=7.5)
    ax.legend(fontsize=6, loc="best", framealpha=0.7)
    ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
    ax.tick_params(labelsize=6.5)
    ax2.tick_params(labelsize=6.5)


def plot_scatter(
    summary: pd.DataFrame,
    ok: np.ndarray,
    inputs: list[str],
    out_dir,
    *,
    output="omega_final",
    bands=(),
    passed=None,
    max_points: int = 20000,
    seed: int = 0,
    units=None,
) -> list[tuple[str, str]]:
    """Scatter of the given inputs against ``output``; ``bands`` = horizontal requirement lines."""
    out_dir = Path(out_dir)
    if output not in summary or not inputs:
        return []
    inputs = [i for i in inputs if i in summary][:6]
    ncol = min(3, len(inputs))
    nrow = int(np.ceil(len(inputs) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.4 * ncol, 2.9 * nrow), squeeze=False)
    y = pd.to_numeric(summary[output], errors="coerce").to_numpy(float)
    idx = np.arange(len(summary))
    if idx.size > max_points:
        idx = np.sort(np.random.default_rng(seed).choice(idx, max_points, replace=False))
    good = ok[idx] & np.isfinite(y[idx])
    pas = np.ones(len(summary), bool) if passed is None else np.asarray(passed, bool)
    for ax, name in zip(axes.ravel(), inputs):
        x = pd.to_numeric(summary[name], errors="coerce").to_numpy(float)
        gi = idx[good]
        ax.scatter(x[gi][pas[gi]], y[gi][pas[gi]], s=4, alpha=0.4, color="#1f77b4", lw=0, label="pass")
        fi = gi[~pas[gi]]
        if fi.size:
            ax.scatter(x[fi], y[fi], s=10, color="#ff7f0e", marker="o", lw=0, label="fails a requirement")
        bad = idx[~good]
        if bad.size:
            for xb in x[bad][:200]:
                ax.axvline(xb, color="#d62728", lw=0.6, alpha=0.6)
            ax.plot([], [], color="#d62728", lw=0.6, label="failed run (no output)")
        for b in bands:
            ax.axhline(b, color="#d62728", ls="--", lw=1)
        ax.set_xlabel(input_axis_label(name, (units or {}).get(name) or unit_of(name)), fontsize=8)
        ax.set_ylabel(axis_label(output), fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(inputs) :]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=6, loc="best")
    fig.suptitle(f"most influential inputs (|Spearman|) against {label_of(output)}", fontsize=9)
    fig.tight_layout()
    return [
        (
            _save(fig, out_dir, f"scatter_{output}.png"),
            f"{output} against its most influential inputs; requirement bounds dashed red",
        )
    ]


def plot_tornado(
    table: pd.DataFrame, output: str, out_dir, *, top: int = 12, confidence=0.95, show_prcc: bool = True
) -> list[tuple[str, str]]:
    out_dir = Path(out_dir)
    t = table.head(top).iloc[::-1]
    if t.empty:
        return []
    yy = np.arange(len(t))
    fig, ax = plt.subplots(figsize=(6.4, 0.32 * len(t) + 1.3))
    h = 0.38

    def err(c):  # a percentile-bootstrap interval need not contain the estimate: clip at 0
        lo = np.clip(np.nan_to_num(t[c] - t[c + "_lo"]), 0, None)
        hi = np.clip(np.nan_to_num(t[c + "_hi"] - t[c]), 0, None)
        return [lo, hi]

    ax.barh(
        yy + h / 2, t["spearman"], h, color="#1f77b4", label="Spearman", xerr=err("spearman"), error_kw=dict(lw=0.8)
    )
    if show_prcc:
        ax.barh(yy - h / 2, t["prcc"], h, color="#ff7f0e", label="PRCC", xerr=err("prcc"), error_kw=dict(lw=0.8))
    ax.set_yticks(yy)
    ax.set_yticklabels([input_label(i) for i in t["input"]], fontsize=7)
    ax.axvline(0, color="k", lw=0.6)
    ax.set_xlim(-1.05, 1.05)
    ax.set_xlabel("rank correlation with the output (-)", fontsize=8)
    ax.set_title(f"{label_of(output)}: rank correlations with {confidence:.0%} bootstrap CI", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    ax.tick_params(labelsize=7)
    fig.tight_layout()
    return [(_save(fig, out_dir, f"tornado_{output}.png"), f"tornado chart of {output}")]


def plot_sobol(table: pd.DataFrame, output: str, out_dir, *, top: int = 12, status: str = "") -> list[tuple[str, str]]:
    """Sobol S1 / ST bars with their intervals on a bounded axis: [-0.1, 1.1] around the [0, 1] of a
    variance share; a bar or whisker beyond it is clipped and marked with its value, in red."""
    out_dir = Path(out_dir)
    t = table.head(top)
    if t.empty:
        return []
    xx = np.arange(len(t))
    lo_ax, hi_ax = -0.1, 1.1
    fig, ax = plt.subplots(figsize=(max(4.0, 0.55 * len(t) + 1.5), 3.2))
    for k, dx, lab, col in (("S1", -0.2, "first order S1", "#1f77b4"), ("ST", 0.2, "total ST", "#ff7f0e")):
        v = t[k].to_numpy(float)
        c = np.abs(np.nan_to_num(t[f"{k}_conf"].to_numpy(float)))
        vc = np.clip(np.nan_to_num(v), lo_ax, hi_ax)
        lo = np.clip(v - c, lo_ax, hi_ax)
        hi = np.clip(v + c, lo_ax, hi_ax)
        ax.bar(xx + dx, vc, 0.4, label=lab, color=col)
        ax.errorbar(xx + dx, vc, yerr=[vc - lo, hi - vc], fmt="none", ecolor="k", lw=0.8, capsize=2)
        for x, val, cc in zip(xx + dx, v, c):
            if np.isfinite(val) and (val < lo_ax or val > hi_ax or val - cc < lo_ax or val + cc > hi_ax):
                ax.annotate(
                    f"{val:.2g}\n\u00b1{cc:.2g}",
                    (x, hi_ax if val > 0 else lo_ax),
                    xytext=(0, -14 if val > 0 else 4),
                    textcoords="offset points",
                    ha="center",
                    fontsize=5.5,
                    color="#b71c1c",
                )
    ax.axhspan(1.0, hi_ax, color="#fdecea", zorder=0)
    ax.axhspan(lo_ax, 0.0, color="#fdecea", zorder=0)
    ax.set_ylim(lo_ax, hi_ax)
    ax.set_xticks(xx)
    ax.set_xticklabels([input_label(i) for i in t["input"]], rotation=45, ha="right", fontsize=7)
    ax.set_ylabel("share of the output variance (-)", fontsize=8)
    flagged = status == "flagged"
    ax.set_title(
        f"Sobol indices of {label_of(output)} (SALib)" + (": FLAGGED, not variance shares" if flagged else ""),
        fontsize=9,
        color="#b71c1c" if flagged else "k",
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    return [(_save(fig, out_dir, f"sobol_{output}.png"), f"Sobol indices of {output}")]


def plot_drivers(d, out_dir) -> list[tuple[str, str]]:
    """The drivers section's figures: |Spearman| of each key output with inputs and diagnostics (bars,
    diagnostics hatched) and the key outputs by regime (stick-slip or not, box plots with shares)."""
    out_dir = Path(out_dir)
    made = []
    outs = [o for o in d.tables if not d.tables[o].empty]
    if outs:
        fig, axes = plt.subplots(1, len(outs), figsize=(3.6 * len(outs) + 0.8, 3.6), squeeze=False)
        for ax, o in zip(axes[0], outs):
            t = d.tables[o].head(8).iloc[::-1]
            yy = np.arange(len(t))
            colors = ["#d62728" if k == "diagnostic" else "#1f77b4" for k in t["kind"]]
            ax.barh(yy, t["spearman"], color=colors)
            ax.set_yticks(yy)
            ax.set_yticklabels([input_label(i) for i in t["driver"]], fontsize=6.5)
            ax.axvline(0, color="k", lw=0.6)
            ax.set_xlim(-1.05, 1.05)
            ax.set_xlabel("Spearman rho (-)", fontsize=7)
            ax.set_title(label_of(o), fontsize=8)
            ax.tick_params(labelsize=7)
        from matplotlib.patches import Patch

        fig.legend(
            handles=[Patch(color="#d62728", label="internal diagnostic"), Patch(color="#1f77b4", label="input")],
            fontsize=7,
            loc="upper right",
            ncol=2,
        )
        fig.suptitle("Spearman rank correlation of key outputs with inputs and internal diagnostics", fontsize=9)
        fig.subplots_adjust(left=0.12, right=0.99, top=0.84, bottom=0.1, wspace=1.0)  # room for the input labels
        made.append(
            (
                _save(fig, out_dir, "drivers_spearman.png"),
                "strongest rank correlations (top 8 by |rho|) of each key output; red: internal diagnostics "
                "(stick-slip, peak tension), blue: dispersed inputs",
            )
        )
    if d.regime is not None and d.regime_table:
        outs = list(d.regime_table)
        fig, axes = plt.subplots(1, len(outs), figsize=(2.6 * len(outs) + 0.6, 3.2), squeeze=False)
        for ax, o in zip(axes[0], outs):
            groups = [d.values[o][d.regime], d.values[o][~d.regime]]
            ax.boxplot([g[np.isfinite(g)] for g in groups], widths=0.55)
            ax.set_xticks([1, 2])
            ax.set_xticklabels(
                [
                    f"stick-slip\n{share_text(int(d.regime.sum()), d.regime.size)}",
                    f"no stick-slip\n{share_text(int((~d.regime).sum()), d.regime.size)}",
                ],
                fontsize=7,
            )
            ax.set_title(label_of(o), fontsize=8)
            ax.set_ylabel(axis_label(o), fontsize=7)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle("key outputs by regime (share of completed runs under each box)", fontsize=9)
        fig.subplots_adjust(left=0.07, right=0.99, top=0.82, bottom=0.18, wspace=0.5)
        made.append((_save(fig, out_dir, "drivers_regime.png"), "key outputs conditioned on the regime"))
    return made


def plot_inputs(
    summary: pd.DataFrame, inputs: list[str], units: dict, out_dir, *, ncol: int = 6, max_panels: int = 48
) -> list[tuple[str, str]]:
    """Histograms of the sampled inputs (every run, failed ones included: the design is what was asked)."""
    out_dir = Path(out_dir)
    cols = [c for c in inputs if c in summary][:max_panels]
    if not cols:
        return []
    nrow = int(np.ceil(len(cols) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(1.95 * ncol, 1.55 * nrow + 0.4), squeeze=False)
    for ax, c in zip(axes.ravel(), cols):
        x = pd.to_numeric(summary[c], errors="coerce").to_numpy(float)
        x = x[np.isfinite(x)]
        if x.size and informative(x):
            ax.hist(x, bins=30, color="#6a51a3", alpha=0.85)
        elif x.size:
            ax.text(0.5, 0.5, f"constant\n{x[0]:.4g}", ha="center", va="center", fontsize=7, transform=ax.transAxes)
        ax.set_xlabel(input_axis_label(c, units.get(c) or unit_of(c)), fontsize=6)
        ax.set_ylabel("runs (count)", fontsize=5.5)
        ax.tick_params(labelsize=5.5)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
        ax.xaxis.get_offset_text().set_fontsize(5.5)
    for ax in axes.ravel()[len(cols) :]:
        ax.axis("off")
    fig.suptitle(f"sampled inputs ({len(summary)} runs)", fontsize=9)
    h = fig.get_figheight()
    fig.subplots_adjust(left=0.045, right=0.99, bottom=0.42 / h, top=1 - 0.45 / h, hspace=0.75, wspace=0.42)
    more = f"; the first {max_panels} of {len(inputs)} columns" if len(inputs) > max_panels else ""
    return [(_save(fig, out_dir, "inputs.png"), f"histograms of the sampled inputs, all runs{more}")]


def plot_effects(effects: dict, out_dir, *, top: int = 8) -> list[tuple[str, str]]:
    """Effect per 1 sigma of each input (least squares on standardised inputs) with its interval, one panel
    per output, in the output's unit."""
    out_dir = Path(out_dir)
    outs = [o for o, e in effects.items() if e is not None and not e.table.empty]
    if not outs:
        return []
    ncol = min(3, len(outs))
    nrow = int(np.ceil(len(outs) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.3 * ncol, 0.26 * top * nrow + 1.1 * nrow + 0.3), squeeze=False)
    for ax, o in zip(axes.ravel(), outs):
        e = effects[o]
        t = e.table.head(top).iloc[::-1]
        yy = np.arange(len(t))
        err = [np.clip(t["effect"] - t["lo"], 0, None), np.clip(t["hi"] - t["effect"], 0, None)]
        ax.barh(yy, t["effect"], color=np.where(t["effect"] > 0, "#3182bd", "#e6550d"), xerr=err, error_kw=dict(lw=0.8))
        ax.set_yticks(yy)
        ax.set_yticklabels([input_label(i) for i in t["input"]], fontsize=6.5)
        ax.axvline(0, color="k", lw=0.6)
        ax.set_xlabel(f"change per +1 sigma of the input ({e.unit})", fontsize=7)
        ax.set_title(f"{label_of(o)}: R^2 = {e.r2:.2f} (linear in the inputs)", fontsize=7.5)
        ax.tick_params(labelsize=6.5)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
        ax.xaxis.get_offset_text().set_fontsize(6)
    for ax in axes.ravel()[len(outs) :]:
        ax.axis("off")
    fig.tight_layout()
    return [
        (
            _save(fig, out_dir, "effects.png"),
            "effect sizes: change of each output per +1 sigma of each input with its confidence interval (least "
            "squares, all inputs at once); R^2 says how much of the output's variance a linear model explains",
        )
    ]


def plot_convergence(conv, out_dir) -> list[tuple[str, str]]:
    """Failure-rate bounds against N (left) and each criterion's percentile margins against N (right)."""
    out_dir = Path(out_dir)
    if conv is None or len(conv.n) < 2:
        return []
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.4))
    a1.plot(conv.n, 100 * conv.upper, color="#d62728", lw=1.4, label=f"upper {conv.confidence:.0%} bound")
    a1.plot(conv.n, 100 * conv.rate, color="k", lw=1.0, label="k / N")
    a1.plot(conv.n, 100 * conv.lower, color="#3182bd", lw=1.0, label=f"lower {conv.confidence:.0%} bound")
    a1.axhline(100 * conv.allowed, color="#555", ls="--", lw=1.0, label=f"allowed {100 * conv.allowed:g} %")
    a1.set_xscale("log")
    a1.set_yscale("symlog", linthresh=0.1)
    a1.set_ylim(bottom=0.0)
    a1.set_xlabel("runs N (first N by run_id)", fontsize=8)
    a1.set_ylabel("overall failure rate (%)", fontsize=8)
    a1.legend(fontsize=7)
    a1.grid(alpha=0.3)
    for name, m in conv.margins.items():
        a2.plot(conv.n, 100 * m, lw=1.0, label=name)
    a2.axhline(0, color="#d62728", ls="--", lw=1.0)
    a2.set_xscale("log")
    a2.set_xlabel("runs N (first N by run_id)", fontsize=8)
    a2.set_ylabel(f"{conv.pct_lo:g} % percentile of the margin (% of band)", fontsize=8)
    if conv.margins:
        a2.legend(fontsize=6.5, ncol=2)
    a2.grid(alpha=0.3)
    for a in (a1, a2):
        a.tick_params(labelsize=7)
    fig.tight_layout()
    return [
        (
            _save(fig, out_dir, "convergence.png"),
            "convergence: the overall failure rate and its Clopper-Pearson bounds (left) and, per graded criterion, "
            "the margin of its limit-side extreme percentile (right) over the first N runs",
        )
    ]
