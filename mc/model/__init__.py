"""The model layer: a case, its nominal deployment program, the geocentric set-up and one run.

:mod:`mc.model.case` (validated case dataclass), :mod:`mc.model.nominal` (planar Lagrange model and
the nominal program, eqs 2.1-3.8), :mod:`mc.model.geosetup` (initial state and parameter vector of
the geocentric model) and :mod:`mc.model.simulate` (one run: set-up -> integrator -> outputs).
Imports only the core and the ground modules.  The public entry points are re-exported by :mod:`mc`
(``mc.load_case``, ``mc.run_case``); import the modules here for the rest.
"""
