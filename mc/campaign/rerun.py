"""Reproducing one run of a campaign from its manifest: :func:`rerun`, :func:`compare_rerun`.

The manifest alone rebuilds the spec and its base case (:func:`spec_from_manifest`); the run's inputs
are regenerated from it (spec text, seed, n, design, or the stored given rows) and checked against the
stored summary row before the run is flown again.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from mc.model.case import CaseError, case_from_dict, parse_override

from . import dataset_store as ds
from . import given_rows
from .execute import CampaignError, SimulatorRunner
from .numeric_stack import numeric_stack, stack_differences
from .sampling import case_for_run, sample
from .spec import Spec, parse_spec
from .types import NONDETERMINISTIC_COLUMNS, SUMMARY_KEYS

__all__ = [
    "rerun",
    "compare_rerun",
    "spec_from_manifest",
    "rerun_stack_differences",
    "campaign_samples",
    "parse_case_sets",
    "with_case_sets",
]


def spec_from_manifest(campaign_dir) -> tuple[dict, Spec]:
    """The manifest and the spec of a campaign, rebuilt from the manifest alone (spec text and resolved
    base case).

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.

    Returns
    -------
    tuple of (dict, Spec)
        The manifest and the spec.

    Raises
    ------
    CampaignError
        Not a campaign, an unreadable manifest, or a spec this version parses differently.
    """
    out = Path(campaign_dir)
    mp = out / ds.MANIFEST
    if not mp.is_file():
        raise CampaignError(f"{out}: not a campaign (no {ds.MANIFEST})")
    try:
        man = ds.read_manifest(out)
        base = case_from_dict(man["base_case"], f"{mp}: base_case")
        spec = parse_spec(man["spec"]["text"], man["spec"]["origin"], base=base)
    except (ValueError, KeyError) as exc:
        if isinstance(exc, CaseError):
            raise
        raise CampaignError(f"{mp}: unreadable manifest: {exc}") from None
    if spec.identity() != man["identity"]["spec_identity"] and not _older_fields(man, spec):
        raise CampaignError(
            f"{mp}: spec: this version of mc parses the campaign's spec differently "
            f"(identity mismatch); rerun with the revision {man['software'].get('git_revision')}"
        )
    return man, spec


def _older_fields(man: dict, spec: Spec) -> bool:
    """Whether the campaign was recorded before some case fields existed and those fields are at their
    defaults (added fields keep today's model at its default: ``tether_nodes = 0`` is the paper's massless
    tether, bit for bit), so that its identity over its own fields is the recorded one."""
    from mc.model.case import Case

    known = set(man.get("base_case") or {})
    default = Case()
    later = [f for f in dataclasses.fields(Case) if f.name not in known]
    if not later or any(getattr(spec.base, f.name) != getattr(default, f.name) for f in later):
        return False
    return spec.identity(case_fields=known) == man["identity"]["spec_identity"]


def campaign_samples(campaign_dir, man: dict, spec: Spec):
    """The sampled inputs of every run of a campaign, as its runs drew them.

    Regenerated from the manifest's (seed, n, design), or read from the stored rows of a ``given`` design.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.
    man : dict
        Its manifest (:func:`spec_from_manifest`).
    spec : Spec
        Its spec.

    Returns
    -------
    pandas.DataFrame
        One row per run: ``run_id`` and the spec's input columns.
    """
    if man["design"] == given_rows.GIVEN:
        return given_rows.read_inputs(campaign_dir, man["identity"].get("rows_sha256"), spec.input_columns())
    return sample(spec, man["seed"], man["n"], man["design"])


def parse_case_sets(texts, base) -> dict:
    """``--set KEY=VALUE`` texts parsed (TOML values) and validated by the Case's own field metadata.

    Parameters
    ----------
    texts : iterable of str
        ``KEY=VALUE`` items (``tether_nodes=8``, ``rtol=1e-9``); a key given twice keeps the last value.
    base : Case
        The case they are checked against (the campaign's base case): an unknown field, a value of the
        wrong kind or range, or an inconsistent case is refused before anything is flown.

    Returns
    -------
    dict
        ``{field: value}`` as given (applied to each run's case by :func:`with_case_sets`).

    Raises
    ------
    mc.model.case.CaseError
        One line ``--set: KEY: reason`` (exit 2).
    """
    sets = {}
    for t in texts or ():
        key, value = parse_override(t)
        if key in ("name", "program_case"):
            raise CaseError(f"--set {key}: not a physical field (a re-flight keeps the run's name and program)")
        sets[key] = value
    if sets:
        case_from_dict(sets, "--set", base=base)
    return sets


def with_case_sets(case, sets: dict | None):
    """``case`` with the fields of ``sets`` replaced (validated again against this case: one line naming
    the key when a dispersed run makes them inconsistent).

    Parameters
    ----------
    case : Case
        A run's case.
    sets : dict or None
        ``{field: value}`` (:func:`parse_case_sets`).

    Returns
    -------
    Case
        The case to fly.
    """
    return case_from_dict(dict(sets), "--set", base=case) if sets else case


def rerun(
    campaign_dir, run_id: int, runner=None, full: bool = False, rtol: float | None = None, sets: dict | None = None
) -> tuple[dict, Any]:
    """Reproduce run ``run_id`` of a campaign from its manifest.

    The inputs are regenerated from the manifest (spec text, seed, n, design) and checked against the
    stored row.  Exceptions of the runner propagate (this is a debugging tool).

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.
    run_id : int
        The run, 0..n_runs-1.
    runner : callable, optional
        ``runner(Case) -> RunOutput`` (default :class:`SimulatorRunner` of the campaign's base case,
        with histories).
    full : bool
        The default runner also returns every state and derived channel (``mc rerun --out``).
    rtol : float, optional
        Fly the run at this relative tolerance instead of its own (atol unchanged; the inputs and the
        program stay the campaign's): ``mc rerun --rtol``, the re-flights of ``mc classify``.
    sets : dict, optional
        Case fields replaced in the run's case (``mc rerun --set tether_nodes=8``; :func:`parse_case_sets`);
        the inputs and the program stay the campaign's.

    Returns
    -------
    tuple of (dict, object)
        The stored summary row (inputs and outputs) when the run's chunk is complete, else the sampled
        inputs (with run_id); and what the runner returned.

    Raises
    ------
    CampaignError
        A bad run id, or a stored input that differs from the regenerated one.
    mc.model.case.CaseError
        A bad ``sets`` field or value.
    """
    man, spec = spec_from_manifest(campaign_dir)
    n_runs = man["n_runs"]
    if isinstance(run_id, bool) or not isinstance(run_id, (int, np.integer)) or not 0 <= run_id < n_runs:
        raise CampaignError(f"{campaign_dir}: --run: expected a run id in 0..{n_runs - 1}, got {run_id!r}")
    if rtol is not None and (isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1):
        raise CampaignError(f"--rtol: expected a number in (0, 1), got {rtol!r}")
    sets = {**(sets or {}), **({"rtol": float(rtol)} if rtol is not None else {})}
    if sets:
        case_from_dict(sets, "--set", base=spec.base)  # before the run's inputs are drawn
    run_id = int(run_id)
    samples = campaign_samples(campaign_dir, man, spec)
    inputs = {k: _py(v) for k, v in samples.iloc[run_id].to_dict().items()}
    inputs["run_id"] = run_id
    row = dict(inputs)
    k = run_id // man["chunk_size"]
    part = Path(campaign_dir) / ds.part_name(ds.SUMMARY_DIR, k)
    if part.is_file():
        import pyarrow.parquet as pq

        tab = pq.read_table(part, filters=[("run_id", "=", run_id)]).to_pylist()
        if tab:
            row = tab[0]
            bad = [c for c in spec.input_columns() if row[c] != inputs[c]]
            if bad:
                raise CampaignError(
                    f"{part}: {bad[0]}: stored input {row[bad[0]]!r} differs from the value "
                    f"regenerated from the manifest {inputs[bad[0]]!r}"
                )
    case = with_case_sets(case_for_run(spec, inputs), sets)
    if runner is None:
        runner = SimulatorRunner(spec.base, history=True, full=full)
    out = runner(case)
    return row, out


def _py(v):
    return v.item() if isinstance(v, np.generic) else v


def compare_rerun(row: dict, output, tolerance: dict | None = None) -> list[str]:
    """Summary keys whose rerun value differs from the stored row (NaN == NaN; wall_s ignored).

    Parameters
    ----------
    row : dict
        The stored summary row (from :func:`rerun`).
    output : RunOutput
        What the runner returned.
    tolerance : dict, optional
        None: bit for bit (the same numeric stack).  A run computed on another stack
        (:func:`rerun_stack_differences`) is compared with :data:`CROSS_STACK_TOLERANCE`: floats to its
        ``omega_final_rel`` relative, counts (steps, events, ...) to ``event_count_rel``, the rest exactly.

    Returns
    -------
    list of str
        The keys that differ (empty: the run is reproduced).
    """
    diffs = []
    summ = getattr(output, "summary", {}) or {}
    for k in ["status", "fail_reason", *SUMMARY_KEYS]:
        if k in NONDETERMINISTIC_COLUMNS or k not in row:
            continue
        a, b = row[k], _py(summ.get(k))
        if _numeric(a) and _numeric(b) and not (isinstance(a, float) and math.isnan(a) and math.isnan(float(b))):
            if a == b:
                continue
            if tolerance is not None:
                rel = tolerance["omega_final_rel"] if isinstance(a, float) else tolerance["event_count_rel"]
                if abs(float(b) - float(a)) <= rel * max(abs(float(a)), abs(float(b))):
                    continue
            diffs.append(k)
        elif _numeric(a) and _numeric(b):
            continue  # NaN == NaN
        elif a != b and not (a is None and b is None):
            diffs.append(k)
    return diffs


def _numeric(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def rerun_stack_differences(campaign_dir, run_id: int) -> list[str]:
    """How this process's numeric stack differs from the one that computed a run (issue 29 A.2).

    Bits are reproduced only on the same stack; across stacks a rerun agrees to
    :data:`mc.campaign.numeric_stack.CROSS_STACK_TOLERANCE`.

    Parameters
    ----------
    campaign_dir : str or Path
        The campaign folder.
    run_id : int
        The run.

    Returns
    -------
    list of str
        One line per difference (CPU, library versions, ...); empty when the stacks are the same, or when
        the manifest does not record the run's stack.
    """
    man = ds.read_manifest(Path(campaign_dir))
    k = int(run_id) // int(man.get("chunk_size") or 1)
    rec = ds.load_chunk_records(Path(campaign_dir)).get(k) or next(
        (c for c in man.get("chunks", []) if c.get("index") == k), {}
    )
    stack = (man.get("numeric_stacks") or {}).get(rec.get("stack"))
    return stack_differences(stack, numeric_stack()) if stack else []
