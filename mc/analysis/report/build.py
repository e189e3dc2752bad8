"""``mc report CAMPAIGN --out reports/NAME``: :func:`make_report` writes a self-contained index.html
(inline CSS, no external resources, no scripts) with its PNG figures beside it.

The stages: load and check, the sensitivity, the nominal and envelopes, the figures, the statistics,
then the page (:mod:`mc.analysis.report.page`); each stage's time is logged."""

from __future__ import annotations

import dataclasses
import logging
import shlex
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from mc.errors import PathError
from mc.paths import OwnedDir, os_reason

from ..check import evaluate, incomplete_banner
from ..dataset_reader import Campaign, open_campaign
from ..envelopes import compute_envelopes, load_nominal
from ..requirements import for_campaign, load_requirements
from .context import ReportContext, ReportFigures, ReportOptions, ReportResult, report_options
from .inputs import spec_of
from .page import body_html, head_html, tail_html
from .worst import worst_runs

REPORT_MANIFEST = ".mc-report.json"
"""The report's own manifest in its --out folder: the files it wrote (name -> sha256)."""


def make_report(
    campaign_dir, out_dir, requirements_path=None, options: ReportOptions | None = None, **option_kw
) -> ReportResult:
    """Write ``out_dir/index.html`` and its PNGs.

    The --out folder belongs to the report (:class:`mc.paths.OwnedDir`): it must be new, empty, or
    hold an earlier report's manifest.  The new files are written into a staging folder and moved in
    only when the report is complete; the earlier report's files that are not written again are
    deleted, and nothing that the report's manifest does not list is ever deleted or replaced.  A
    failed report leaves the earlier one intact, and no new folder behind.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder (``runs/NAME``).
    out_dir : str or Path
        The report's folder (``reports/NAME``).
    requirements_path : str or Path, optional
        Requirements TOML (default ``pipelines/requirements.toml``).
    options : ReportOptions, optional
        How the report is made (nominal overlay, verdict level, bootstrap resamples, memory budget, rows
        of the worst-runs table, the campaign's name in the rerun commands, the progress log, incomplete
        campaigns); keyword arguments named as its fields (``nominal``, ``max_failure_rate``,
        ``confidence``, ``success``, ``n_boot``, ``memory_budget_mb``, ``n_worst``, ``campaign_arg``,
        ``log``, ``allow_incomplete``) override it.
    **option_kw
        Fields of :class:`ReportOptions`.

    Returns
    -------
    ReportResult
        The index file, the figures, the check result, the notes and the wall time in s.

    Raises
    ------
    mc.errors.McError
        Bad input (one line); nothing is written.
    """
    args = report_options(options, option_kw)
    owned = OwnedDir(out_dir, REPORT_MANIFEST, owner="mc report")
    owned.check()  # before any work, and before anything is created:
    load_requirements(requirements_path)  # bad inputs leave --out untouched
    t0 = time.perf_counter()
    camp = open_campaign(campaign_dir)  # opened (and its parts' checksums verified) once, passed down
    try:
        with owned as stage:
            return _render_report(camp, campaign_dir, Path(out_dir), stage, requirements_path, args, t0)
    except OSError as exc:  # a full or read-only disk while writing: one line, the old report kept
        raise PathError(f"{out_dir}: cannot write the report: {os_reason(exc)}") from None


