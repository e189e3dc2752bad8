"""The model layer: a case, its nominal deployment program, the geocentric set-up and one run.

:mod:`mc.model.case` (validated case dataclass), :mod:`mc.model.nominal` (planar Lagrange model and
the nominal program, eqs 2.1-3.8), :mod:`mc.model.geosetup` (initial state and parameter vector of
the geocentric model) and :mod:`mc.model.simulate` (one run: set-up -> integrator -> outputs).
Imports only the core and the ground modules.
"""
from __future__ import annotations

__all__ = ["Case", "CaseError", "load_case", "case_from_dict", "apply_overrides", "builtin_case_names",
           "compute_nominal", "NominalProgram", "run_case", "SimResult"]


def __getattr__(name):  # lazy: ``import mc.model.case`` (specs, the CLI) must not load numba
    if name in ("Case", "CaseError", "load_case", "case_from_dict", "apply_overrides", "builtin_case_names"):
        from . import case
        return getattr(case, name)
    if name in ("compute_nominal", "NominalProgram"):
        from . import nominal
        return getattr(nominal, name)
    if name in ("run_case", "SimResult"):
        from . import simulate
        return getattr(simulate, name)
    raise AttributeError(name)
