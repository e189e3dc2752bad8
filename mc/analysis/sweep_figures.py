"""The sweep report's figures (matplotlib, Agg): failure rate, stick-slip fraction and output percentiles
along each design parameter, the paired differences between neighbours, and the map of the verdicts
over the design.  They draw a :class:`~mc.analysis.sweep_analysis.SweepAnalysis`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from mc.outputs import STICKSLIP_RULE

from . import figure_io
from .sweep_analysis import PAIRED_OUTPUTS, SweepAnalysis


SWEEP_DPI = 90
"""Resolution of the sweep report's figures, dots per inch."""


def _x_positions(pts: pd.DataFrame, p: str):
    """x values for plotting against p: the values when all finite, else category positions."""
    vals = pts[p].to_numpy(dtype=float)
    if np.all(np.isfinite(vals)):
        return vals, None
    order = sorted(set(vals.tolist()), key=lambda v: v)
    pos = np.array([order.index(v) for v in vals], dtype=float)
    labels = [("-inf" if v == -math.inf else "inf" if v == math.inf else f"{v:g}") for v in order]
    return pos, labels


def _groups(points: pd.DataFrame, params: list[str], p: str):
    others = [q for q in params if q != p]
    if not others:
        yield "", points
        return
    for key, g in points.groupby([f"{q}__text" for q in others], sort=False):
        key = key if isinstance(key, tuple) else (key,)
        yield ", ".join(f"{q}={v}" for q, v in zip(others, key)), g


