"""PNG figures of the report (matplotlib, Agg backend).  Each function writes files into
``out_dir`` and returns a list of (file name, caption)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mc.outputs import label_of, unit_of  # noqa: E402

from .envelopes import Envelope  # noqa: E402

__all__ = ["plot_envelopes", "plot_histograms", "plot_scatter", "plot_tornado", "plot_sobol",
           "ENVELOPE_GROUPS"]

DPI = 90
# figure name -> (title, channels, display unit)
ENVELOPE_GROUPS = {
    "alpha": ("tether angle alpha_k to the satellite axis (max per output interval)",
              ["alpha_1_max", "alpha_2_max", "alpha_3_max"], "deg"),
    "alpha_prev": ("angle alpha_prev_k to the previous tether (max and min per output interval)",
                   ["alpha_prev_1_max", "alpha_prev_2_max", "alpha_prev_3_max"], "deg"),
    "tension": ("tether tension T_k (peak per output interval)", ["T_1_max", "T_2_max", "T_3_max"], "N"),
    "length": ("unstretched tether length L_k", ["L_1", "L_2", "L_3"], "m"),
    "omega": ("formation spin: deviation from the nominal run", ["omega"], "%"),
}
LIMITS = {
    # summary column of a requirement -> (envelope group, how it bounds the history)
    "alpha_max_deg": ("alpha", "upper_after"),
    "alpha_prev_dev_max_deg": ("alpha_prev", "dev60_after"),
    "tension_max_N": ("tension", "upper_all"),
    "tension_min_after_deploy_N": ("tension", "lower_after"),
    "omega_final": ("omega", "final_rel"),
}
"""Which requirement limits are drawn on which envelope (and over which part of the run)."""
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


def _limits_for(reqs, group: str) -> list[tuple[str, float, str]]:
    """(kind, value, label) of the requirement limits drawn on an envelope group."""
    out = []
    for c in getattr(reqs, "criteria", ()):
        for col in c.columns:
            if col not in LIMITS or LIMITS[col][0] != group or isinstance(c.value, bool):
                continue
            kind = LIMITS[col][1]
            if kind == "final_rel" and c.op == "within_rel":
                out.append((kind, 100.0 * c.tol, f"{c.name}: +-{100 * c.tol:g} % at t_end"))
            elif kind != "final_rel":
                out.append((kind, float(c.value), f"{c.name}: {c.label}"))
    return out


def _draw_limits(ax, limits, t_settle, t_end, show_label):
    for kind, v, _lab in limits:
        t0 = t_settle if kind.endswith("_after") or kind == "final_rel" else 0.0
        if t0 is None:
            t0 = 0.0
        ys = {"upper_after": [v], "upper_all": [v], "lower_after": [v], "dev60_after": [60.0 - v, 60.0 + v],
              "final_rel": [-v, v]}[kind]
        for i, y in enumerate(ys):
            ax.plot([t0, t_end], [y, y], color="#d62728", lw=1.3, ls="--", zorder=7,
                    label=("requirement" if show_label and i == 0 else None))


def plot_envelopes(envs: dict[str, Envelope], out_dir, omega_orb: float, *, failed_ids=(), worst_ids=(),
                   max_traces: int = 10, reqs=None, t_settle: float | None = None) -> list[tuple[str, str]]:
    """One figure per channel group: the deployment phase 0..t_settle on its own axis (left) beside the
    whole run (right), bands over completed runs, requirement limits and t_settle drawn.  Tensions and
    angles are the per-output-interval extremes, so the envelopes hold every peak whatever the output
    step.  The spin is shown as % deviation from the nominal run at the same time (linear axis)."""
    out_dir = Path(out_dir)
    failed_ids, worst_ids = set(int(i) for i in failed_ids), [int(i) for i in worst_ids]
    made = []
    for key, (title, chans, unit) in ENVELOPE_GROUPS.items():
        chans = [c for c in chans if c in envs]
        if not chans:
            continue
        limits = _limits_for(reqs, key) if reqs is not None else []
        fig, axes = plt.subplots(len(chans), 2, figsize=(11, 2.5 * len(chans) + 0.7), squeeze=False,
                                 gridspec_kw=dict(width_ratios=(1, 1.35)))
        rel = key == "omega"
        for row, c in enumerate(chans):
            e = envs[c]
            t = e.t
            t_end = float(np.nanmax(t)) if t.size else 1.0
            ts = t_settle if (t_settle is not None and 0 < t_settle < t_end) else None
            if rel:
                if e.nominal is None:
                    continue
                with np.errstate(all="ignore"):
                    nom = np.where(e.nominal > 0, e.nominal, np.nan)
                    tf = lambda v, nom=nom: 100.0 * (v / nom - 1.0)   # monotone: quantiles transform exactly
            else:
                tf = lambda v: v
            partner = envs.get(c.replace("_max", "_min")) if c.endswith("_max") else None
            for col, ax in enumerate(axes[row]):
                for lv, lo, hi in ((0.99, 0.005, 0.995), (0.90, 0.05, 0.95), (0.50, 0.25, 0.75)):
                    if lo in e.q and hi in e.q:
                        ax.fill_between(t, tf(e.q[lo]), tf(e.q[hi]), color=_BAND_COLORS[lv], lw=0,
                                        label=f"{lv:.0%} band" if col == 0 else None)
                ax.plot(t, tf(e.max), color="#6baed6", lw=0.7, ls=":", label="min / max" if col == 0 else None)
                ax.plot(t, tf(partner.min if partner is not None else e.min), color="#6baed6", lw=0.7, ls=":")
                ax.plot(t, tf(e.median), color="#08306b", lw=1.3, label="median" if col == 0 else None, zorder=5)
                if e.nominal is not None and not rel:
                    ax.plot(t, e.nominal, color="k", lw=1.0, ls="--", label="nominal" if col == 0 else None, zorder=6)
                nf = 0
                for rid, tr in e.traces.items():
                    if rid in failed_ids and nf < max_traces:
                        ax.plot(t, tf(tr), color="#d62728", lw=0.8, alpha=0.8,
                                label="failed runs" if nf == 0 and col == 0 else None)
                        nf += 1
                for i, rid in enumerate(w for w in worst_ids if w not in failed_ids and w in e.traces):
                    if i >= min(max_traces, 3):
                        break
                    ax.plot(t, tf(e.traces[rid]), color="#ff7f0e", lw=0.5, alpha=0.55,
                            label="worst runs" if i == 0 and col == 0 else None)
                if ts is not None:
                    ax.axvline(ts, color="#555", lw=1.0, ls="-.", zorder=6,
                               label="t_settle" if col == 1 and row == 0 else None)
                _draw_limits(ax, limits, ts if ts is not None else 0.0, t_end, col == 1 and row == 0)
                if col == 0:
                    ax.set_xlim(0.0, ts if ts is not None else t_end)
                    sel = t <= (ts if ts is not None else t_end)
                    ax.set_ylabel(f"{c} ({unit})", fontsize=8)
                else:
                    ax.set_xlim(0.0, t_end)
                    sel = slice(None)
                if rel:   # y range from the later part: the separation transient (+200 %) dwarfs the shortfall
                    tcut = (ts if ts is not None else t_end) * (0.25 if col == 0 else 0.5)
                    sel = (t >= tcut) & (t <= (ts if (col == 0 and ts is not None) else t_end))
                    lo_, hi_ = np.nanpercentile(np.concatenate([tf(e.q[0.005])[sel], tf(e.q[0.995])[sel]]), [1, 99])
                    span = max(hi_ - lo_, 1.0)
                    lims = [v for k_, v, _ in limits]
                    ax.set_ylim(min(lo_, -max(lims, default=0)) - 0.1 * span, max(hi_, max(lims, default=0)) + 0.1 * span)
                ax.tick_params(labelsize=7)
                ax.grid(alpha=0.3)
            axes[row, 0].set_title("deployment phase 0 .. t_settle" if row == 0 else "", fontsize=8)
            axes[row, 1].set_title("whole run" if row == 0 else "", fontsize=8)
        axes[0, 0].legend(fontsize=6.5, ncol=3, loc="best")
        if any(h.get_label() in ("requirement", "t_settle") for h in axes[0, 1].get_lines()):
            axes[0, 1].legend(fontsize=6.5, loc="best")
        _tau_axis(axes[0, 1], omega_orb)
        axes[-1, 0].set_xlabel("t (s)", fontsize=8)
        axes[-1, 1].set_xlabel("t (s)", fontsize=8)
        n = int(np.nanmax(envs[chans[0]].count)) if envs[chans[0]].count.size else 0
        fig.suptitle(f"{title}: envelopes over {n} completed runs", fontsize=10)
        h = fig.get_figheight()
        fig.subplots_adjust(left=0.07, right=0.99, top=1.0 - 1.0 / h, bottom=0.5 / h, hspace=0.18, wspace=0.12)
        lim_txt = "; requirement limits red dashed" if limits else ""
        made.append((_save(fig, out_dir, f"envelope_{key}.png"),
                     f"{title}: median, 50/90/99 % bands, min/max over completed runs"
                     + ("; spin in % of the nominal run at the same time" if rel else "; nominal dashed")
                     + f"{lim_txt}; t_settle dash-dotted; failed runs red, worst runs orange. Left: deployment "
                       f"phase on its own axis; right: the whole run."
                     + (" Tensions and angles are per-output-interval extremes kept by the integrator's observer, "
                        "so peaks between output points are not lost." if not rel and key != "length" else "")))
    return made


def _ecdf(ax, x, color):
    xs = np.sort(x)
    ax.step(xs, np.arange(1, xs.size + 1) / xs.size, where="post", color=color, lw=1.0)


def plot_histograms(summary: pd.DataFrame, ok: np.ndarray, reqs, out_dir, *, extra=(), nominal=None
                    ) -> list[tuple[str, str]]:
    """Histogram + ECDF per requirement value (thresholds in red) and for ``extra`` columns; x label with
    the contract's unit, the nominal run's value (``nominal``: summary mapping) as a black dashed line."""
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
        cols = list(c.columns) if c is not None else [name]
        nom = [float(nominal[col]) for col in cols if nominal and isinstance(nominal.get(col), (int, float))
               and not isinstance(nominal.get(col), bool) and np.isfinite(nominal.get(col))]
        if c is not None and c.reduce == "spread":
            nom = []
        if c is not None and c.reduce not in ("all",):
            nom = nom[:1]
        allv = np.concatenate([f for f in fin if f.size] + [np.asarray(thr, float), np.asarray(nom, float)])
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
        for i, x in enumerate(nom):
            ax.axvline(x, color="k", lw=1.1, ls=":", label="nominal run" if i == 0 else None)
        ax.set_xlabel(label_of(cols[0]) if len(cols) == 1 or (c is not None and c.reduce == "all")
                      else ("side spread max/min - 1" if c.reduce == "spread" else f"{c.reduce}({', '.join(cols)}) ({unit_of(cols[0])})"), fontsize=8)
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


def plot_tornado(table: pd.DataFrame, output: str, out_dir, *, top: int = 12, confidence=0.95,
                 show_prcc: bool = True) -> list[tuple[str, str]]:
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
    if show_prcc:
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


def plot_drivers(d, out_dir) -> list[tuple[str, str]]:
    """The drivers section's figures: |Spearman| of each key output with inputs and diagnostics (bars,
    diagnostics hatched) and the key outputs by regime (stick-slip or not, box plots with shares)."""
    out_dir = Path(out_dir)
    made = []
    outs = [o for o in d.tables if not d.tables[o].empty]
    if outs:
        fig, axes = plt.subplots(1, len(outs), figsize=(3.1 * len(outs) + 0.8, 3.6), squeeze=False)
        for ax, o in zip(axes[0], outs):
            t = d.tables[o].head(8).iloc[::-1]
            yy = np.arange(len(t))
            colors = ["#d62728" if k == "diagnostic" else "#1f77b4" for k in t["kind"]]
            ax.barh(yy, t["spearman"], color=colors)
            ax.set_yticks(yy)
            ax.set_yticklabels(t["driver"], fontsize=6.5)
            ax.axvline(0, color="k", lw=0.6)
            ax.set_xlim(-1.05, 1.05)
            ax.set_title(label_of(o), fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0, 0].bar([], [], color="#d62728", label="internal diagnostic")
        axes[0, 0].bar([], [], color="#1f77b4", label="input")
        axes[0, 0].legend(fontsize=6.5, loc="lower left")
        fig.suptitle("Spearman rank correlation of key outputs with inputs and internal diagnostics", fontsize=9)
        fig.subplots_adjust(left=0.12, right=0.99, top=0.84, bottom=0.1, wspace=0.75)
        made.append((_save(fig, out_dir, "drivers_spearman.png"),
                     "strongest rank correlations (top 8 by |rho|) of each key output; red: internal diagnostics "
                     "(stick-slip, peak tension), blue: dispersed inputs"))
    if d.regime is not None and d.regime_table:
        outs = list(d.regime_table)
        fig, axes = plt.subplots(1, len(outs), figsize=(2.6 * len(outs) + 0.6, 3.2), squeeze=False)
        for ax, o in zip(axes[0], outs):
            groups = [d.values[o][d.regime], d.values[o][~d.regime]]
            ax.boxplot([g[np.isfinite(g)] for g in groups], widths=0.55)
            ax.set_xticks([1, 2])
            ax.set_xticklabels([f"stick-slip\n{d.regime.mean():.0%}", f"no stick-slip\n{(~d.regime).mean():.0%}"],
                               fontsize=7)
            ax.set_title(label_of(o), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle("key outputs by regime (share of completed runs under each box)", fontsize=9)
        fig.subplots_adjust(left=0.07, right=0.99, top=0.82, bottom=0.18, wspace=0.5)
        made.append((_save(fig, out_dir, "drivers_regime.png"), "key outputs conditioned on the regime"))
    return made
