"""The report's histograms and ECDFs of the outputs (matplotlib, Agg): one panel per graded requirement
with its limits, one per further output, the nominal run's value; an output with one value in every run
gets a line instead of a panel.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mc.outputs import label_of, unit_of  # noqa: E402

from . import figure_io  # noqa: E402


__all__ = ["plot_histograms", "informative", "extra_limits", "axis_label"]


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
    """The limits drawn on the histograms of outputs that are no criterion's column.

    A criterion's limit on the same quantity over the whole run (``check.WHOLE_RUN_OF``: it does not apply
    before t_settle) and the [parameters] ratings (``check.PARAMETER_LIMITS``).

    Parameters
    ----------
    reqs : Requirements
        The criteria and [parameters].

    Returns
    -------
    dict
        Column -> [(value, label)].
    """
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
    """The contract's label of a column with its unit in parentheses, e.g. ``slack events (count)``.

    Parameters
    ----------
    col : str
        A summary column.

    Returns
    -------
    str
        The axis label.
    """
    lab = label_of(col)
    return lab if lab.rstrip().endswith(")") else f"{lab} ({unit_of(col)})"


def _x_label(c, col):
    if c is None or c.reduce == "all" or len(c.columns) == 1:
        return axis_label(col)
    if c.reduce == "spread":
        return "side spread max/min - 1 (-)"
    return f"{c.reduce}({', '.join(c.columns)}) ({unit_of(c.columns[0])})"


def informative(values) -> bool:
    """Whether a histogram of the values would show more than one bar.

    Parameters
    ----------
    values : array_like
        The values.

    Returns
    -------
    bool
        False with fewer than two distinct finite values, or a spread below 1e-9 of their magnitude.
    """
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
    """Histograms and ECDFs of the outputs, in two grids.

    One panel per graded requirement (``hist_criteria.png``, limits red dashed) and one per ``extra`` output
    (``hist_outputs.png``, limits that do not apply to it dotted, see :func:`extra_limits`); the nominal
    run's value black dotted.  An output whose histogram would be one bar gets no panel: its one-line
    statistic is appended to ``flat``.

    Parameters
    ----------
    summary : pandas.DataFrame
        The campaign's summary.
    ok : ndarray of bool
        The completed runs (the histograms are theirs).
    reqs : Requirements
        The criteria.
    out_dir : str or Path
        Where the PNGs are written.
    extra : sequence of str
        Outputs drawn beside the criteria's.
    nominal : dict, optional
        The nominal run's summary values.
    flat : list, optional
        Receives the outputs with one value in every run.
    ncol : int
        Panels per row.
    t_min : float, optional
        The controller's tension floor T_min, N (drawn on the tension panels).

    Returns
    -------
    list of tuple of (str, str)
        (file name, caption) per figure written.
    """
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
                figure_io.save_figure(fig, out_dir, f"hist_{gname}.png"),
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
