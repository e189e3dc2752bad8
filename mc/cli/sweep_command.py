"""CLI hook: ``mc sweep`` (run or resume a design sweep, then write its report) and ``mc sweep-report``.

Exit codes: 0 done, 2 bad sweep file or options (one line on stderr, nothing written), 130 interrupted
(finished points and chunks kept; the same command resumes).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mc.errors import InputError, McError

__all__ = ["add_cli", "cmd_sweep", "cmd_sweep_report"]


def add_cli(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="one dispersion campaign per design point (common random numbers), then the sweep report",
        description="Run (or resume) a design sweep: OUT/sweep.json and one campaign per point under "
        "OUT/points/; then write the sweep report to OUT/report/ (or --report).  Re-running the "
        "same command resumes point by point and chunk by chunk.",
    )
    p.add_argument("sweep", help="sweep file (sweeps/*.toml)")
    p.add_argument("--out", required=True, help="sweep directory, e.g. runs/sweeps/NAME")
    p.add_argument("--jobs", type=int, default=1, help="parallel workers per point campaign (default 1)")
    p.add_argument("--backend", choices=("loky", "threads", "dask"), default="loky")
    p.add_argument(
        "--run-budget",
        default=None,
        metavar="N|rhs=N,events=M",
        help="deterministic per-run integrator budgets, as for mc run",
    )
    p.add_argument("--report", default=None, help="report directory (default OUT/report)")
    p.add_argument("--no-report", action="store_true", help="do not write the report")
    p.add_argument("--progress", choices=("auto", "tqdm", "log", "none"), default="auto")
    p.add_argument(
        "--until-decided",
        action="store_true",
        help="stop each point at its first sequential verdict (as the sweep file's until_decided = true; "
        'at most n runs; needs dispersion_design = "random")',
    )
    p.set_defaults(func=cmd_sweep, handler=cmd_sweep)

    r = subparsers.add_parser(
        "sweep-report",
        help="HTML report of a sweep directory (failure rates, paired "
        "differences, CRN variance ratios, recommended region)",
    )
    r.add_argument("sweep_dir", help="sweep directory written by mc sweep")
    r.add_argument("--out", default=None, help="report directory (default SWEEP_DIR/report)")
    r.set_defaults(func=cmd_sweep_report, handler=cmd_sweep_report)


def _validate_requirements(sw) -> None:
    """Broken requirements are broken input: found before the first run, not after the last."""
    if not sw.requirements_text:
        return
    import tomllib
    from mc.analysis.requirements import requirements_from_dict

    data = tomllib.loads(sw.requirements_text)
    params = data.get("parameters", {})
    for k in sw.follow_nominal:
        if k not in params:
            raise InputError(f"{sw.origin}: follow_nominal.{k}: not a [parameters] name of {sw.requirements_path}")
    requirements_from_dict(data, str(sw.requirements_path))


def _stop_for(progress: str):
    """The sequential test of one design point (``until_decided``): ``mc run --until-decided``'s rule on the
    point's own requirements (follow_nominal applied to its nominal program)."""
    from mc.analysis.sweep_report import point_requirements
    from mc.campaign.spec import case_to_dict
    from .campaign import sequential_stop

    quiet = progress == "none"

    def stop_for(sweep, point, nominal):
        reqs = point_requirements(
            sweep.requirements_text, sweep.requirements_path, sweep.follow_nominal, nominal, case_to_dict(point.case)
        )
        return sequential_stop(
            reqs, sweep.max_failure_rate, sweep.confidence, log=(lambda msg: None) if quiet else None
        )

    return stop_for


def cmd_sweep(ns: argparse.Namespace) -> int:
    from mc.analysis.sweep_report import check_report_dir
    from mc.campaign.sweep_run import load_sweep, run_sweep

    try:
        sw = load_sweep(ns.sweep, until_decided=ns.until_decided)  # the flag is the file's key
        _validate_requirements(sw)
        if not ns.no_report:
            check_report_dir(ns.report or Path(ns.out) / "report")
        m = run_sweep(
            sw,
            ns.out,
            jobs=ns.jobs,
            backend=ns.backend,
            run_budget=ns.run_budget,
            progress=None if ns.progress == "auto" else ns.progress,
            stop_for=_stop_for(ns.progress) if sw.until_decided else None,
        )
    except InputError as exc:
        print(f"mc sweep: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    n_pts = len(m["points"])
    done = sum(p["status"] == "complete" for p in m["points"])
    print(f"{ns.out}: {done}/{n_pts} points complete, n = {m['n']} runs each ({m['status']})")
    from mc.analysis.sweep_report import analyse_sweep

    if not ns.no_report:
        rc = _report_and_table("mc sweep", ns.out, ns.report)
    else:
        rc = _table("mc sweep", ns.out)
    if m.get("interrupted"):  # Ctrl-C or SIGTERM: an interruption whatever the points done show
        return 130
    if rc:
        return rc
    # the sweep pipeline's rule: 0 when a design point is recommended, 1 when none is
    return 0 if len(analyse_sweep(ns.out).recommended) else 1


def _report_and_table(prog: str, sweep_dir, report_dir) -> int:
    """Write the sweep report (default SWEEP_DIR/report) and print its table; 2 on broken input."""
    from mc.analysis.sweep_report import analyse_sweep, format_sweep_table, make_sweep_report

    try:
        path = make_sweep_report(sweep_dir, report_dir or Path(sweep_dir) / "report")
    except InputError as exc:
        print(f"{prog}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    print(f"report: {path}")
    print(format_sweep_table(analyse_sweep(sweep_dir)))
    return 0


def _table(prog: str, sweep_dir) -> int:
    """Print the sweep table alone (--no-report); 2 on broken input."""
    from mc.analysis.sweep_report import analyse_sweep, format_sweep_table

    try:
        print(format_sweep_table(analyse_sweep(sweep_dir)))
    except McError as exc:
        print(f"{prog}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return exc.exit_code
    return 0


def cmd_sweep_report(ns: argparse.Namespace) -> int:
    return _report_and_table("mc sweep-report", ns.sweep_dir, ns.out)
