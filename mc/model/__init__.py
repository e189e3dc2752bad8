"""The model layer: a case, its nominal deployment program, the geocentric set-up and one run.

:mod:`mc.model.case` (validated case dataclass), :mod:`mc.model.nominal` (planar Lagrange model and
the nominal program, eqs 2.1-3.8), :mod:`mc.model.geosetup` (initial state and parameter vector of
the geocentric model) and :mod:`mc.model.simulate` (one run: set-up -> integrator -> outputs).
Imports only the core and the ground modules.
"""
from __future__ import annotations

__all__ = ["Case", "CaseError", "load_case", "case_from_dict", "apply_overrides", "builtin_case_names",
           "compute_nominal", "NominalProgram", "run_case", "SimResult", "Runner"]

_WHERE = {"Case": "case", "CaseError": "case", "load_case": "case", "case_from_dict": "case",
          "apply_overrides": "case", "builtin_case_names": "case", "compute_nominal": "nominal",
          "NominalProgram": "nominal", "run_case": "simulate", "SimResult": "simulate", "Runner": "simulate"}


def __getattr__(name):  # lazy: ``import mc.model.case`` must not compile the numba core
    if name in _WHERE:
        import importlib
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(name)
