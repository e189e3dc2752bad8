"""PNG figures of the report (matplotlib, Agg backend).  Each function writes files into
``out_dir`` and returns a list of (file name, caption)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mc.outputs import input_axis_label, input_label, label_of, unit_of  # noqa: E402

from . import figure_io  # noqa: E402
from .histogram_plots import axis_label, extra_limits, informative, plot_histograms  # noqa: E402
from .envelope_plots import (  # noqa: E402
    DEPLOY_ZOOM_S,
    ENVELOPE_GROUPS,
    MAX_WORST_TRACES,
    grid_change,
    plot_envelopes,
)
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
    "extra_limits",
    "axis_label",
    "ENVELOPE_GROUPS",
    "DEPLOY_ZOOM_S",
    "MAX_WORST_TRACES",
]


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
    """Scatter of the given inputs against ``output`` (completed runs), requirement bands as lines.

    Parameters
    ----------
    summary : pandas.DataFrame
        The campaign's summary.
    ok : ndarray of bool
        The completed runs.
    inputs : list of str
        The input columns, one panel each.
    out_dir : str or Path
        Where the PNGs are written.
    output : str
        The output on the y axis.
    bands : sequence of float
        Horizontal requirement lines (in the output's unit).
    passed : array of bool, optional
        Per run, it passes every criterion (coloured apart).
    max_points : int
        Points drawn at most (a seeded subsample above).
    seed : int
        Seed of the subsample.
    units : dict, optional
        Input column -> unit.

    Returns
    -------
    list of tuple of (str, str)
        (file name, caption) per figure written.
    """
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
            figure_io.save_figure(fig, out_dir, f"scatter_{output}.png"),
            f"{output} against its most influential inputs; requirement bounds dashed red",
        )
    ]


def plot_tornado(
    table: pd.DataFrame, output: str, out_dir, *, top: int = 12, confidence=0.95, show_prcc: bool = True
) -> list[tuple[str, str]]:
    """Tornado of one output's Spearman (and PRCC) coefficients with their bootstrap intervals.

    Parameters
    ----------
    table : pandas.DataFrame
        The output's sensitivity table (input, spearman, prcc and their _lo / _hi).
    output : str
        The output.
    out_dir : str or Path
        Where the PNGs are written.
    top : int
        Inputs drawn.
    confidence : float
        Level of the intervals (for the legend).
    show_prcc : bool
        Draw PRCC beside Spearman (only with enough runs per input).

    Returns
    -------
    list of tuple of (str, str)
        (file name, caption) per figure written.
    """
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
    return [(figure_io.save_figure(fig, out_dir, f"tornado_{output}.png"), f"tornado chart of {output}")]


def plot_sobol(table: pd.DataFrame, output: str, out_dir, *, top: int = 12, status: str = "") -> list[tuple[str, str]]:
    """Sobol S1 / ST bars with their intervals on a bounded axis.

    The axis is [-0.1, 1.1] around the [0, 1] of a variance share; a bar or whisker beyond it is clipped and
    marked with its value, in red.

    Parameters
    ----------
    table : pandas.DataFrame
        The output's Sobol table (input, S1, S1_conf, ST, ST_conf).
    output : str
        The output.
    out_dir : str or Path
        Where the PNGs are written.
    top : int
        Inputs drawn.
    status : str
        The indices' trust status (trusted, screening, flagged), in the title.

    Returns
    -------
    list of tuple of (str, str)
        (file name, caption) per figure written.
    """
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
    return [(figure_io.save_figure(fig, out_dir, f"sobol_{output}.png"), f"Sobol indices of {output}")]


def plot_drivers(d, out_dir) -> list[tuple[str, str]]:
    """The drivers section's figures.

    |Spearman| of each key output with the inputs and the diagnostics (bars, diagnostics hatched) and the
    key outputs by regime (stick-slip or not, box plots with shares).

    Parameters
    ----------
    d : Drivers
        What :func:`mc.analysis.drivers.drivers` returned.
    out_dir : str or Path
        Where the PNGs are written.

    Returns
    -------
    list of tuple of (str, str)
        (file name, caption) per figure written.
    """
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
                figure_io.save_figure(fig, out_dir, "drivers_spearman.png"),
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
        made.append(
            (figure_io.save_figure(fig, out_dir, "drivers_regime.png"), "key outputs conditioned on the regime")
        )
    return made


def plot_inputs(
    summary: pd.DataFrame, inputs: list[str], units: dict, out_dir, *, ncol: int = 6, max_panels: int = 48
) -> list[tuple[str, str]]:
    """Histograms of the sampled inputs (every run, failed ones included: the design is what was asked).

    Parameters
    ----------
    summary : pandas.DataFrame
        The campaign's summary.
    inputs : list of str
        The input columns.
    units : dict
        Input column -> unit.
    out_dir : str or Path
        Where the PNGs are written.
    ncol : int
        Panels per row.
    max_panels : int
        Inputs drawn at most.

    Returns
    -------
    list of tuple of (str, str)
        (file name, caption) per figure written.
    """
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
    return [(figure_io.save_figure(fig, out_dir, "inputs.png"), f"histograms of the sampled inputs, all runs{more}")]


def plot_effects(effects: dict, out_dir, *, top: int = 8) -> list[tuple[str, str]]:
    """Effect per +1 sigma of each input with its interval, one panel per output, in the output's unit.

    Parameters
    ----------
    effects : dict
        Output -> :class:`mc.analysis.effects.Effects` (or None).
    out_dir : str or Path
        Where the PNGs are written.
    top : int
        Inputs per panel.

    Returns
    -------
    list of tuple of (str, str)
        (file name, caption) per figure written.
    """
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
            figure_io.save_figure(fig, out_dir, "effects.png"),
            "effect sizes: change of each output per +1 sigma of each input with its confidence interval (least "
            "squares, all inputs at once); R^2 says how much of the output's variance a linear model explains",
        )
    ]


def plot_convergence(conv, out_dir) -> list[tuple[str, str]]:
    """Failure-rate bounds against N (left) and each criterion's percentile margins against N (right).

    Parameters
    ----------
    conv : Convergence or None
        :class:`mc.analysis.stats.Convergence` of the campaign (None: nothing drawn).
    out_dir : str or Path
        Where the PNGs are written.

    Returns
    -------
    list of tuple of (str, str)
        (file name, caption) per figure written.
    """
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
            figure_io.save_figure(fig, out_dir, "convergence.png"),
            "convergence: the overall failure rate and its Clopper-Pearson bounds (left) and, per graded criterion, "
            "the margin of its limit-side extreme percentile (right) over the first N runs",
        )
    ]
