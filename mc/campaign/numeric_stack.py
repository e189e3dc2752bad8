"""The numeric stack a chunk was computed on (issue 29): the CPU features, libraries and numba target that
decide the bits of a result; recorded per chunk by mc.campaign.execute, compared by resume and rerun."""

from __future__ import annotations

import json

__all__ = ["STACK_CPU_FLAGS", "CROSS_STACK_TOLERANCE", "numeric_stack", "stack_differences"]


STACK_CPU_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl", "avx512bw", "avx512_vnni")
"""CPU features that select code paths of numba (LLVM's target), numpy (its dispatch) and libm (glibc's
ifunc variants): two hosts that differ in one may differ in the last bits."""

CROSS_STACK_TOLERANCE = {
    "omega_final_rel": 1e-3,
    "omega_final_within_frac": 0.90,
    "median_change_se": 0.5,
    "nominal_spin_rel": 1e-4,
    "event_count_rel": 0.02,
}
"""What agreement means between two numeric stacks (issue 29 A.2; benchmarks/compare_results.py prints
against these, one source of truth): a run's final spin within 1e-3 relative (at least 90 % of the runs:
a stick-slipping run may take another branch), the medians of the other outputs within 0.5 bootstrap
standard errors, the same `formed` verdicts, the nominal and paper_table cases' final spin within 1e-4 and
their event counts within 2 %.  On one stack the results are bit-identical."""

_STACK: dict | None = None


def numeric_stack() -> dict:
    """The numeric stack of this process: CPU model and the features of :data:`STACK_CPU_FLAGS`, numba's
    target CPU, the numpy / numba / llvmlite / scipy versions, the C library (libm), the machine.  Equal
    stacks give bit-identical results (the README's rule); ``id`` is a short hash of the rest.

    Returns
    -------
    dict
        ``cpu_model``, ``cpu_flags``, ``numba_target``, the library versions, ``libm``, ``machine`` and
        ``id`` (a copy; computed once per process).
    """
    global _STACK
    if _STACK is None:
        import hashlib
        import platform
        from importlib import metadata

        model, flags = "", set()
        try:
            with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
                for line in f:
                    key, _, val = line.partition(":")
                    if key.strip() == "model name" and not model:
                        model = val.strip()
                    elif key.strip() == "flags":
                        flags = set(val.split())
                        break
        except OSError:
            model = platform.processor()
        try:
            import llvmlite.binding as ll

            from numba.core import config

            target = config.CPU_NAME or ll.get_host_cpu_name()
        except Exception:  # noqa: BLE001 - a stack without numba still has a name
            target = "?"
        versions = {}
        for dist in ("numpy", "numba", "llvmlite", "scipy"):
            try:
                versions[dist] = metadata.version(dist)
            except metadata.PackageNotFoundError:
                versions[dist] = None
        libc = "-".join(x for x in platform.libc_ver() if x) or "?"
        st = {
            "cpu_model": model,
            "cpu_flags": [f for f in STACK_CPU_FLAGS if f in flags],
            "numba_target": target,
            **versions,
            "libm": libc,
            "machine": platform.machine(),
        }
        st["id"] = hashlib.sha256(json.dumps(st, sort_keys=True).encode()).hexdigest()[:12]
        _STACK = st
    return dict(_STACK)


def stack_differences(a: dict, b: dict) -> list[str]:
    """What differs between two numeric stacks, as 'key a -> b' (empty: the same stack).

    Parameters
    ----------
    a, b : dict
        Two :func:`numeric_stack` records (``id`` is not compared).

    Returns
    -------
    list of str
        One ``key a -> b`` per differing entry, sorted by key.
    """
    keys = [k for k in (a.keys() | b.keys()) if k != "id"]
    return [f"{k} {a.get(k)!r} -> {b.get(k)!r}" for k in sorted(keys) if a.get(k) != b.get(k)]
