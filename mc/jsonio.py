"""JSON of the project's files: one encoder for the values the code writes, one round trip.

Every JSON file mc writes (manifests, chunk records, reports' summaries, ``mc check --json``) goes
through :func:`json_default`, so that numpy scalars, tuples, sets and paths are written one way
everywhere; :func:`mc.paths.write_json_atomic` writes it atomically.  Imports nothing of mc, and
numpy only when it meets a value it must convert.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["json_default", "jsonable"]


def json_default(o):
    """The JSON value of what :func:`json.dumps` does not know.

    Parameters
    ----------
    o : object
        A numpy integer or floating scalar (-> int, float), a tuple, set or frozenset (-> list), or a
        :class:`pathlib.Path` (-> str).

    Returns
    -------
    int, float, list or str
        The value to write.

    Raises
    ------
    TypeError
        Anything else (as :func:`json.dumps` does).
    """
    import numpy as np  # here: importing mc.paths (which writes JSON) must not load numpy

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, (set, frozenset, tuple)):
        return list(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


def jsonable(obj: Any) -> Any:
    """``obj`` as it reads back from its JSON (numpy scalars as Python numbers, tuples as lists, ...).

    Parameters
    ----------
    obj : object
        Anything :func:`json_default` can write.

    Returns
    -------
    object
        ``json.loads(json.dumps(obj, default=json_default))``: what a manifest holds, so that a value
        compares equal to the one read back from the file.
    """
    return json.loads(json.dumps(obj, default=json_default))
