"""Reel demand: what the reel mechanism must deliver, and the runs above the mechanism limits a
requirements file sets."""

from __future__ import annotations

from html import escape as esc

import numpy as np

from ..dataset_reader import Campaign
from ..requirements import Requirements

REEL_LIMIT_PARAMS = ("reel_force_limit_N", "reel_power_limit_W")
"""Mechanism limits a requirements file may set in [parameters]; runs whose reel demand exceeds them are
flagged in the report (informative: not a pass/fail criterion unless a [[check]] says so)."""


def reel_html(camp: Campaign, reqs: Requirements) -> str:
    df = camp.summary[camp.ok]
    cols = {
        "push": [f"reel_push_max_{k}_N" for k in (1, 2, 3)],
        "brake": [f"reel_brake_max_{k}_N" for k in (1, 2, 3)],
        "rate": [f"reel_rate_max_{k}_mps" for k in (1, 2, 3)],
        "power": [f"reel_power_max_{k}_W" for k in (1, 2, 3)],
    }
    if not all(c in df for v in cols.values() for c in v) or df.empty:
        return "<p class=note>no reel-demand columns in this campaign</p>"
    peak = {k: df[v].to_numpy(float).max(axis=1) for k, v in cols.items()}
    force = np.maximum(peak["push"], peak["brake"])
    rows = "".join(
        f"<tr><td>{esc(name)}</td><td class=num>{np.nanmedian(x):.4g}</td><td class=num>"
        f"{np.nanpercentile(x, 95):.4g}</td><td class=num>{np.nanmax(x):.4g}</td></tr>"
        for name, x in (
            ("peak push force -U (N)", peak["push"]),
            ("peak brake force U (N)", peak["brake"]),
            ("peak payout rate L' (m/s)", peak["rate"]),
            ("peak power |U L'| (W)", peak["power"]),
        )
    )
    par = getattr(reqs, "parameters", {}) or {}
    flags = []
    for key, x in (("reel_force_limit_N", force), ("reel_power_limit_W", peak["power"])):
        if isinstance(par.get(key), (int, float)):
            over = df["run_id"].to_numpy()[x > float(par[key])]
            flags.append(
                f"<p class='{'fail' if over.size else ''}'><b>{esc(key)} = {par[key]:g}</b>: "
                f"{over.size} of {len(df)} completed runs exceed it"
                + (
                    f" (runs {esc(', '.join(map(str, over[:20])))}{' ...' if over.size > 20 else ''})"
                    if over.size
                    else ""
                )
                + "</p>"
            )
    if not flags:
        flags.append(
            f"<p class=note>no mechanism limit set: add {esc(' / '.join(REEL_LIMIT_PARAMS))} to the "
            f"requirements' [parameters] to flag runs</p>"
        )
    return (
        "<p>What the reel mechanism must deliver (control force U_k of (4.5) while paying out, over the "
        "three reels; completed runs):</p><table><tr><th>demand</th><th>median</th><th>95 %</th><th>max</th>"
        f"</tr>{rows}</table>" + "".join(flags)
    )
