"""Post-processing of a Monte Carlo campaign: requirements verdict, envelopes, plots,
sensitivity and the HTML report (the analysis layer: reads the campaign's dataset).

The campaign directory (``runs/<name>/``) is read as written by :mod:`mc.campaign`:
``manifest.json``, ``summary/part-*.parquet`` (one row per run) and
``histories/part-*.parquet`` (long table: run_id, t, channels).  Histories are only ever
streamed (see :mod:`mc.analysis.envelopes`).  The public entry points are re-exported by :mod:`mc`
(``mc.open_campaign``, ``mc.check``, ``mc.make_report``).
"""