def _render_report(
    camp: Campaign, campaign_dir, out: Path, stage: Path, requirements_path, a: ReportOptions, t0: float
) -> ReportResult:
    """The report's files of the campaign ``camp`` (opened from ``campaign_dir`` since ``t0``, a
    time.perf_counter), written into ``stage`` (their final folder is ``out``)."""
    from .. import plots
    from ..sensitivity import DEFAULT_N_BOOT

    log = a.log or logging.getLogger(__name__).info
    reqs = for_campaign(load_requirements(requirements_path), camp)  # case.X / nominal.X: this campaign's
    res = evaluate(camp, reqs, a.max_failure_rate, a.confidence, success=a.success, allow_incomplete=a.allow_incomplete)
    if res.incomplete:
        log(incomplete_banner(res))
    worst, what = worst_runs(camp, reqs, a.n_worst, res)
    arg = a.campaign_arg or str(campaign_dir)
    rerun = {
        int(r): (
            f"mc rerun {shlex.quote(arg)} --run {int(r)} --out {shlex.quote(str(out / f'rerun-{int(r)}.parquet'))}"
        )
        for r in camp.summary["run_id"]
    }
    phases = {"load+check": time.perf_counter() - t0}
    tp = time.perf_counter()
    spec = spec_of(camp)
    r = ReportContext(
        camp=camp,
        reqs=reqs,
        res=res,
        stage=stage,
        out=out,
        arg=arg,
        max_failure_rate=res.max_failure_rate,
        confidence=res.confidence,
        n_boot=DEFAULT_N_BOOT if a.n_boot is None else a.n_boot,
        notes=[],
        spec=spec,
        units=spec.input_units() if spec is not None else {},
    )
    # The sensitivity (numpy, OpenTURNS and SALib, its given-data tables in worker processes) runs in a
    # thread beside the envelopes and the figures that do not need it (matplotlib, in this thread only).
    # Its notes go first, as when it ran first; every result is the same (each statistic seeds itself).
    ra = dataclasses.replace(r, notes=[])
    with ThreadPoolExecutor(1, thread_name_prefix="mc-sensitivity") as pool:
        job = pool.submit(_timed, _analyse, ra)
        envs, nom_note, ok_worst, failed_ids = _envelopes(r, a.nominal, a.memory_budget_mb)
        phases["nominal+envelopes"], tp = time.perf_counter() - tp, time.perf_counter()
        f = _output_figures(r, envs, ok_worst, failed_ids)
        _drivers_figure(r, f)
        tw = time.perf_counter()
        (sens, effects, regime), phases["sensitivity (beside them)"] = job.result()
    r.notes[:0] = ra.notes
    phases["waiting for it"] = time.perf_counter() - tw
    f.effects = r.figs("effects", plots.plot_effects, effects or {}, r.stage)
    _driver_figures(r, f, sens)
    phases["figures"], tp = time.perf_counter() - tp, time.perf_counter()
    coverage, conv_figs = _statistics(r)
    phases["statistics"] = time.perf_counter() - tp
    images = f.images() + [x for x, _ in conv_figs]
    doc = (
        head_html(r, rerun, worst, what)
        + body_html(r, f, nom_note, regime, sens, effects)
        + tail_html(r, coverage, conv_figs)
    )
    index = out / "index.html"
    (stage / "index.html").write_text(doc, encoding="utf-8")
    wall = time.perf_counter() - t0
    log(
        f"wrote {index} ({len(images)} figures, {wall:.1f} s: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in phases.items())
        + f"); verdict {res.verdict}"
    )
    return ReportResult(index=index, images=images, check=res, notes=r.notes, wall_s=wall)


def _timed(fn, *a):
    """(fn(*a), its wall time in s)."""
    t = time.perf_counter()
    return fn(*a), time.perf_counter() - t


def _analyse(r: ReportContext) -> tuple:
    """(sensitivity, effect sizes, regime prediction) of the campaign; a failure becomes a note."""
    from ..sensitivity import effect_sizes, regime_prediction, sensitivity

    failed = np.zeros(r.camp.n, bool)
    for c in r.reqs.criteria:
        failed |= ~c.passes(r.camp.summary)
    try:
        sens = sensitivity(r.camp, n_boot=r.n_boot, confidence=r.confidence, failed=failed, requirements=r.reqs)
    except Exception as exc:  # noqa: BLE001 - report what we can
        sens, _ = None, r.notes.append(f"sensitivity failed: {exc}")
    try:
        effects = effect_sizes(r.camp, confidence=r.confidence)
        regime = regime_prediction(r.camp)
    except Exception as exc:  # noqa: BLE001
        effects, regime = {}, None
        r.notes.append(f"effect sizes failed: {type(exc).__name__}: {exc}".splitlines()[0])
    return sens, effects, regime


def _envelopes(r: ReportContext, nominal, memory_budget_mb: float) -> tuple:
    """(envelopes, the nominal's note, the worst completed runs traced, the failed runs' ids)."""
    from .. import plots

    camp = r.camp
    nom_df, nom_note = load_nominal(nominal, camp)
    r.notes.append(nom_note)
    mm, _ = r.res.min_margin  # the worst completed runs (smallest margin over all criteria) get traces
    okm = np.where(camp.ok & np.isfinite(mm), mm, np.inf)
    pick = np.argsort(okm, kind="stable")[: plots.MAX_WORST_TRACES]
    ok_worst = [int(camp.summary["run_id"].iloc[i]) for i in pick if np.isfinite(okm[i])]
    failed_ids = camp.summary["run_id"].to_numpy()[~camp.ok]
    envs = compute_envelopes(
        camp,
        highlight_ids=np.asarray(ok_worst, np.int64),
        nominal=nom_df,
        memory_budget_mb=memory_budget_mb,
        max_failed_traces=plots.MAX_WORST_TRACES,
    )
    if not envs:
        r.notes.append("no histories: envelopes skipped")
    return envs, nom_note, ok_worst, failed_ids


