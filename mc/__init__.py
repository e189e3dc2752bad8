"""tether-mc: Monte Carlo dispersion pipeline for a rotating triangular tethered formation.

Physics after Zabolotnov & Chen, Izvestiya RAN. Theory and Control Systems, 2023, No 2, pp. 44-59.
"""
from .version import __version__