def _plots(an: SweepAnalysis, out: Path) -> list[tuple[str, str]]:
    """Write the sweep report's figures into ``out``; return (file name, caption) per figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    pts = an.points[an.points["n"] > 0]
    if pts.empty:
        return figs
    line_style = "-o" if an.manifest["design"]["kind"] == "grid" else "o"
    varied = [p for p in an.params if pts[f"{p}__text"].nunique() > 1]
    if len(varied) >= 2:
        figs.append(_design_map(an, pts, varied, out, plt))
    for p in an.params:
        figs.append(_failure_figure(an, pts, p, line_style, out, plt))
        figs.append(_stickslip_figure(an, pts, p, line_style, out, plt))
        figs.append(_percentiles_figure(an, pts, p, line_style, out, plt))
        pr = an.paired[an.paired["param"] == p] if not an.paired.empty else an.paired
        if not pr.empty:
            figs.append(_paired_figure(an, pr, p, out, plt))
    return figs


def _xaxis(an: SweepAnalysis, ax, p: str, labels) -> None:
    """Label the x axis with design parameter p and its unit; category tick labels where given."""
    ax.set_xlabel(f"{p} ({an.units.get(p, '-')})")
    if labels is not None:
        ax.set_xticks(range(len(labels)), labels)


def _failure_figure(an: SweepAnalysis, pts: pd.DataFrame, p: str, line_style: str, out: Path, plt) -> tuple[str, str]:
    """The failure rates per criterion and overall against p, with their two-sided bounds."""
    cl = f"{an.confidence:.0%}"
    fig, ax = plt.subplots(figsize=(9.5, 4.5))
    for gname, g in _groups(pts, an.params, p):
        g = g.sort_values(p)
        x, labels = _x_positions(g, p)
        names = ["overall"] + [c for c in an.criteria if (g.get(f"k_{c}", pd.Series([0])) > 0).any()]
        span = (np.nanmax(x) - np.nanmin(x)) if len(x) > 1 else 1.0
        for j, c in enumerate(names):
            if f"rate_{c}" not in g:
                continue
            y = g[f"rate_{c}"].to_numpy()
            err = np.vstack([y - g[f"lo_{c}"].to_numpy(), g[f"hi_{c}"].to_numpy() - y])
            dx = 0.006 * span * (j - (len(names) - 1) / 2)  # side by side: equal curves stay visible
            ax.errorbar(
                x + dx,
                y,
                yerr=err,
                fmt=line_style,
                capsize=3,
                lw=2.2 if c == "overall" else 1,
                label=f"{c}{' ' + gname if gname else ''}",
            )
        _xaxis(an, ax, p, labels)
    ax.axhline(an.max_failure_rate, color="k", ls="--", lw=1, label=f"allowed {an.max_failure_rate:g}")
    ax.set_ylabel("failure rate (-)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"failure rate vs {p}: k/n with two-sided {cl} Clopper-Pearson bounds", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return (
        figure_io.save_figure(fig, out, f"failure_{p}.png", dpi=SWEEP_DPI, tight=True),
        f"Failure rate per criterion and overall against {p}; the dashed line is the allowed "
        f"rate; a point passes when its one-sided {cl} upper bound is below it.",
    )


def _stickslip_figure(an: SweepAnalysis, pts: pd.DataFrame, p: str, line_style: str, out: Path, plt) -> tuple[str, str]:
    """The fraction of runs in reel stick-slip against p, with its bounds."""
    cl = f"{an.confidence:.0%}"
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    for gname, g in _groups(pts, an.params, p):
        g = g.sort_values(p)
        x, labels = _x_positions(g, p)
        y = g["rate_stickslip"].to_numpy()
        ax.errorbar(
            x,
            y,
            yerr=np.vstack([y - g["lo_stickslip"], g["hi_stickslip"] - y]),
            fmt=line_style,
            capsize=3,
            label=gname or None,
        )
        _xaxis(an, ax, p, labels)
    ax.set_ylabel("fraction of runs in stick-slip (-)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"reel stick-slip vs {p} ({cl} bounds)")
    return (
        figure_io.save_figure(fig, out, f"stickslip_{p}.png", dpi=SWEEP_DPI, tight=True),
        f"Fraction of runs in reel stick-slip ({STICKSLIP_RULE}) against {p}.",
    )


def _percentiles_figure(
    an: SweepAnalysis, pts: pd.DataFrame, p: str, line_style: str, out: Path, plt
) -> tuple[str, str]:
    """Percentiles of final spin, peak tension and max alpha over the completed runs against p."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    spec = [
        ("omega_final", "final spin, absolute (1/s)"),
        ("spin_rel_pct", "final spin vs own nominal (%)"),
        ("tension_max_N", "peak tension (N)"),
        ("alpha_max_deg", "max alpha after deployment (deg)"),
    ]
    for ax, (col, ylab) in zip(axes.ravel(), spec):
        for gname, g in _groups(pts, an.params, p):
            g = g.sort_values(p)
            x, labels = _x_positions(g, p)
            ax.fill_between(x, g[f"{col}_p5"], g[f"{col}_p95"], alpha=0.25, step=None, label=f"5-95 % {gname}".strip())
            ax.plot(x, g[f"{col}_p50"], line_style, label=f"median {gname}".strip())
            if col == "omega_final":
                ax.plot(x, g["nominal_omega_final"], "k^", ms=5, label="nominal program")
            _xaxis(an, ax, p, labels)
        ax.set_ylabel(ylab)
        ax.legend(fontsize=7)
    fig.suptitle(f"percentiles over the dispersed runs vs {p}")
    return (
        figure_io.save_figure(fig, out, f"percentiles_{p}.png", dpi=SWEEP_DPI, tight=True),
        f"5th, 50th and 95th percentiles of the completed runs against {p}: final spin "
        f"(absolute, triangles: each point's nominal program), final spin relative to the "
        f"point's own nominal program, peak tension, max alpha after deployment (no value at a point whose "
        f"program never settles: t_settle undefined).",
    )


