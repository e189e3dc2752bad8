"""Provenance recorded in every manifest: the git revision and the software versions.  Part of :mod:`mc.campaign.dataset_store`."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata as _md
from pathlib import Path


from ...version import __version__

__all__ = ["git_revision", "software_versions"]


# --- provenance -------------------------------------------------------------------------------------
def git_revision() -> dict:
    """{'revision': sha or None, 'dirty': bool or None} of the checkout holding the mc package.

    Returns
    -------
    dict
        ``revision`` (the commit or None outside a git checkout) and ``dirty`` (tracked changes, or None).
    """
    here = Path(__file__).resolve().parent
    try:
        rev = (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
            ).stdout.strip()
            or None
        )
        if rev is None:
            return {"revision": None, "dirty": None}
        st = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return {"revision": rev, "dirty": bool(st.stdout.strip()) if st.returncode == 0 else None}
    except (OSError, subprocess.SubprocessError):
        return {"revision": None, "dirty": None}


def software_versions() -> dict:
    """The versions of mc, Python and the libraries that decide a result, for the manifest.

    Returns
    -------
    dict
        Name -> version string (None for a library that is not installed).
    """
    v = {"mc": __version__, "python": sys.version.split()[0]}
    for dist in ("numpy", "numba", "scipy", "pandas", "pyarrow", "joblib", "dask", "distributed", "SALib"):
        try:
            v[dist] = _md.version(dist)
        except _md.PackageNotFoundError:
            v[dist] = None
    return v
