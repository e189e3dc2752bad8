"""Sub-commands ``mc check``, ``mc report``, ``mc sensitivity`` and ``mc pipeline``.

The main CLI (mc/cli/__init__.py) calls :func:`add_cli` on its sub-parsers; each sub-parser gets
``func=<handler>``: ``handler(args) -> int`` (0 pass/ok, 1 requirement not met, 2 bad input:
one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import sys

from mc.analysis.defaults import DEFAULT_N_BOOT, GIVEN_DATA_BOOT
from mc.errors import McError


__all__ = ["add_cli", "cmd_check", "cmd_report", "cmd_sensitivity", "cmd_pipeline", "cmd_plan"]


def _err(cmd: str, exc: BaseException) -> int:
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    print(f"mc {cmd}: error: {msg}", file=sys.stderr)
    return 2


def cmd_check(args) -> int:
    from ..analysis.check import check

    try:
        res = check(
            args.campaign,
            args.requirements,
            args.max_failure_rate,
            args.confidence,
            success=args.success,
            print_table=not args.json,
            allow_incomplete=args.allow_incomplete,
        )
    except (McError, FileNotFoundError) as exc:
        return _err("check", exc)
    if args.json:
        print(res.to_json())
    return res.exit_code


def cmd_plan(args) -> int:
    """``mc plan``: the runs a campaign needs to PASS with k = 0..K failures at the requested level."""
    import json

    from ..analysis.check import verdict_level
    from ..analysis.requirements import load_requirements
    from ..analysis.stats import failures_allowed, plan_table

    try:
        reqs = load_requirements(args.requirements)
        rate, conf = verdict_level(reqs, args.max_failure_rate, args.confidence, args.success)
        if args.k_max < 0 or (args.n is not None and args.n <= 0):
            raise McError("--k-max must be >= 0 and -n > 0")
    except McError as exc:
        return _err("plan", exc)
    rows = plan_table(rate, conf, args.k_max)
    allowed = failures_allowed(args.n, rate, conf) if args.n is not None else None
    if args.json:
        d = dict(success=1.0 - rate, max_failure_rate=rate, confidence=conf, runs=[{"k": k, "n": n} for k, n in rows])
        if args.n is not None:
            d.update(n=args.n, failures_allowed=allowed)
        print(json.dumps(d, indent=1))
        return 0
    print(
        f"runs needed to PASS at {100 * (1 - rate):.6g} % success / {100 * conf:.6g} % confidence (allowed failure rate "
        f"{100 * rate:.4g} %; one-sided Clopper-Pearson upper bound below it):"
    )
    print("failures k   runs n")
    for k, n in rows:
        print(f"{k:>10}  {n:>7}")
    if args.n is not None:
        print(
            f"with {args.n} runs: at most {allowed} failing runs PASS"
            if allowed >= 0
            else f"with {args.n} runs: no PASS possible (needs >= {rows[0][1]} runs with 0 failures)"
        )
    return 0


def cmd_report(args) -> int:
    from ..analysis.html import make_report

    try:
        r = make_report(
            args.campaign,
            args.out,
            args.requirements,
            nominal=args.nominal,
            max_failure_rate=args.max_failure_rate,
            success=args.success,
            allow_incomplete=args.allow_incomplete,
            confidence=args.confidence,
            n_boot=args.n_boot,
            memory_budget_mb=args.memory_mb,
        )
    except (McError, FileNotFoundError) as exc:
        return _err("report", exc)
    print(r.index)
    return 0


def _requirements_for(args):
    """The requirements of mc sensitivity's failure drivers: --requirements, else the default file when
    the campaign's summary has its columns (a synthetic dataset may not); None with --no-failure."""
    if not args.failure:
        return None
    from ..analysis.requirements import default_requirements_path, load_requirements

    return load_requirements(args.requirements or default_requirements_path())


def cmd_sensitivity(args) -> int:
    from ..analysis.sensitivity import format_sensitivity, sensitivity

    try:
        res = sensitivity(
            args.campaign,
            args.outputs or None,
            n_boot=args.n_boot,
            confidence=args.confidence,
            seed=args.seed,
            given=args.given,
            given_boot=args.given_boot,
            requirements=_requirements_for(args),
        )
    except (McError, FileNotFoundError) as exc:
        return _err("sensitivity", exc)
    print(res.to_json() if args.json else format_sensitivity(res, top=args.top))
    return 0


def cmd_pipeline(args) -> int:
    from .pipeline import run_pipeline

    try:
        return run_pipeline(args.pipeline, args.set or [])
    except McError as exc:
        return _err("pipeline", exc)


def _rate(s: str) -> float:
    try:
        x = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {s!r}") from None
    if not 0 < x < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {s!r}")
    return x


def _positive_int(s: str) -> int:
    try:
        x = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {s!r}") from None
    if x < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {s!r}")
    return x


def _megabytes(s: str) -> float:
    try:
        x = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite number of MB > 0, got {s!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number of MB > 0, got {s!r}")
    return x


def _add_allow_incomplete(p) -> None:
    p.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="judge an incomplete campaign (fewer runs than planned) on the runs done; without it such "
        "a verdict is never PASS",
    )