def _paired_figure(an: SweepAnalysis, pr: pd.DataFrame, p: str, out: Path, plt) -> tuple[str, str]:
    """The paired differences between neighbouring values of p, against what independent draws would give."""
    cl = f"{an.confidence:.0%}"
    outs = ["fail_overall", "stickslip", "spin_rel_pct", "tension_max_N"]
    fig, axes = plt.subplots(1, len(outs), figsize=(13, 4))
    for ax, o in zip(axes, outs):
        q = pr[pr["output"] == o]
        if q.empty:
            ax.set_visible(False)
            continue
        xs = np.arange(len(q))
        y = q["mean_diff"].to_numpy()
        ax.errorbar(
            xs - 0.1,
            y,
            yerr=np.vstack([y - q["ci_low"], q["ci_high"] - y]),
            fmt="o",
            capsize=3,
            label="paired (CRN)",
        )
        ax.errorbar(
            xs + 0.1,
            y,
            yerr=q["half_width_independent"].to_numpy(),
            fmt="none",
            capsize=3,
            ecolor="tab:red",
            alpha=0.7,
            label="if independent",
        )
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(
            xs,
            [f"{a.split('=')[-1]}\u2192{b.split('=')[-1]}" for a, b in zip(q["label_a"], q["label_b"])],
            rotation=45,
            fontsize=7,
        )
        unit = PAIRED_OUTPUTS[o][1]
        ax.set_ylabel(f"difference b - a ({unit})")
        ax.set_xlabel(f"neighbouring {p} values ({an.units.get(p, '-')})")
        ax.set_title(PAIRED_OUTPUTS[o][0], fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(f"paired differences between neighbouring {p} values, {cl} t intervals")
    return (
        figure_io.save_figure(fig, out, f"paired_{p}.png", dpi=SWEEP_DPI, tight=True),
        f"Mean paired difference (next point minus this one) over the same run ids, with "
        f"its {cl} t interval (blue) and the interval the same n would give with "
        f"independent draws (red).",
    )


VERDICT_COLOURS = {"PASS": "tab:green", "FAIL": "tab:red", "INCONCLUSIVE": "tab:orange", "-": "tab:gray"}


def _design_map(an: SweepAnalysis, pts: pd.DataFrame, varied: list, out: Path, plt) -> tuple[str, str]:
    """The design map: every point in the plane of the first two varied design parameters (one panel row per
    value of a third), coloured by its verdict and annotated with k/n and the overall failure rate's two-sided
    bounds; beside it the stick-slip fraction of the same points."""
    px, py = varied[0], varied[1]
    rest = varied[2:]
    groups = list(pts.groupby([f"{q}__text" for q in rest], sort=False)) if rest else [("", pts)]
    fig, axes = plt.subplots(len(groups), 2, figsize=(13, 4.8 * len(groups)), squeeze=False)
    cl = f"{an.confidence:.0%}"
    for (key, g), (ax, ax2) in zip(groups, axes):
        key = key if isinstance(key, tuple) else (key,)
        sub = ", ".join(f"{q}={v}" for q, v in zip(rest, key))
        x = g[px].to_numpy(float)
        y = g[py].to_numpy(float)
        for v, c in VERDICT_COLOURS.items():
            m = (g["verdict"] == v).to_numpy() if "verdict" in g else np.zeros(len(g), bool)
            if m.any():
                ax.scatter(x[m], y[m], s=150, c=c, edgecolors="k", label=v, zorder=3)
        for _, r in g.iterrows():
            kk, nn = (
                (r.get("k_sequential"), r.get("n_sequential"))
                if r.get("verdict_rule") == "sequential"
                else (r.get("k_overall"), r.get("n"))
            )
            if nn is None or not np.isfinite(float(nn)):
                continue
            ax.annotate(
                f"{int(kk)}/{int(nn)}\n[{r['lo_overall']:.3f}, {r['hi_overall']:.3f}]",
                (r[px], r[py]),
                textcoords="offset points",
                xytext=(0, 11),
                ha="center",
                fontsize=7,
            )
        ax.set_xlabel(f"{px} ({an.units.get(px, '-')})")
        ax.set_ylabel(f"{py} ({an.units.get(py, '-')})")
        ax.set_title(f"verdict per design point{' (' + sub + ')' if sub else ''}", fontsize=10)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.margins(0.12)
        sc = ax2.scatter(
            x, y, s=150, c=g["rate_stickslip"].to_numpy(float), cmap="viridis", vmin=0, vmax=1, edgecolors="k", zorder=3
        )
        fig.colorbar(sc, ax=ax2, label="fraction of runs in stick-slip (-)")
        ax2.set_xlabel(f"{px} ({an.units.get(px, '-')})")
        ax2.set_ylabel(f"{py} ({an.units.get(py, '-')})")
        ax2.set_title(f"reel stick-slip{' (' + sub + ')' if sub else ''}", fontsize=10)
        ax2.margins(0.12)
    name = figure_io.save_figure(fig, out, "design_map.png", dpi=SWEEP_DPI, tight=True)
    return name, (
        f"Design map over {px} and {py}{' per ' + ', '.join(rest) if rest else ''}: the verdict of "
        f"each point (sequential points: the anytime-valid verdict at the run where it stopped), the "
        f"failing runs k of the n looked at, and the overall failure rate's two-sided {cl} "
        f"Clopper-Pearson interval over all the point's runs; right, the fraction of runs in reel "
        f"stick-slip ({STICKSLIP_RULE})."
    )
