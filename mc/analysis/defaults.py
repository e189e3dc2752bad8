"""Defaults of the analysis that the CLI's parser shows too: one definition, cheap to import (no numpy,
no pandas), so that building ``mc``'s parser loads nothing heavy."""

__all__ = ["DEFAULT_N_BOOT", "GIVEN_DATA_BOOT"]

DEFAULT_N_BOOT = 200
"""Bootstrap resamples of the rank-correlation intervals: the one default of mc sensitivity, mc report and
the pipeline's report stage (pipelines/dispersion.toml), so that each reproduces the others' figures."""

GIVEN_DATA_BOOT = 30
"""Bootstrap resamples of OpenTURNS's rank-Sobol interval (each of 80 % of the runs, OpenTURNS's
RankSobolSensitivityAlgorithm-DefaultBootstrapSampleRatio).  Its coverage is measured, not assumed:
docs/STATISTICS.md, "Validation of the sensitivity methods" (below 90 % on Ishigami at 1000 runs)."""