def add_level_options(p) -> None:
    """--success / --max-failure-rate / --confidence: the verification level (default: the requirements'
    [acceptance]; pipelines/requirements.toml: 99.73 % success at 90 % confidence)."""
    p.add_argument(
        "--success",
        type=_rate,
        default=None,
        help="required success probability, e.g. 0.9973 (= 1 - max failure rate; default: the requirements' "
        "[acceptance])",
    )
    p.add_argument("--max-failure-rate", type=_rate, default=None, help="allowed failure rate (default: 1 - success)")
    p.add_argument("--confidence", type=_rate, default=None, help="confidence (default: the requirements')")


def add_cli(subparsers) -> None:
    """Register check / report / sensitivity / pipeline on an argparse sub-parsers object."""
    p = subparsers.add_parser(
        "check",
        help="verdict of a campaign against its requirements (exit 0 pass, 1 fail, 2 bad input)",
        description="Failures per criterion and overall with one-sided Clopper-Pearson "
        "upper bounds; pass when the overall bound < the allowed failure rate.",
    )
    p.add_argument("campaign", help="campaign directory (runs/NAME)")
    p.add_argument("--requirements", default=None, help="requirements TOML (default pipelines/requirements.toml)")
    add_level_options(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of the table")
    _add_allow_incomplete(p)
    p.set_defaults(func=cmd_check)

    p = subparsers.add_parser(
        "plan",
        help="runs needed to PASS with k = 0..3 failures at the requested success / confidence",
        description="A verification plan: the smallest campaign size n that gives PASS (one-sided "
        "Clopper-Pearson upper bound below the allowed failure rate) with k failing runs, k = 0..--k-max; "
        "852, 1440, 1970, 2473 at 99.73 % / 90 %.",
    )
    p.add_argument("--requirements", default=None, help="requirements TOML whose [acceptance] is the default level")
    add_level_options(p)
    p.add_argument("--k-max", type=int, default=3, help="largest number of failures to plan for (default 3)")
    p.add_argument("-n", type=int, default=None, help="also: how many failures n runs allow")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_plan)

    p = subparsers.add_parser("report", help="HTML report of a campaign (envelopes, histograms, sensitivity, verdict)")
    p.add_argument("campaign", help="campaign directory (runs/NAME)")
    p.add_argument("--out", required=True, help="output directory (reports/NAME)")
    p.add_argument("--requirements", default=None, help="requirements TOML (default pipelines/requirements.toml)")
    p.add_argument(
        "--nominal",
        default=None,
        help="nominal history parquet (run_id -1) to overlay (default: the campaign's nominal.parquet)",
    )
    add_level_options(p)
    p.add_argument(
        "--n-boot",
        type=_positive_int,
        default=DEFAULT_N_BOOT,
        help=f"bootstrap resamples for the sensitivity CIs (default {DEFAULT_N_BOOT}, as mc sensitivity "
        "and pipelines/dispersion.toml)",
    )
    p.add_argument("--memory-mb", type=_megabytes, default=512.0, help="memory budget of the streamed envelopes")
    _add_allow_incomplete(p)
    p.set_defaults(func=cmd_report)

    p = subparsers.add_parser("sensitivity", help="rank correlations / PRCC (and Sobol for Saltelli designs)")
    p.add_argument("campaign", help="campaign directory (runs/NAME)")
    p.add_argument(
        "--outputs",
        nargs="+",
        default=None,
        help="outputs (default omega_final alpha_max_deg side_spread tension_min_after_deploy_N)",
    )
    p.add_argument("--n-boot", type=_positive_int, default=DEFAULT_N_BOOT)
    p.add_argument("--confidence", type=_rate, default=0.95)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--top", type=int, default=10, help="rows per output in the table")
    p.add_argument(
        "--given",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="given-data indices (OpenTURNS rank-Sobol, SALib PAWN) on all completed and on clean runs (default: yes)",
    )
    p.add_argument(
        "--given-boot",
        type=int,
        default=GIVEN_DATA_BOOT,
        help=f"bootstrap resamples of the rank-Sobol intervals (default {GIVEN_DATA_BOOT})",
    )
    p.add_argument(
        "--failure",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="what drives the failures (Monte Carlo filtering of each criterion's failures and margin tail; "
        "default: yes)",
    )
    p.add_argument("--requirements", default=None, help="requirements TOML (default pipelines/requirements.toml)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sensitivity)

    p = subparsers.add_parser("pipeline", help="run a pipeline TOML (run -> report -> check); exit = the check's")
    p.add_argument("pipeline", help="pipelines/dispersion.toml, pipelines/ci.toml, ...")
    p.add_argument(
        "--set",
        action="append",
        metavar="STAGE.KEY=VALUE",
        help="override a stage parameter, e.g. --set run.n=100 (repeatable)",
    )
    p.set_defaults(func=cmd_pipeline)
