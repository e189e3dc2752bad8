"""Saving the PNG figures of the reports: one place, so that every figure is written the same way (and a
test can look at each one before it is saved)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["DPI", "save_figure"]

DPI = 130
"""Figures are drawn at about their display size (1 inch ~ 100 px) and saved at 1.3x for sharp text."""


def save_figure(fig, out_dir, name: str, *, dpi: float = DPI, tight: bool = False) -> str:
    """Write ``fig`` as ``out_dir/name`` (PNG) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    out_dir : str or Path
        The folder.
    name : str
        The file name.
    dpi : float
        Resolution, dots per inch.
    tight : bool
        Apply ``fig.tight_layout()`` first.

    Returns
    -------
    str
        ``name`` (what the pages link).
    """
    import matplotlib.pyplot as plt

    if tight:
        fig.tight_layout()
    fig.savefig(Path(out_dir) / name, dpi=dpi)
    plt.close(fig)
    return name
