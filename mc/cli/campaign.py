"""CLI hook: ``mc run`` and ``mc rerun``.

The main CLI (mc/cli/__init__.py) calls :func:`add_cli` on its subparsers; each subcommand sets
``func`` (and ``handler``) to a function taking the argparse namespace and returning the exit
code.

Exit codes (mc/errors.py): 0 done (failed runs are data, not errors), 1 rerun differs / runner raised,
2 bad spec or options, a case too large, a folder locked by another writer (one line on stderr,
``mc run: error: ...``, nothing written), 3 the dask scheduler was lost (finished chunks kept),
130 interrupted by Ctrl-C or SIGTERM (finished chunks kept, manifest status "interrupted").
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import traceback
from pathlib import Path

from mc.errors import EXIT_INTERRUPTED, InputError, McError
from mc.paths import check_output_file, write_atomic_with

__all__ = ["add_cli", "cmd_run", "cmd_rerun"]


def add_cli(subparsers) -> None:
    from ..campaign.sampling import DESIGNS

    p = subparsers.add_parser(
        "run",
        help="run a Monte Carlo campaign from a dispersion spec",
        description="Run (or resume) a Monte Carlo campaign; writes OUT/manifest.json, OUT/summary/*.parquet, "
        "OUT/histories/*.parquet.  The same command with --resume continues it: complete chunks are kept.",
    )
    p.add_argument("spec", help="dispersion spec (dispersions/*.toml)")
    p.add_argument(
        "-n",
        "--n",
        type=int,
        required=True,
        help="number of runs (saltelli: base samples N, a power of 2; runs = N*(2G+2) or N*(G+2))",
    )
    p.add_argument("--out", required=True, help="campaign directory, e.g. runs/NAME")
    p.add_argument("--seed", type=int, default=None, help="campaign seed (default: the spec's, else 0)")
    p.add_argument("--design", choices=DESIGNS, default=None, help="sampling design (default: the spec's, else random)")
    p.add_argument("--jobs", type=int, default=1, help="parallel workers (-1: all cores; default 1)")
    p.add_argument(
        "--backend",
        choices=("loky", "threads", "dask"),
        default="loky",
        help="loky processes, threads (nogil simulator), or dask (LocalCluster of --jobs workers)",
    )
    p.add_argument("--scheduler", default=None, help="dask scheduler address tcp://host:port (implies --backend dask)")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--resume",
        dest="resume",
        action="store_true",
        default=False,
        help="continue an existing identical campaign (without it, an existing campaign is refused)",
    )
    g.add_argument(
        "--no-resume", dest="resume", action="store_false", help="refuse to touch an existing campaign (the default)"
    )
    p.add_argument(
        "--chunk-size", type=int, default=None, help="runs per chunk (default: min(50, max(5, ceil(runs/32))))"
    )
    p.add_argument(
        "--history",
        default="all",
        help="keep time histories of: all | none | failed | first:K | ids:i,j,k (join with '+')",
    )
    p.add_argument(
        "--run-budget",
        default=None,
        metavar="N|rhs=N,events=M",
        help="deterministic per-run budgets inside the integrator: right-hand-side evaluations (and "
        "located events); a run that exhausts one is a failed row (status 2 / 4) on any machine. "
        "Default: the case's max_rhs_evals / max_events",
    )
    p.add_argument(
        "--chunk-watchdog",
        type=float,
        default=None,
        metavar="S",
        help="last resort, off by default: wall-clock seconds per chunk after which its remaining runs "
        "are not started (status 102 watchdog; machine-dependent)",
    )
    p.add_argument("--base", default=None, help="override the spec's base case (built-in name or case file)")
    p.add_argument(
        "--progress",
        choices=("auto", "tqdm", "log", "none"),
        default="auto",
        help="progress display (auto: a bar on a TTY, log lines otherwise)",
    )
    q = p.add_argument_group("sequential stopping (--until-decided)")
    q.add_argument(
        "--until-decided",
        action="store_true",
        help="run chunk after chunk (at most -n runs) until the requirements' verdict is PASS or FAIL "
        "by an anytime-valid test (beta-binomial mixture, Howard et al. 2021); needs --design random",
    )
    q.add_argument(
        "--requirements",
        default=None,
        help="requirements TOML (default pipelines/requirements.toml): its criteria and its [acceptance] level",
    )
    from .report import add_level_options

    add_level_options(q)  # the level: mc run warns before the first run when -n cannot reach PASS at it
    p.set_defaults(func=cmd_run, handler=cmd_run)

    _add_rerun(subparsers)
    _add_classify(subparsers)


def _add_rerun(subparsers) -> None:
    """The ``mc rerun`` subcommand."""
    r = subparsers.add_parser(
        "rerun",
        help="reproduce one run of a campaign from its manifest",
        description="Re-run run i of a campaign from its manifest (spec text, seed, N, design) and compare the "
        "result with the stored row.",
    )
    r.add_argument("campaign", help="campaign directory (runs/NAME)")
    r.add_argument("--run", type=int, required=True, help="run id")
    r.add_argument("--out", default=None, help="write the run's time history to this parquet file")
    r.add_argument("--force", action="store_true", help="replace an existing --out file that mc did not write")
    r.add_argument("--json", action="store_true", help="print inputs, stored and reproduced outputs as JSON")
    r.add_argument(
        "--rtol",
        type=float,
        default=None,
        help="fly it at this relative tolerance instead of the campaign's (atol unchanged): the outputs then "
        "differ from the stored row where the outcome depends on the tolerance",
    )
    r.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="fly it with this case field replaced (repeatable; any field of `mc params`, a TOML value, e.g. "
        "tether_nodes=8): same inputs and program, the outputs compared with the stored row",
    )
    r.set_defaults(func=cmd_rerun, handler=cmd_rerun)


def _add_classify(subparsers) -> None:
    """The ``mc classify`` subcommand."""
    c = subparsers.add_parser(
        "classify",
        help="fly a campaign's failing runs again at two tighter tolerances: robust or boundary failures",
        description="Re-fly every failing run of a campaign (its own inputs and program, rtol replaced, atol "
        "unchanged) at each --rtol and store the rows in CAMPAIGN/reflights.parquet; mc check and mc report then "
        "count each failing run as robust (fails at every tolerance) or boundary (passes at one).",
    )
    c.add_argument("campaign", help="campaign directory (runs/NAME)")
    c.add_argument(
        "--rtol",
        type=float,
        action="append",
        default=None,
        help="a tighter relative tolerance (repeatable; default 1e-9 and 1e-11)",
    )
    c.add_argument("--requirements", default=None, help="requirements TOML (default pipelines/requirements.toml)")
    c.set_defaults(func=cmd_classify, handler=cmd_classify)


def sequential_stop(requirements, max_failure_rate: float, confidence: float, log=None, columns=None, context=None):
    """``(stop, state)`` for ``run_campaign(stop=...)``: after each chunk, the failures k among the first n runs
    (requirements: a path, None for the default file, or a parsed Requirements)
    (every requirement, failed integrations included) decide by :class:`mc.analysis.stats.SequentialTest`;
    ``state`` holds the last k, n and verdict.  ``columns``: the campaign summary's columns, against which
    the requirements are checked now (before any run).  ``context``: the campaign's case and nominal
    program summary, for limits that name ``case.X`` / ``nominal.X``."""
    import numpy as np
    from ..analysis.dataset_reader import derived_columns
    from ..analysis.requirements import load_requirements
    from ..analysis.stats import INCONCLUSIVE, SequentialTest
    from ..campaign.dataset_store import read_summary
    from ..analysis.requirements import Requirements

    reqs = requirements if isinstance(requirements, Requirements) else load_requirements(requirements)
    if reqs.refs:
        if context is None:
            raise InputError(f"{reqs.path}: {reqs.refs[0]}: no campaign to take it from (internal: no context)")
        reqs = reqs.resolve(context)
    if columns is not None:  # before the first chunk: every criterion's column must be in the summary
        import pandas as pd

        have = set(derived_columns(pd.DataFrame({c: pd.Series(dtype=float) for c in columns})).columns)
        for c in reqs.criteria:
            missing = [col for col in c.columns if col not in have]
            if missing:
                raise InputError(f"{reqs.path}: check {c.name!r}: column {missing[0]!r} not in the campaign summary")
    try:
        test = SequentialTest(max_failure_rate, confidence)
    except ValueError as exc:
        raise InputError(f"--max-failure-rate/--confidence: {exc}") from None
    state = {
        "k": 0,
        "n": 0,
        "verdict": INCONCLUSIVE,
        "allowed": max_failure_rate,
        "confidence": confidence,
        "method": "beta-binomial mixture martingale (Howard et al. 2021), Beta(a, b) prior",
        "prior_a": test.a,
        "prior_b": test.b,
        "requirements": str(reqs.path),
        "looks": [],
    }
    log = log or (lambda msg: print(msg, file=sys.stderr))

    def stop(out, n_prefix: int) -> bool:
        if state["looks"] and state["looks"][-1][0] == n_prefix:  # the same prefix again: one look, logged once
            return state["verdict"] != INCONCLUSIVE
        df = read_summary(out)
        df = derived_columns(df[df["run_id"] < n_prefix].reset_index(drop=True))
        fail = np.zeros(len(df), bool)
        for c in reqs.criteria:
            fail |= ~c.passes(df)
        k, n = int(fail.sum()), len(df)
        v = test.verdict(k, n)
        state.update(k=k, n=n, verdict=v)
        state["looks"].append([n, k])
        log(f"[mc run] sequential look: {k} failing of the first {n} runs -> {v}")
        return v != INCONCLUSIVE

    return stop, state


def _level_and_warn(ns: argparse.Namespace) -> tuple[float, float, str | None]:
    """The verification level of ``mc run`` (--success / --max-failure-rate / --confidence, else the
    requirements' [acceptance]) and the warning to print before the first run when -n cannot reach PASS."""
    from ..analysis.check import verdict_level
    from ..analysis.requirements import load_requirements
    from ..analysis.stats import cannot_pass_warning
    from ..campaign.sampling import n_runs, resolve_design
    from ..campaign.spec import load_spec

    rate, conf = verdict_level(load_requirements(ns.requirements), ns.max_failure_rate, ns.confidence, ns.success)
    if isinstance(ns.n, int) and ns.n > 0:
        try:
            spec = load_spec(ns.spec, base=ns.base)
            n = n_runs(spec, ns.n, resolve_design(spec, ns.design))
        except InputError:
            return rate, conf, None  # a bad spec: run_campaign names it
        msg = cannot_pass_warning(n, rate, conf, sequential=bool(ns.until_decided))
        if msg:
            return rate, conf, f"mc run: warning: {msg}"
    return rate, conf, None


def _before_first_run(warning: str | None) -> None:
    """The campaign is planned and its inputs are good: the level warning, then the compile note."""
    from .compile_note import announce_compile

    if warning:
        print(warning, file=sys.stderr)
    announce_compile()


def _context(spec) -> dict:
    """What ``case.X`` / ``nominal.X`` limits name for a campaign of ``spec`` (its base case and the summary of
    the nominal program the runs fly; the campaign plan checks that program deploys)."""
    import dataclasses

    from ..campaign.spec import case_to_dict
    from ..model.simulate import nominal_program_for

    return {"case": case_to_dict(spec.base), "nominal": dataclasses.asdict(nominal_program_for(spec.base).summary)}


def cmd_run(ns: argparse.Namespace) -> int:
    """``mc run``: run (or resume) a campaign; with ``--until-decided``, stop at the sequential verdict.

    Parameters
    ----------
    ns : argparse.Namespace
        The parsed options of ``mc run`` (see ``mc run --help``).

    Returns
    -------
    int
        Exit code: 0 done (``--until-decided``: PASS), 1 a sequential FAIL or INCONCLUSIVE, 130
        interrupted (finished chunks kept).
    """
    from ..campaign import dataset_store as ds
    from ..campaign.api import CampaignOptions, check_spec_size, run_campaign

    stop, state = None, None
    rate, conf, warning = _level_and_warn(ns)
    if ns.until_decided:
        from ..campaign.sampling import resolve_design
        from ..campaign.spec import load_spec

        check_spec_size(ns.spec)
        spec = load_spec(ns.spec, base=ns.base)
        design = resolve_design(spec, ns.design)
        if design != "random":
            raise InputError(
                f"--until-decided: the sequential test needs i.i.d. runs (--design random), "
                f"the campaign's design is {design}"
            )
        columns = ds.summary_schema(spec.input_columns(), spec.input_units()).names
        stop, state = sequential_stop(ns.requirements, rate, conf, columns=columns, context=_context(spec))
    options = CampaignOptions(
        seed=ns.seed,
        design=ns.design,
        jobs=ns.jobs,
        backend=ns.backend,
        scheduler=ns.scheduler,
        resume=ns.resume,
        chunk_size=ns.chunk_size,
        history=ns.history,
        run_budget=ns.run_budget,
        base=ns.base,
        chunk_watchdog_s=ns.chunk_watchdog,
    )
    res = run_campaign(
        ns.spec,
        ns.n,
        ns.out,
        options,
        progress=None if ns.progress == "auto" else ns.progress,
        stop=stop,
        on_start=lambda: _before_first_run(warning),
    )
    if res.interrupted:
        print(
            f"mc run: interrupted: {res.n_done}/{res.n_runs} runs kept in {res.out_dir}; the same command with "
            f"--resume continues",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(
        f"{res.out_dir}: {res.n_done}/{res.n_runs} runs, {res.n_failed} crashed "
        f"({res.chunks_run} chunks run, {res.chunks_skipped} kept) in {res.wall_s:.1f} s; "
        f"requirements: mc check {res.out_dir}"
    )
    if state is None:
        return 0
    if not res.stopped and res.complete:  # the last look: all N runs
        stop(res.out_dir, res.n_runs)
    with ds.campaign_lock(res.out_dir, "mc run --until-decided"):
        write_atomic_with(
            Path(res.out_dir) / "sequential.json", lambda tmp: Path(tmp).write_text(json.dumps(state, indent=1) + "\n")
        )
    print(
        f"sequential verdict: {state['verdict']}: {state['k']} failing of the first {state['n']} runs "
        f"(allowed {state['allowed']:g}, confidence {state['confidence']:g}, anytime-valid"
        + (f"; N = {res.n_runs} reached undecided" if state["verdict"] == "INCONCLUSIVE" else "")
        + ")"
    )
    return 0 if state["verdict"] == "PASS" else 1


def _jsonable(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else (1e308 * 10 if v > 0 else -1e308 * 10)
    if hasattr(v, "item"):
        return _jsonable(v.item())
    return v


def cmd_rerun(ns: argparse.Namespace) -> int:
    from ..campaign.api import compare_rerun, spec_from_manifest, rerun, rerun_stack_differences
    from ..campaign.numeric_stack import CROSS_STACK_TOLERANCE
    from ..campaign.execute import _history_arrays
    from ..campaign.rerun import parse_case_sets
    from .compile_note import announce_compile

    sets = parse_case_sets(ns.sets, spec_from_manifest(ns.campaign)[1].base) if ns.sets else {}
    if ns.out:
        check_output_file(ns.out, force=ns.force)  # before the run: a bad path must not cost a simulation
    announce_compile()
    changed = ns.rtol is not None or bool(sets)  # flown otherwise than the campaign: differences are the result
    try:
        row, out = rerun(ns.campaign, ns.run, full=bool(ns.out), rtol=ns.rtol, sets=sets)
    except McError:
        raise  # one line with the `mc rerun: error:` prefix (mc.cli.main)
    except Exception:  # noqa: BLE001 - the runner raised: show the whole traceback, it is a debugging tool
        traceback.print_exc()
        return 1
    stored = "status" in row
    other = rerun_stack_differences(ns.campaign, ns.run) if stored else []
    if other:  # bits are reproduced on the same numeric stack only (README, Reproducibility)
        print(
            f"mc rerun: warning: run {ns.run} was computed on another numeric stack ({'; '.join(other)}); "
            f"compared to the cross-stack tolerance (floats {CROSS_STACK_TOLERANCE['omega_final_rel']:g} "
            f"relative, counts {CROSS_STACK_TOLERANCE['event_count_rel']:g}), not bit for bit",
            file=sys.stderr,
        )
    diffs = compare_rerun(row, out, CROSS_STACK_TOLERANCE if other else None) if stored else []
    summ = {k: _jsonable(v) for k, v in (getattr(out, "summary", {}) or {}).items()}
    if ns.out:
        import numpy as np
        import pandas as pd

        full = getattr(out, "full", None)
        if full:  # the simulator's full time history: every state and derived channel, SI units
            arrays = {k: np.asarray(v) for k, v in full.items()}
        else:
            arrays, problem = _history_arrays(getattr(out, "history", None))
            if problem:
                print(f"{ns.out}: cannot write the history: {problem}", file=sys.stderr)
                return 1
        n_t = len(next(iter(arrays.values())))
        df = pd.DataFrame({"run_id": np.full(n_t, ns.run, dtype=np.int64), **arrays})
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(df, preserve_index=False)
        units = getattr(out, "units", None) or {}
        table = table.replace_schema_metadata(
            {**(table.schema.metadata or {}), b"tether_mc.units": json.dumps(units).encode()}
        )
        write_atomic_with(ns.out, lambda tmp: pq.write_table(table, tmp))
    if ns.json:
        print(
            json.dumps(
                {
                    "run_id": ns.run,
                    "row": {k: _jsonable(v) for k, v in row.items()},
                    "rerun_summary": summ,
                    "stored": stored,
                    "identical": stored and not diffs,
                    "numeric_stack_differs": other,
                    "differs": diffs,
                    "sets": {**sets, **({"rtol": ns.rtol} if ns.rtol is not None else {})},
                },
                indent=1,
                default=str,
            )
        )
    else:
        print(f"run {ns.run} of {ns.campaign}: status {summ.get('status')} {summ.get('fail_reason') or ''}".rstrip())
        keys = [k for k in summ if k != "case_json"]
        for k in keys:
            mark = "  DIFFERS (stored %r)" % row.get(k) if k in diffs else ""
            print(f"  {k:28s} {summ[k]!r}{mark}")
        if not stored:
            print("  (no stored row: the run's chunk is not complete)")
        elif changed:
            how = ", ".join(
                ([f"rtol {ns.rtol:g}"] if ns.rtol is not None else []) + [f"{k}={v!r}" for k, v in sets.items()]
            )
            print(f"  flown with {how}: {len(diffs)} output(s) differ from the stored row")
        else:
            same = "reproduced bit for bit" if not other else "reproduced to the cross-stack tolerance"
            print(f"  {same}" if not diffs else f"  {len(diffs)} output(s) differ from the stored row")
    return 1 if diffs and not changed else 0


def cmd_classify(ns: argparse.Namespace) -> int:
    """``mc classify``: re-fly the failing runs at tighter tolerances; print robust / boundary.

    Returns
    -------
    int
        0 when every failing run is classified (also when there are none), 1 when some could not be.
    """
    from ..analysis.check import check
    from ..analysis.requirements import load_requirements
    from ..analysis.tolerance import load_classification
    from ..campaign.reflight import DEFAULT_RTOLS, refly
    from .compile_note import announce_compile

    rtols = tuple(ns.rtol) if ns.rtol else DEFAULT_RTOLS
    res = check(ns.campaign, ns.requirements, print_table=False, allow_incomplete=True)
    failing = sorted(res.overall.failed_run_ids)
    print(f"{ns.campaign}: {len(failing)} failing runs of {res.n}; re-flying them at rtol {', '.join(map(str, rtols))}")
    announce_compile()
    refly(
        ns.campaign,
        failing,
        rtols,
        reason=f"the runs failing {res.requirements} (mc classify)",
        log=lambda m: print(m, file=sys.stderr),
    )
    cls = load_classification(ns.campaign, failing, load_requirements(ns.requirements))
    print(cls.text())
    for rid in cls.boundary:
        print(f"  boundary run {rid}: passes at rtol {', '.join(f'{r:g}' for r in cls.passes_at[rid])}")
    return 0 if not cls.unclassified else 1
