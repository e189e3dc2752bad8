"""The report section of a rare-event estimate (``mc rare``): reads ``OUT/rare.json`` and ``OUT/calls.parquet``.

:func:`rare_section` gives the HTML of the section (the level plot and the table), for a campaign report
or a page of its own; :func:`write_rare_report` writes that page (``index.html`` and ``levels.png``).
"""

from __future__ import annotations

from html import escape as esc
import json
import math
from pathlib import Path

__all__ = ["read_rare", "level_plot", "rare_section", "write_rare_report"]


def read_rare(rare_dir) -> dict:
    """The rare.json document of a rare-event folder.

    Parameters
    ----------
    rare_dir : str or Path
        The folder ``mc rare`` wrote.

    Returns
    -------
    dict
        The document (method, p_f, interval, levels, ...).
    """
    p = Path(rare_dir) / "rare.json"
    return json.loads(p.read_text())


def _calls(rare_dir):
    import pyarrow.parquet as pq

    p = Path(rare_dir) / "calls.parquet"
    return pq.read_table(p, columns=["batch", "g"]).to_pandas() if p.is_file() else None


def level_plot(rare_dir, path) -> Path:
    """Draw the levels of a rare-event estimate.

    Two panels: g of every call against the call index with each level's threshold, and the cumulative
    probability P(g <= threshold) per level (log scale) with the final p_f and its interval.

    Parameters
    ----------
    rare_dir : str or Path
        The folder ``mc rare`` wrote.
    path : str or Path
        The PNG to write.

    Returns
    -------
    Path
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    d = read_rare(rare_dir)
    calls = _calls(rare_dir)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    if calls is not None and len(calls):
        g = calls["g"].to_numpy()
        a.plot(np.arange(len(g)), g, ".", ms=2, color="0.45", label="g of each call")
        a.axhline(0.0, color="crimson", lw=1, label="g = 0 (failure below)")
    lv = d.get("levels") or []
    n_per = (d.get("settings") or {}).get("per_level", 1000)
    for k, L in enumerate(lv):
        if L.get("threshold") is not None:
            a.hlines(
                L["threshold"],
                k * n_per,
                (k + 1) * n_per,
                color="tab:blue",
                lw=2,
                label="level threshold" if k == 0 else None,
            )
    a.set_xlabel("call")
    a.set_ylabel("g (smallest normalised margin)")
    a.set_title(f"{d['method']}: g per call and level thresholds")
    if a.get_legend_handles_labels()[0]:
        a.legend(fontsize=8)
    ps = [L.get("p_cumulative") for L in lv]
    if d["method"] == "subset" and ps:
        b.semilogy(range(len(ps)), ps, "o-", label="P(g <= threshold), cumulative")
    if d.get("status") == "converged" and d.get("p_f"):
        lo, hi = d["ci95"]
        x = max(len(ps) - 1, 0)
        b.errorbar(
            [x],
            [d["p_f"]],
            yerr=[[d["p_f"] - lo], [hi - d["p_f"]]],
            fmt="s",
            color="crimson",
            capsize=4,
            label="p_f, 95 % interval",
        )
        b.set_yscale("log")
    b.set_xlabel("level / stage")
    b.set_ylabel("probability")
    b.set_title(f"p_f = {_fmt(d.get('p_f'))}, CV {_fmt(d.get('cov'), '.3f')}, {d['n_calls']} calls")
    if b.get_legend_handles_labels()[0]:
        b.legend(fontsize=8)
    else:
        b.text(0.5, 0.5, d.get("status", ""), ha="center", va="center", transform=b.transAxes)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _fmt(x, f=".3e") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, f)


def rare_section(rare_dir, plot_name: str = "levels.png") -> str:
    """HTML of the rare-event section.

    Parameters
    ----------
    rare_dir : str or Path
        The folder ``mc rare`` wrote.
    plot_name : str
        The plot's file name beside the page.

    Returns
    -------
    str
        The ``<section>``.
    """
    d = read_rare(rare_dir)
    rows = "".join(
        f"<tr><td>{L['level']}</td><td>{_fmt(L.get('threshold'), '+.4g')}</td><td>{_fmt(L.get('p_cumulative'))}</td>"
        f"<td>{_fmt(L.get('cov'), '.3f')}</td><td>{_fmt(L.get('acceptance'), '.3f')}</td><td>{L['n_calls']}</td></tr>"
        for L in d.get("levels") or []
    )
    crit = "".join(
        f"<tr><td>{esc(c)}</td><td>{_fmt(p)}</td></tr>" for c, p in (d.get("per_criterion") or {}).items() if p
    )
    lo, hi = (d.get("ci95") or [None, None])[:2]
    return (
        f"<section id='rare'><h2>Rare-event estimate ({esc(d['method'])})</h2>"
        f"<p><b>p_f = {_fmt(d.get('p_f'))}</b>, CV {_fmt(d.get('cov'), '.3f')}, 95 % interval "
        f"[{_fmt(lo)}, {_fmt(hi)}] ({esc(d.get('ci_kind', ''))}), {d['n_calls']} calls, status {esc(d['status'])}.</p>"
        f"<p>{esc(d.get('message', ''))}</p>"
        f"<img src='{esc(plot_name)}' alt='level plot' style='max-width:100%'>"
        + (
            "<table><tr><th>level</th><th>threshold g</th><th>P(g&le;thr)</th><th>CV</th><th>acceptance</th>"
            f"<th>calls</th></tr>{rows}</table>"
            if rows
            else ""
        )
        + (f"<h3>Per criterion</h3><table><tr><th>criterion</th><th>p_f</th></tr>{crit}</table>" if crit else "")
        + "<p>g is the smallest signed normalised margin of the requirements; the input space is the spec's, "
        "mapped to standard normal.  Every call is a campaign run in calls/NNNN (mc rerun).</p></section>"
    )


def write_rare_report(rare_dir, out_dir) -> Path:
    """Write ``out_dir/index.html`` and ``out_dir/levels.png`` for a rare-event folder.

    Parameters
    ----------
    rare_dir : str or Path
        The folder ``mc rare`` wrote.
    out_dir : str or Path
        The report's folder (made when missing).

    Returns
    -------
    Path
        The page.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    level_plot(rare_dir, out / "levels.png")
    page = out / "index.html"
    body = rare_section(rare_dir)
    page.write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>mc rare</title>"
        "<style>body{font-family:sans-serif;margin:2em;max-width:1200px}td,th{padding:2px 8px;border-bottom:1px solid #ddd}"
        "</style></head><body>" + body + "</body></html>"
    )
    return page
