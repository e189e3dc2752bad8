"""Formatting of numbers for the HTML pages, one contract each."""

from __future__ import annotations

import math
from html import escape as esc

import numpy as np


def fmt_cell(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(v):
            return "nan" if v != v else ("inf" if v > 0 else "-inf")
        return f"{v:.5g}"
    return esc(str(v))


def pct(x: float) -> str:
    return "nan" if x != x else f"{100 * x:.3g} %"


def pct_margin(x) -> str:
    """A margin (fraction of the band) in percent with a sign: '+11.4 %'."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    return "no value" if not math.isfinite(x) else f"{100 * x:+.1f} %"


def fmt_index(x) -> str:
    """An index in a table cell: 3 decimals in [-99, 99], else 2 significant digits."""
    return "-" if not np.isfinite(x) else f"{x:.3f}" if abs(x) < 99.5 else f"{x:.1e}"


def fmt_5g(x, unit="") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.5g}"
