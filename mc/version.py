"""The version of tether-mc (ground layer), recorded in every campaign's manifest."""

__version__ = "0.1.0"