def _output_figures(r: ReportContext, envs, ok_worst: list, failed_ids) -> ReportFigures:
    """Envelopes, histograms and ECDFs of the outputs and the inputs' histograms (the effect sizes' figure:
    ``effects``, drawn once the sensitivity is done)."""
    from .. import plots
    from ..check import WHOLE_RUN_OF

    camp = r.camp
    ts_col = pd.to_numeric(camp.summary.get("t_settle_s", pd.Series(dtype=float)), errors="coerce")
    t_settle = float(ts_col.median()) if ts_col.notna().any() else None
    base = camp.manifest.get("base_case") if isinstance(camp.manifest.get("base_case"), dict) else {}
    t_min = base.get("T_min_N") if isinstance(base.get("T_min_N"), (int, float)) else None
    nom_summary = (
        (camp.manifest.get("nominal") or {}).get("summary") if isinstance(camp.manifest.get("nominal"), dict) else None
    )
    env_figs = r.figs(
        "envelopes",
        plots.plot_envelopes,
        envs,
        r.stage,
        camp.omega_orb(),
        failed_ids=failed_ids,
        worst_ids=ok_worst,
        reqs=r.reqs,
        t_settle=t_settle,
        t_min=t_min,
    )
    flat: list[str] = []
    extra = (
        "tension_max_N",
        "tension_min_after_deploy_N",
        "slack_events_total",
        "stickslip_duration_s",
        "reel_restarts",
        "omega_final_rel",
        *(w for w, _ in WHOLE_RUN_OF.values()),
        "wall_s",
    )
    hist_figs = r.figs(
        "histograms",
        plots.plot_histograms,
        camp.summary,
        camp.ok,
        r.reqs,
        r.stage,
        extra=tuple(dict.fromkeys(extra)),
        nominal=nom_summary,
        flat=flat,
        t_min=t_min,
    )
    input_figs = r.figs("inputs", plots.plot_inputs, camp.summary, camp.input_columns, r.units, r.stage)
    return ReportFigures(env=env_figs, hist=hist_figs, inputs=input_figs, effects=[], flat=flat)


def _drivers_figure(r: ReportContext, f: ReportFigures) -> None:
    """The drivers (rank correlations of the summary, :func:`mc.analysis.drivers.drivers`) into ``f``."""
    from .. import plots
    from ..drivers import drivers

    try:
        f.drv = drivers(r.camp)
        f.drivers = r.figs("drivers", plots.plot_drivers, f.drv, r.stage)
    except Exception as exc:  # noqa: BLE001 - report what we can
        f.drv, f.drivers = None, []
        r.notes.append(f"drivers failed: {type(exc).__name__}: {exc}".splitlines()[0])


def _driver_figures(r: ReportContext, f: ReportFigures, sens) -> None:
    """What the sensitivity found (into ``f``): the tornado and Sobol plots, the scatter."""
    from .. import plots

    camp = r.camp
    if sens is None:
        return
    for o, t in sens.tables.items():
        f.sens += r.figs(
            f"tornado {o}", plots.plot_tornado, t, o, r.stage, confidence=r.confidence, show_prcc=f.prcc_ok
        )
    for o, t in sens.sobol.items():
        st = (sens.sobol_check.get(o) or {}).get("status", "")
        f.sens += r.figs(f"Sobol {o}", plots.plot_sobol, t, o, r.stage, status=st)
    spin = [c for c in r.reqs.criteria if "omega_final" in c.columns]
    bands = spin[0].thresholds() if spin else []
    passed = np.ones(camp.n, bool)
    for c in r.reqs.criteria:
        passed &= c.passes(camp.summary)
    f.scatter = r.figs(
        "scatter",
        plots.plot_scatter,
        camp.summary,
        camp.ok,
        sens.ranking("omega_final")[:6],
        r.stage,
        output="omega_final",
        bands=bands,
        passed=passed,
        units=r.units,
    )


def _statistics(r: ReportContext) -> tuple:
    """(the simulated Clopper-Pearson coverage of an LHS design or None, the convergence figures)."""
    from .. import plots
    from ..stats import Convergence, cp_coverage

    camp, res = r.camp, r.res
    coverage = None
    if res.design == "lhs":
        coverage = cp_coverage(
            min(camp.n, 5000),
            "lhs",
            confidence=r.confidence,
            rates=tuple(sorted({r.max_failure_rate, 0.5 * r.max_failure_rate})),
            reps=300,
        )
    fail_any = np.zeros(camp.n, bool)
    for c in r.reqs.criteria:
        fail_any |= ~c.passes(camp.summary)
    graded = {m.name: res.margins[m.name].to_numpy(float) for m in res.margin_table if m.graded}
    conv = Convergence(fail_any, graded, allowed=r.max_failure_rate, confidence=r.confidence) if camp.n >= 2 else None
    return coverage, r.figs("convergence", plots.plot_convergence, conv, r.stage)
