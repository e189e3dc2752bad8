"""Formatting of numbers for the HTML pages and the text tables, one contract each."""

from __future__ import annotations

import math
from html import escape as esc

import numpy as np

__all__ = ["fmt_cell", "pct", "pct_margin", "fmt_index", "fmt_5g"]


def fmt_cell(v) -> str:
    """A value in an HTML table cell: booleans as true/false, integers whole, floats to 5 significant
    digits (nan, inf, -inf spelled out), anything else as its escaped text.

    Parameters
    ----------
    v : object
        The value.

    Returns
    -------
    str
        The cell's HTML text.
    """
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
    """A fraction in percent, 3 significant digits: 0.0027 -> '0.27 %'; NaN -> 'nan'.

    Parameters
    ----------
    x : float
        The fraction.

    Returns
    -------
    str
        The text.
    """
    return "nan" if x != x else f"{100 * x:.3g} %"


def pct_margin(x) -> str:
    """A margin (fraction of the band) in percent with a sign: '+11.4 %'.

    Parameters
    ----------
    x : float or None
        The margin.

    Returns
    -------
    str
        The text; '-' when ``x`` is no number, 'no value' when it is not finite.
    """
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    return "no value" if not math.isfinite(x) else f"{100 * x:+.1f} %"


def fmt_index(x) -> str:
    """An index in a table cell: 3 decimals in [-99, 99], else 2 significant digits.

    Parameters
    ----------
    x : float
        The index.

    Returns
    -------
    str
        The text; '-' when not finite.
    """
    return "-" if not np.isfinite(x) else f"{x:.3f}" if abs(x) < 99.5 else f"{x:.1e}"


def fmt_5g(x, unit="") -> str:
    """A value to 5 significant digits; '-' for None or a non-finite float.

    Parameters
    ----------
    x : float or None
        The value.
    unit : str
        Unused (the callers print the unit in its own cell).

    Returns
    -------
    str
        The text.
    """
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.5g}"
