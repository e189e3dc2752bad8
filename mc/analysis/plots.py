"""PNG figures of the report (matplotlib, Agg backend).  Each function writes files into
``out_dir`` and returns a list of (file name, caption)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .envelopes import Envelope  # noqa: E402

__all__ = ["plot_envelopes", "plot_histograms", "plot_scatter", "plot_tornado", "plot_sobol",
           "ENVELOPE_GROUPS"]

DPI = 90
# figure name -> (title, channels, display unit)
ENVELOPE_GROUPS = {
    "alpha": ("max of tether angle alpha_k to the satellite axis per output interval",
              ["alpha_1_max", "alpha_2_max", "alpha_3_max"], "deg"),
    "alpha_prev": ("max of angle alpha_prev_k to the previous tether per output interval",
                   ["alpha_prev_1_max", "alpha_prev_2_max", "alpha_prev_3_max"], "deg"),
    "tension": ("peak tether tension T_k per output interval", ["T_1_max", "T_2_max", "T_3_max"], "N"),
    "length": ("tether length L_k", ["L_1", "L_2", "L_3"], "m"),
    "omega": ("formation spin omega (absolute)", ["omega"], "1/s"),
}
_BAND_COLORS = {0.99: "#c6dbef", 0.90: "#9ecae1", 0.50: "#4292c6"}


def _save(fig, out_dir: Path, name: str) -> str:
    fig.savefig(out_dir / name, dpi=DPI)
    plt.close(fig)
    return name


def _tau_axis(ax, omega_orb: float):
    w = float(omega_orb)
    sec = ax.secondary_xaxis("top", functions=(lambda t: t * w, lambda tau: tau / w))
    sec.set_xlabel(r"$\tau = \omega_{orb} t$  (rad)", fontsize=8)
    sec.tick_params(labelsize=7)


def plot_envelopes(envs: dict[str, Envelope], out_dir, omega_orb: float, *, failed_ids=(), worst_ids=(),
                   max_traces: int = 10) -> list[tuple[str, str]]:
    out_dir = Path(out_dir)
    failed_ids, worst_ids = set(int(i) for i in failed_ids), [int(i) for i in worst_ids]
    made = []
    for key, (title, chans, unit) in ENVELOPE_GROUPS.items():
        chans = [c for c in chans if c in envs]
        if not chans:
            continue
        fig, axes = plt.subplots(len(chans), 1, figsize=(9, 2.6 * len(chans) + 0.6), sharex=True, squeeze=False)
        for ax, c in zip(axes[:, 0], chans):
            e = envs[c]
            t = e.t
            scale = 180.0 / np.pi if (unit == "deg" and e.unit == "rad") else 1.0
            for lv, lo, hi in ((0.99, 0.005, 0.995), (0.90, 0.05, 0.95), (0.50, 0.25, 0.75)):
                if lo in e.q and hi in e.q:
                    ax.fill_between(t, e.q[lo] * scale, e.q[hi] * scale, color=_BAND_COLORS[lv], lw=0,
                                    label=f"{lv:.0%} band")
            ax.plot(t, e.min * scale, color="#6baed6", lw=0.7, ls=":", label="min / max")
            ax.plot(t, e.max * scale, color="#6baed6", lw=0.7, ls=":")
            ax.plot(t, e.median * scale, color="#08306b", lw=1.4, label="median", zorder=5)
            if e.nominal is not None:
                ax.plot(t, e.nominal * scale, color="k", lw=1.1, ls="--", label="nominal", zorder=6)
            nf = 0
            for rid, tr in e.traces.items():
                if rid in failed_ids and nf < max_traces:
                    ax.plot(t, tr * scale, color="#d62728", lw=0.8, alpha=0.8,
                            label="failed runs" if nf == 0 else None)
                    nf += 1
            for i, rid in enumerate(w for w in worst_ids if w not in failed_ids and w in e.traces):
                if i >= min(max_traces, 3):      # a few traces: the bands must stay readable
                    break
                ax.plot(t, e.traces[rid] * scale, color="#ff7f0e", lw=0.5, alpha=0.55,
                        label="worst runs" if i == 0 else None)
            ax.set_ylabel(f"{c} ({unit})", fontsize=8)
            if c == "omega" and np.nanmin(e.min) > 0:
                # the spin falls by ~50x from separation to the end: a log axis shows both phases
                ax.set_yscale("log")
                ax.tick_params(which="minor", labelsize=6)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, ncol=4, loc="best")
        _tau_axis(axes[0, 0], omega_orb)
        axes[-1, 0].set_xlabel("t (s)", fontsize=8)
        n = int(np.nanmax(envs[chans[0]].count)) if envs[chans[0]].count.size else 0
        fig.suptitle(f"{title}: envelopes over {n} completed runs", fontsize=10)
        h = fig.get_figheight()  # fixed margins: tight_layout costs more than the drawing
        fig.subplots_adjust(left=0.085, right=0.985, top=1.0 - 0.95 / h, bottom=0.5 / h, hspace=0.08)
        made.append((_save(fig, out_dir, f"envelope_{key}.png"),
                     f"{title}: median, 50/90/99 % bands, min/max over completed runs; nominal dashed; "
                     f"failed runs red, worst runs orange"))
    return made


def _ecdf(ax, x, color):
    xs = np.sort(x)
    ax.step(xs, np.arange(1, xs.size + 1) / xs.size, where="post", color=color, lw=1.0)


def plot_histograms(summary: pd.DataFrame, ok: np.ndarray, reqs, out_dir, *, extra=()) -> list[tuple[str, str]]:
    """Histogram + ECDF per requirement value (thresholds in red) and for ``extra`` columns."""
    out_dir = Path(out_dir)
    made = []
    items = []
    for c in reqs.criteria:
        if isinstance(c.value, bool) or c.columns == ("status",):
            continue
        items.append((c.name, c))
    have = {col for _, c in items for col in c.columns}
    for col in extra:
        if col in summary and col not in have:
            items.append((col, None))
    colors = ["#1f77b4", "#2ca02c", "#9467bd"]
    for name, c in items:
        if c is not None:
            if any(col not in summary for col in c.columns):
                continue
            vals = c.values(summary)
            vals = vals[:, None] if vals.ndim == 1 else vals
            labels = list(c.columns) if c.reduce == "all" else [f"{c.reduce}({', '.join(c.columns)})" if c.reduce != "spread"
                                                              else "side spread max/min - 1"]
            thr = c.thresholds()
            title = f"{c.name}: {c.label}"
        else:
            vals = pd.to_numeric(summary[name], errors="coerce").to_numpy(float)[:, None]
            labels, thr, title = [name], [], name
        vals = vals[ok]
        fin = [v[np.isfinite(v)] for v in vals.T]
        if not any(f.size for f in fin):
            continue
        fig, ax = plt.subplots(figsize=(6.4, 3.4))
        ax2 = ax.twinx()
        allv = np.concatenate([f for f in fin if f.size] + [np.asarray(thr, float)])
        lo, hi = float(np.min(allv)), float(np.max(allv))
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
        integer = all(np.allclose(f, np.round(f)) for f in fin if f.size) and hi - lo < 60
        bins = np.arange(np.floor(lo) - 0.5, np.ceil(hi) + 1.5) if integer else np.linspace(lo, hi, 41)
        for k, (f, lab) in enumerate(zip(fin, labels)):
            if f.size:
                ax.hist(f, bins=bins, alpha=0.5 if len(fin) > 1 else 0.8, color=colors[k % 3], label=lab)
                _ecdf(ax2, f, colors[k % 3])
        for x in thr:
            ax.axvline(x, color="#d62728", lw=1.5, ls="--")
        if thr:
            ax.plot([], [], color="#d62728", ls="--", label="requirement")
        ax2.set_ylim(0, 1.02)
        ax2.set_ylabel("ECDF", fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
        nf = int((~ok).sum())
        ax.set_title(title + (f"  ({nf} failed runs not shown)" if nf else ""), fontsize=8)
        ax.legend(fontsize=7, loc="upper left")
        ax.tick_params(labelsize=7)
        ax2.tick_params(labelsize=7)
        fig.subplots_adjust(left=0.1, right=0.9, top=0.9, bottom=0.12)
        made.append((_save(fig, out_dir, f"hist_{name}.png"), title))
    return made


def plot_scatter(summary: pd.DataFrame, ok: np.ndarray, inputs: list[str], out_dir, *, output="omega_final",
                 bands=(), passed=None, max_points: int = 20000, seed: int = 0) -> list[tuple[str, str]]:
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
        ax.set_xlabel(name, fontsize=8)
        ax.set_ylabel(output, fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(inputs):]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=6, loc="best")
    fig.suptitle(f"most influential inputs (|Spearman|) against {output}", fontsize=9)
    fig.tight_layout()
    return [(_save(fig, out_dir, f"scatter_{output}.png"),
             f"{output} against its most influential inputs; requirement bounds dashed red")]


def plot_tornado(table: pd.DataFrame, output: str, out_dir, *, top: int = 12, confidence=0.95) -> list[tuple[str, str]]:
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
    ax.barh(yy + h / 2, t["spearman"], h, color="#1f77b4", label="Spearman", xerr=err("spearman"),
            error_kw=dict(lw=0.8))
    ax.barh(yy - h / 2, t["prcc"], h, color="#ff7f0e", label="PRCC", xerr=err("prcc"), error_kw=dict(lw=0.8))
    ax.set_yticks(yy)
    ax.set_yticklabels(t["input"], fontsize=7)
    ax.axvline(0, color="k", lw=0.6)
    ax.set_xlim(-1.05, 1.05)
    ax.set_title(f"{output}: rank correlations with {confidence:.0%} bootstrap CI", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    ax.tick_params(labelsize=7)
    fig.tight_layout()
    return [(_save(fig, out_dir, f"tornado_{output}.png"), f"tornado chart of {output}")]


def plot_sobol(table: pd.DataFrame, output: str, out_dir, *, top: int = 12) -> list[tuple[str, str]]:
    out_dir = Path(out_dir)
    t = table.head(top)
    if t.empty:
        return []
    xx = np.arange(len(t))
    fig, ax = plt.subplots(figsize=(max(4.0, 0.55 * len(t) + 1.5), 3.2))
    ax.bar(xx - 0.2, t["S1"], 0.4, yerr=np.abs(np.nan_to_num(t["S1_conf"])), label="first order S1", color="#1f77b4")
    ax.bar(xx + 0.2, t["ST"], 0.4, yerr=np.abs(np.nan_to_num(t["ST_conf"])), label="total ST", color="#ff7f0e")
    ax.set_xticks(xx)
    ax.set_xticklabels(t["input"], rotation=45, ha="right", fontsize=7)
    ax.set_title(f"Sobol indices of {output} (SALib)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return [(_save(fig, out_dir, f"sobol_{output}.png"), f"Sobol indices of {output}")]
