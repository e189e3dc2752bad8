"""Sensitivity of key outputs to the sampled inputs (``mc sensitivity``).

* Spearman rank correlation and PRCC (partial rank correlation: correlation of the ranks of
  input j and output after removing the linear effect of the ranks of all other inputs,
  computed from the inverse of the rank-correlation matrix) with percentile-bootstrap
  confidence intervals.  Constant inputs are dropped.  Only completed runs with a finite
  output are used (the failure rate itself is judged by ``mc check``).  The estimators and their
  bootstrap are in :mod:`mc.analysis.correlations`; effect sizes and the regime prediction in
  :mod:`mc.analysis.effects`.
* Variance-based Sobol first-order and total indices through ``SALib.analyze.sobol`` when
  the campaign was sampled with a Saltelli design (manifest design == "saltelli"); the rows
  in run_id order are the Saltelli sample.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from mc.errors import DatasetError, InputError, McError
from mc.outputs import input_label

from .correlations import _bootstrap, prcc, rank_correlations
from .dataset_reader import Campaign, open_campaign
from .defaults import DEFAULT_N_BOOT
from .effects import DEFAULT_OUTPUTS, Effects, RegimePrediction, effect_sizes, regime_prediction
from .gsa import (
    CONCENTRATION_LIMIT,
    CONCENTRATION_TOP,
    GIVEN_DATA_BOOT,
    TARGET_HALF_WIDTH,
    _given_tables,
    sobol_checked,
    variance_concentration,
)

__all__ = [
    "DEFAULT_OUTPUTS",
    "DEFAULT_N_BOOT",
    "SensitivityResult",
    "sensitivity",
    "rank_correlations",
    "prcc",
    "sobol_indices",
    "format_sensitivity",
    "Effects",
    "effect_sizes",
    "RegimePrediction",
    "regime_prediction",
    "failure_analysis",
    "ranked_questions",
]


def _saltelli_problem(campaign: Campaign, kept: list[str]):
    """(problem, second_order, how): the SALib problem the campaign sampled, as its manifest records it
    (``saltelli_problem``: unit columns and factor groups; ``second_order``)."""
    m = campaign.manifest
    if not m.get("saltelli_problem"):
        raise DatasetError(f"{campaign.path}: manifest: saltelli_problem missing for a saltelli design")
    return dict(m["saltelli_problem"]), bool(m["second_order"]), "problem from the manifest"


def sobol_indices(
    campaign: Campaign,
    output: str,
    inputs: list[str],
    *,
    seed: int = 0,
    num_resamples: int = 200,
    confidence: float = 0.95,
):
    """SALib Sobol S1/ST of one output of a Saltelli campaign, with the honesty check of
    :func:`mc.analysis.gsa.sobol_checked`.

    Parameters
    ----------
    campaign : Campaign
        A campaign sampled with design ``saltelli`` (rows in run_id order are the Saltelli sample).
    output : str
        The summary column.
    inputs : list of str
        The varying inputs kept.
    seed : int
        Seed of SALib's bootstrap.
    num_resamples : int
        Bootstrap resamples of the intervals.
    confidence : float
        Level of the intervals (0..1).

    Returns
    -------
    tuple of (DataFrame or None, dict or None, str)
        The indices (S1, ST with intervals, half-design values, flags), the check (status trusted,
        screening or flagged, with its flags), and a note on how they were computed or why not (failed or
        non-finite runs break the Saltelli structure).
    """
    df = campaign.summary
    problem, hint, how = _saltelli_problem(campaign, inputs)
    groups = problem.get("groups")
    factors = list(dict.fromkeys(groups)) if groups else list(problem["names"])
    D, n = len(factors), len(df)
    if D == 0:
        return None, None, "no varying inputs"
    y = pd.to_numeric(df[output], errors="coerce").to_numpy(float)
    bad = int((~np.isfinite(y) | ~campaign.ok).sum())
    if bad:
        return (
            None,
            None,
            (
                f"Sobol indices of {output} not computed: {bad} failed/non-finite runs break the Saltelli sample structure"
            ),
        )
    fits2, fits1 = n % (2 * D + 2) == 0, n % (D + 2) == 0
    if hint is not None and (fits2 if hint else fits1):
        second = hint
    elif hint is None and fits1 and fits2:
        return (
            None,
            None,
            (
                f"Sobol indices not computed: n={n} fits both N(2D+2) and N(D+2) for {D} factors and "
                "the manifest does not say second_order"
            ),
        )
    elif hint is None and (fits1 or fits2):
        second = fits2
    else:
        return (
            None,
            None,
            (
                f"Sobol indices not computed: n={n} is not a Saltelli sample size for {D} factors "
                f"({how}; N(2D+2) or N(D+2))"
            ),
        )
    tab, check = sobol_checked(
        problem, y, second_order=second, num_resamples=num_resamples, confidence=confidence, seed=seed
    )
    base = check["base"]
    return tab, check, f"SALib Sobol, {how}, N={base} base samples, second order={'yes' if second else 'no'}"


@dataclass
class SensitivityResult:
    campaign: str
    inputs: list[str]
    dropped_constant: list[str]
    outputs: list[str]
    tables: dict  # output -> DataFrame (input, spearman, lo, hi, prcc, lo, hi)
    n_used: dict  # output -> runs used
    confidence: float
    n_boot: int
    sobol: dict = field(default_factory=dict)  # output -> DataFrame (with the flag column)
    sobol_check: dict = field(default_factory=dict)  # output -> check dict (gsa.sobol_checked)
    concentration: dict = field(default_factory=dict)  # output -> variance share of the top 1 % of runs
    given: dict = field(default_factory=dict)  # output -> {regime: {"n": runs, "concentration", "table"}}
    regime_rule: str = ""  # what "clean" means here
    failure: dict = field(default_factory=dict)  # target -> gsa.failure_drivers entry
    notes: list[str] = field(default_factory=list)

    def questions(self, top: int = 3) -> dict:
        """The two questions, ranked (:func:`ranked_questions`)."""
        return ranked_questions(self, top=top)

    def ranking(self, output: str, by: str = "spearman") -> list[str]:
        t = self.tables.get(output)
        if t is None:
            return []
        return list(t.reindex(t[by].abs().sort_values(ascending=False).index)["input"])

    def to_dict(self) -> dict:
        return dict(
            campaign=self.campaign,
            inputs=self.inputs,
            dropped_constant=self.dropped_constant,
            outputs=self.outputs,
            n_used=self.n_used,
            confidence=self.confidence,
            n_boot=self.n_boot,
            correlations={o: t.to_dict(orient="records") for o, t in self.tables.items()},
            sobol={o: t.to_dict(orient="records") for o, t in self.sobol.items()},
            sobol_check=self.sobol_check,
            given_data={
                o: {k: {**v, "table": v["table"].to_dict(orient="records")} for k, v in g.items()}
                for o, g in self.given.items()
            },
            regime_rule=self.regime_rule,
            failure_drivers={
                k: {**v, "table": v["table"].to_dict(orient="records") if v["table"] is not None else None}
                for k, v in self.failure.items()
            },
            concentration=self.concentration,
            honesty=dict(
                concentration_top=CONCENTRATION_TOP,
                concentration_limit=CONCENTRATION_LIMIT,
                target_half_width=TARGET_HALF_WIDTH,
            ),
            questions={
                k: {"rows": v["rows"].to_dict(orient="records"), "sentences": v["sentences"], "method": v["method"]}
                for k, v in self.questions().items()
            },
            notes=self.notes,
        )

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=float)


def sensitivity(
    campaign,
    outputs=None,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    confidence: float = 0.95,
    seed: int = 0,
    sobol: bool | None = None,
    given: bool = True,
    failed=None,
    given_boot: int = GIVEN_DATA_BOOT,
    requirements=None,
) -> SensitivityResult:
    """Sensitivity of the key outputs to the dispersed inputs (``mc sensitivity``, the report's section).

    Rank correlations and PRCC with bootstrap intervals, given-data indices on all completed runs and on the
    clean ones, the failure drivers, and Sobol indices for Saltelli designs.

    Parameters
    ----------
    campaign : Campaign, str or Path
        The campaign (or its folder).
    outputs : sequence of str, optional
        Summary columns (default :data:`DEFAULT_OUTPUTS`: omega_final, alpha_max_deg, side_spread,
        tension_min_after_deploy_N; the defaults a campaign lacks are skipped with a note).
    n_boot : int
        Bootstrap resamples of the Spearman / PRCC intervals.
    confidence : float
        Level of every interval (0..1).
    seed : int
        Seed of the bootstraps and of the failure drivers.
    sobol : bool, optional
        Compute SALib's Sobol indices (None: when the design is ``saltelli``).
    given : bool
        The rank-Sobol / PAWN indices of :func:`mc.analysis.gsa.given_data_indices` on the completed runs and
        on the clean ones (no stick-slip, and not failing a criterion where ``failed`` says so).
    failed : array of bool, optional
        Per summary row, the run fails a criterion (default: from ``requirements`` when given).
    given_boot : int
        Bootstrap resamples of the given-data intervals.
    requirements : Requirements, str or Path, optional
        The criteria (or their file) whose failures :func:`failure_analysis` explains (None: no failure
        drivers).

    Returns
    -------
    SensitivityResult
        Tables per output, the given-data and Sobol indices with their checks, the failure drivers and notes.

    Raises
    ------
    mc.errors.InputError
        An output named in ``outputs`` that the summary lacks (one line).
    mc.errors.McError
        An unreadable campaign or requirements file (one line).
    """
    camp = campaign if isinstance(campaign, Campaign) else open_campaign(campaign)
    df = camp.summary
    explicit = outputs is not None
    outputs = list(outputs or DEFAULT_OUTPUTS)
    notes = []
    for o in outputs:
        if o not in df:
            if explicit:
                raise InputError(
                    f"{camp.path}: output {o!r} not in the summary (have: {', '.join(camp.output_columns)})"
                )
            notes.append(f"output {o} not in the summary: skipped")
    outputs = [o for o in outputs if o in df]
    ok = camp.ok
    inputs, dropped = [], []
    for c in camp.input_columns:
        v = pd.to_numeric(df[c], errors="coerce").to_numpy(float)[ok]
        v = v[np.isfinite(v)]
        (inputs if v.size > 1 and np.ptp(v) > 0 else dropped).append(c)
    rng = np.random.default_rng(seed)
    tables, n_used, concentration = {}, {}, {}
    X_all = df[inputs].to_numpy(float) if inputs else np.zeros((len(df), 0))
    for o in outputs:
        y = pd.to_numeric(df[o], errors="coerce").to_numpy(float)
        m = ok & np.isfinite(y) & np.isfinite(X_all).all(axis=1)
        n_used[o] = int(m.sum())
        concentration[o] = variance_concentration(y[m]) if n_used[o] > 1 else float("nan")
        if n_used[o] < max(10, len(inputs) + 3) or np.ptp(y[m]) == 0 or not inputs:
            notes.append(
                f"output {o}: {n_used[o]} usable runs{' (constant)' if n_used[o] and np.ptp(y[m]) == 0 else ''}: "
                "no correlations"
            )
            continue
        sp, sl, sh, pr, pl, ph = _bootstrap(X_all[m], y[m], n_boot, confidence, rng)
        t = pd.DataFrame(
            {
                "input": inputs,
                "spearman": sp,
                "spearman_lo": sl,
                "spearman_hi": sh,
                "prcc": pr,
                "prcc_lo": pl,
                "prcc_hi": ph,
            }
        )
        tables[o] = t.reindex(t["spearman"].abs().sort_values(ascending=False).index).reset_index(drop=True)
    sob, checks = {}, {}
    if sobol or (sobol is None and camp.design == "saltelli"):
        for o in outputs:
            tab, check, note = sobol_indices(camp, o, inputs, seed=seed, confidence=confidence)
            notes.append(f"{o}: {note}")
            if tab is not None:
                sob[o], checks[o] = tab, check
    fd = {}
    if requirements is not None and inputs:
        try:
            fd, fail_any = failure_analysis(camp, requirements, inputs, confidence=confidence, seed=seed)
            failed = fail_any if failed is None else failed
        except (McError, KeyError) as exc:  # a criterion reads a column this campaign lacks
            notes.append(f"failure drivers not computed: {type(exc).__name__}: {exc}".splitlines()[0])
    gd, rule = {}, ""
    if given and inputs:
        gd, rule = _given_data(camp, outputs, inputs, failed, confidence=confidence, seed=seed, n_boot=given_boot)
    return SensitivityResult(
        campaign=str(camp.path),
        inputs=inputs,
        dropped_constant=dropped,
        outputs=outputs,
        tables=tables,
        n_used=n_used,
        confidence=confidence,
        n_boot=n_boot,
        sobol=sob,
        sobol_check=checks,
        concentration=concentration,
        given=gd,
        regime_rule=rule,
        failure=fd,
        notes=notes,
    )


def failure_analysis(camp: Campaign, requirements, inputs, *, confidence: float = 0.95, seed: int = 0):
    """What drives the failures (:func:`mc.analysis.gsa.failure_drivers`).

    Monte Carlo filtering of the overall failure (any criterion), of each criterion's failures, and of the
    lowest 10 % of the continuous margins: the limit state g (:func:`mc.analysis.limit_state.limit_state`,
    the smallest margin, g <= 0 exactly when a run fails) and each graded criterion's margin; over every
    run with finite inputs (a run that did not complete fails every criterion).

    Parameters
    ----------
    camp : Campaign
        The campaign.
    requirements : Requirements
        Its criteria.
    inputs : list of str
        The varying inputs.
    confidence : float
        Level of the KS distances' bootstrap intervals (0..1).
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    tuple of (dict, ndarray of bool)
        The drivers per failure target, and the overall failure flag per summary row.
    """
    from .gsa import failure_drivers
    from .limit_state import limit_state
    from .requirements import Requirements, for_campaign, load_requirements

    reqs = requirements if isinstance(requirements, Requirements) else load_requirements(requirements)
    reqs = for_campaign(reqs, camp)  # case.X / nominal.X limits: this campaign's
    df = camp.summary
    X = df[inputs].to_numpy(float)
    ok = np.isfinite(X).all(axis=1)
    ls = limit_state(df, reqs)
    fail_any = np.asarray(ls.failed, bool)
    merged = {}  # criteria failing in exactly the same runs: one target
    margins = {"g (limit state)": np.asarray(ls.g, float)[ok]}
    for c in reqs.criteria:
        bad = ~c.passes(df)[ok]
        if bad.any():
            key = bad.tobytes()
            merged[key] = [merged[key][0] + f", {c.name}", bad] if key in merged else [c.name, bad]
        m = ls.margins[c.name].to_numpy(float)
        if c.graded and np.unique(m[np.isfinite(m)]).size > 2:
            margins[c.name] = m[ok]
    same = [k for k, v in merged.values() if np.array_equal(v, fail_any[ok])]
    events = {"any criterion" + (f" (= {', '.join(same)})" if same else ""): fail_any[ok]}
    events.update({k: v for k, v in merged.values() if k not in same})
    return failure_drivers(X[ok], inputs, events, margins, confidence=confidence, seed=seed), fail_any


GIVEN_MIN_RUNS = 30
"""Fewer usable runs in a regime: no given-data indices for it."""


def _given_rows(camp: Campaign) -> np.ndarray:
    """Rows that form an iid sample: all of them, or a Saltelli design's A and B rows (the first and the
    last of each base sample's block; the others repeat their columns)."""
    n = len(camp.summary)
    if camp.design != "saltelli" or not camp.manifest.get("saltelli_problem"):
        return np.ones(n, bool)
    pr = camp.manifest["saltelli_problem"]
    D = len(dict.fromkeys(pr.get("groups") or pr["names"]))
    step = 2 * D + 2 if camp.manifest.get("second_order") else D + 2
    keep = np.zeros(n, bool)
    keep[0::step] = True
    keep[step - 1 :: step] = True
    return keep


def _given_data(camp: Campaign, outputs, inputs, failed, *, confidence, seed, n_boot):
    """{output: {regime: {n, concentration, table}}} and the rule of "clean" (see :func:`sensitivity`)."""
    from mc.outputs import REGIME_COLUMN

    df = camp.summary
    X_all = df[inputs].to_numpy(float)
    base = camp.ok & np.isfinite(X_all).all(axis=1) & _given_rows(camp)
    stick = (
        pd.to_numeric(df[REGIME_COLUMN], errors="coerce").fillna(0).to_numpy() > 0
        if REGIME_COLUMN in df
        else np.zeros(len(df), bool)
    )
    clean = ~stick & (~np.asarray(failed, bool) if failed is not None else True)
    rule = (
        f"clean runs: completed, no stick-slip ({REGIME_COLUMN} = 0)"
        + (", passing every criterion" if failed is not None else "")
        + ("; a Saltelli design's A and B rows only" if camp.design == "saltelli" else "")
    )
    cells, tasks = [], []  # (output, regime, n, task number); the distinct (rows, output) pairs
    for o in outputs:
        y = pd.to_numeric(df[o], errors="coerce").to_numpy(float)
        for name, m in (("all completed", base), ("clean", base & clean)):
            m = m & np.isfinite(y)
            n = int(m.sum())
            if n < max(GIVEN_MIN_RUNS, len(inputs) + 3) or np.ptp(y[m]) == 0:
                continue
            same = [i for i, (o2, m2) in enumerate(tasks) if o2 == o and np.array_equal(m2, m)]
            if not same:  # the clean runs are often all of them: the same rows, the same table
                tasks.append((o, m))
            cells.append((o, name, n, same[0] if same else len(tasks) - 1))
    tables = _given_tables(
        [(X_all[m], pd.to_numeric(df[o], errors="coerce").to_numpy(float)[m]) for o, m in tasks],
        inputs,
        confidence=confidence,
        n_boot=n_boot,
        seed=seed,
    )
    out = {}
    for o, name, n, i in cells:
        yv = pd.to_numeric(df[o], errors="coerce").to_numpy(float)[tasks[i][1]]
        out.setdefault(o, {})[name] = dict(n=n, concentration=variance_concentration(yv), table=tables[i].copy())
    return out, rule


def format_sensitivity(res: SensitivityResult, top: int = 10) -> str:
    """The sensitivity result as the text ``mc sensitivity`` prints.

    Parameters
    ----------
    res : SensitivityResult
        What :func:`sensitivity` returned.
    top : int
        Rows per table.

    Returns
    -------
    str
        The two questions with their answers, the Spearman / PRCC table per output, the failure drivers,
        the given-data and Sobol indices, and the notes.
    """
    cl = f"{res.confidence:.0%}"
    out = [
        f"sensitivity of {res.campaign}: {len(res.inputs)} inputs"
        + (f" (dropped constant: {', '.join(res.dropped_constant)})" if res.dropped_constant else "")
        + f", bootstrap {res.n_boot}x, {cl} CI"
    ]
    q = res.questions()
    for key, title in (
        ("spread", "What spreads the working deployments?"),
        ("failure", "What makes a deployment fail?"),
    ):
        out.append(f"\n{title}  [{q[key]['method']}]")
        out.extend(f"  - {x}" for x in q[key]["sentences"])
    flagged = [o for o, c in res.sobol_check.items() if c["status"] == "flagged"]
    if flagged:
        out.append(f"\n!! Sobol indices FLAGGED (not variance shares) for: {', '.join(flagged)}; see below")
    for o, t in res.tables.items():
        out.append(f"\n{o}  (n={res.n_used[o]})")
        out.append(f"  {'input':<{INPUT_W}}{'spearman':>9}  {cl + ' CI':<17}{'PRCC':>7}  {cl + ' CI':<17}")
        for _, r in t.head(top).iterrows():
            out.append(
                f"  {input_label(r['input']):<{INPUT_W}}{r['spearman']:>+9.3f}  [{r['spearman_lo']:+.3f}, {r['spearman_hi']:+.3f}]"
                f"{r['prcc']:>+8.3f}  [{r['prcc_lo']:+.3f}, {r['prcc_hi']:+.3f}]"
            )
    out.extend(_format_failure(res.failure, min(top, 5)))
    for o, g in res.given.items():
        out.extend(_format_given(o, g, top, res.confidence))
    if res.given:
        out.append(f"\n{res.regime_rule}")
    for o, t in res.sobol.items():
        out.extend(_format_sobol(o, t, res.sobol_check.get(o) or {}, top))
    for n in res.notes:
        out.append(f"note: {n}")
    return "\n".join(out)


INPUT_W = 34
"""Width of the input column of the text tables: the longest input_label ('omega0_radps_1 (x along
tether 1)') and a space."""

_STATUS_WORD = {"trusted": "trusted", "screening": "SCREENING ONLY", "flagged": "!! FLAGGED: NOT A VARIANCE SHARE"}


def _cell(x: float, w: int = 8) -> str:
    """A number in a fixed-width cell: 3 decimals in [-99, 99], else 2 significant digits (1.7e+06)."""
    if not np.isfinite(x):
        return f"{'nan':>{w}}"
    return f"{x:>{w}.3f}" if abs(x) < 99.5 else f"{x:>{w}.1e}"


def _format_sobol(o: str, t: pd.DataFrame, check: dict, top: int) -> list[str]:
    """The Sobol table of one output: the status line (loud when flagged), the indices with their
    intervals, the half-design values and each row's flags."""
    st = check.get("status", "")
    out = [f"\nSobol indices of {o}  [{_STATUS_WORD.get(st, st)}]"]
    for f in check.get("flags", []):
        out.append(f"  {'!!' if st == 'flagged' else '--'} {f}")
    if check:
        out.append(
            f"  N={check['base']} base samples; top {CONCENTRATION_TOP:.0%} of runs carry "
            f"{check['concentration']:.0%} of the variance (flag above {CONCENTRATION_LIMIT:.0%}); "
            + (
                f"+-{TARGET_HALF_WIDTH} on the top indices needs N={check['n_needed']} ({check['runs_needed']} runs)"
                if check.get("n_needed")
                else "more base samples of this design do not fix a flagged output: see the given-data indices"
            )
        )
    out.append(f"  {'input':<{INPUT_W}}{'S1':>8} {'+-':>8}{'ST':>8} {'+-':>8}{'S1(N/2)':>9}{'ST(N/2)':>9}  flag")
    for _, r in t.head(top).iterrows():
        out.append(
            f"  {input_label(r['input']):<{INPUT_W}}{_cell(r['S1'])} {_cell(r['S1_conf'])}{_cell(r['ST'])} {_cell(r['ST_conf'])}"
            f"{_cell(r['S1_half'], 9)}{_cell(r['ST_half'], 9)}  {r['flag']}"
        )
    return out


def _format_given(o: str, g: dict, top: int, confidence: float) -> list[str]:
    """The given-data table of one output: rank-Sobol S1 [interval] and PAWN on the clean runs (ranked)
    beside the same on all completed runs."""
    names = [k for k in ("clean", "all completed") if k in g]
    head = "  ".join(f"{k} (n={g[k]['n']}, top 1 % carry {g[k]['concentration']:.0%})" for k in names)
    out = [f"\nGiven-data indices of {o}: rank-Sobol S1 [{confidence:.0%} CI] (OpenTURNS), PAWN (SALib); {head}"]
    cols = "".join(f"{'S1 ' + k:>27}{'PAWN':>7}" for k in names)
    out.append(f"  {'input':<{INPUT_W}}{cols}  flag")
    tabs = {k: g[k]["table"].set_index("input") for k in names}
    for inp in tabs[names[0]].index[:top]:
        cells, flags = "", []
        for k in names:
            r = tabs[k].loc[inp]
            cells += f"{r['S1']:>+10.3f} [{r['S1_lo']:+.3f}, {r['S1_hi']:+.3f}]{r['pawn']:>7.3f}"
            if r["flag"]:
                flags.append(f"{k}: {r['flag']}")
        out.append(f"  {input_label(inp):<{INPUT_W}}{cells}  {'; '.join(flags)}")
    return out


def _format_failure(fd: dict, top: int) -> list[str]:
    """What drives the failures: per target the Monte Carlo filtering table (KS distance [CI], p)."""
    if not fd:
        return []
    out = [
        "\nWhat drives the failures: Monte Carlo filtering (KS distance between an input's distribution in "
        "the target runs and in the others; * = p below 0.05 / the number of inputs)"
    ]
    for e in fd.values():
        out.append(f"  {e['target']}")
        if e["table"] is None:
            out.append(f"    {e['note']}")
            continue
        for _, r in e["table"].head(top).iterrows():
            out.append(
                f"    {input_label(r['input']):<{INPUT_W}}KS {r['ks']:.3f} [{r['ks_lo']:.3f}, {r['ks_hi']:.3f}]  p {r['p']:.2g}"
                + (" *" if r["significant"] else "")
            )
    return out


SPREAD_METHOD = "rank-Sobol S1 (OpenTURNS), clean runs"
FAILURE_METHOD = "Monte Carlo filtering: KS distance (scipy), p-value"


def _pct_iv(v, lo, hi) -> str:
    return f"{100 * v:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def ranked_questions(res: SensitivityResult, top: int = 3) -> dict:
    """The sensitivity section's two questions, each a ranked table with interval, method and sample size
    per row and a plain sentence for its top two inputs.

    * ``spread``: what spreads the outputs of the working deployments: per output, the ``top`` inputs by
      rank-Sobol S1 on the clean runs (the share of the output's variance each input explains alone);
    * ``failure``: what makes a deployment fail: per failure target (failing runs, a margin's lowest
      10 %), the ``top`` inputs by Monte Carlo filtering distance.

    Parameters
    ----------
    res : SensitivityResult
        What :func:`sensitivity` returned.
    top : int
        Inputs per output or failure target.

    Returns
    -------
    dict
        ``{"spread" | "failure": {"rows": DataFrame, "sentences": [str], "method": str}}``.
    """
    from mc.outputs import label_of

    rows, sent = [], []
    for o, g in res.given.items():
        if "clean" not in g:
            continue
        t, n = g["clean"]["table"].head(top), g["clean"]["n"]
        for rank, (_, r) in enumerate(t.iterrows(), 1):
            rows.append(
                dict(output=o, rank=rank, input=r["input"], index=r["S1"], lo=r["S1_lo"], hi=r["S1_hi"], runs=n)
            )
        a, b = t.iloc[0], t.iloc[1] if len(t) > 1 else None
        sent.append(
            f"{label_of(o)} of the {n} working deployments: {input_label(a['input'])} alone explains "
            f"{_pct_iv(a['S1'], a['S1_lo'], a['S1_hi'])} of its variance"
            + (f", {input_label(b['input'])} {_pct_iv(b['S1'], b['S1_lo'], b['S1_hi'])}" if b is not None else "")
            + (" (none is clearly above zero)" if a["S1_lo"] <= 0 else "")
            + "."
        )
    spread = dict(rows=pd.DataFrame(rows), sentences=sent, method=SPREAD_METHOD)
    rows, sent = [], []
    for name, e in res.failure.items():
        if e["table"] is None:
            sent.append(f"{e['target']}: {e['note']}.")
            continue
        t = e["table"].head(top)
        for rank, (_, r) in enumerate(t.iterrows(), 1):
            rows.append(
                dict(
                    target=name,
                    kind=e["kind"],
                    rank=rank,
                    input=r["input"],
                    index=r["ks"],
                    lo=r["ks_lo"],
                    hi=r["ks_hi"],
                    p=r["p"],
                    significant=bool(r["significant"]),
                    events=e["n_event"],
                    runs=e["n"],
                )
            )
        sig = t[t["significant"]]
        if sig.empty:
            a = t.iloc[0]
            sent.append(
                f"{e['target']}: no input separates these runs from the others beyond chance "
                f"(closest: {input_label(a['input'])}, KS {a['ks']:.2f}, p {a['p']:.2g}"
                + (f"; {e['n_event']} runs are too few to tell" if e["n_event"] < 30 else "")
                + ")."
            )
        else:
            names = " and ".join(
                f"{input_label(r['input'])} (KS {r['ks']:.2f} [{r['ks_lo']:.2f}, {r['ks_hi']:.2f}], p {r['p']:.1g})"
                for _, r in sig.head(2).iterrows()
            )
            sent.append(f"{e['target']}: these runs differ most from the others in {names}.")
    failure = dict(rows=pd.DataFrame(rows), sentences=sent, method=FAILURE_METHOD)
    return {"spread": spread, "failure": failure}
