"""Command-line interface: ``mc <command> ...``.

Every user error (bad case file, unknown key, bad value) prints one line naming the file/key and
the reason and exits with status 2; nothing is written in that case.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import warnings
from dataclasses import asdict

from ..errors import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, McError, Terminated
from ..model.case import apply_overrides, load_case, param_table
from ..paths import check_output_file
from .compile_note import announce_compile


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's default prints usage too)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _add_case_args(p):
    p.add_argument("--case", default=None, help="built-in case name or a case TOML file")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a case parameter (TOML value, e.g. t_e_s=140 or masses_kg=[8,10,12])",
    )


def _resolve_case(args, default: str):
    return apply_overrides(load_case(args.case or default), args.overrides)


def _jsonable(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if hasattr(x, "item"):
        return _jsonable(x.item())
    return x


def cmd_params(args) -> int:
    case = _resolve_case(args, "paper_table")
    rows = param_table(case)
    if args.json:
        print(json.dumps(_jsonable(rows)))
        return 0
    for r in rows:
        print(f"{r['name']:<18} = {r['value']!s:<28} [{r['unit']}]  default {r['default']!s}")
        print(f"{'':<20}{r['doc']}; source: {r['source']}")
    return 0


def cmd_nominal(args) -> int:
    from ..model.nominal import AperiodicityWarning, check_deploys, compute_nominal

    case = _resolve_case(args, "paper_table")
    if args.out:
        check_output_file(args.out, force=args.force)  # before the computation
    prog = compute_nominal(case)
    check_deploys(prog)  # one line, exit 1: a program that does not deploy is no program to fly
    s = prog.summary
    if not s.aperiodic:
        warnings.warn(s.aperiodicity_message, AperiodicityWarning, stacklevel=1)
    if args.out:
        prog.write_parquet(args.out)
    d = asdict(s)
    d["case"] = case.name
    if args.out:
        d["out"] = str(args.out)
    if args.json:
        print(json.dumps(_jsonable(d)))
        return 0
    print(f"nominal program for case '{case.name}' (planar Lagrange model, eqs 2.1-3.8)")
    print(f"  engine cut-off      t_e = {s.t_e_s:.1f} s, tau_e = omega_orb t_e = {s.tau_e:.4f}")
    print(f"  side at cut-off     l(t_e) = {s.l_te_m:.2f} m, theta'(t_e) = {s.thetadot_te:.5f} 1/s")
    print(
        f"  final spin          absolute {s.omega_final:.5f} 1/s, relative to orbital frame {s.omega_final_rel:.5f} 1/s"
    )
    print(
        f"  limit rate (3.8)    {s.omega_final_analytic:.5f} 1/s (absolute); literal reading of (3.6) "
        f"on theta': {s.omega_final_analytic_literal:.5f} 1/s"
    )
    print(
        f"  t99 (all sides >= 0.99 L_d) = {s.t99_s:.1f} s; final sides {', '.join(f'{x:.3f}' for x in s.l_final_m)} m"
    )
    print(f"  max tension {s.tension_max_N:.4f} N; propellant (3 engines) {s.propellant_kg:.4f} kg")
    print(f"  aperiodicity: {s.aperiodicity_message}")
    print(
        f"  closed form (3.5)-(3.6) vs numerical after t_e: max rel. error l {s.closed_form_max_rel_err_l:.2e}, "
        f"spin {s.closed_form_max_rel_err_omega:.2e}"
    )
    if args.out:
        print(f"  table written to {args.out}")
    return 0


def cmd_simulate(args) -> int:
    from ..model.simulate import _clean, run_case, write_history

    case = _resolve_case(args, "nominal")
    if args.out:
        check_output_file(args.out, force=args.force)  # before the run: a bad path must not cost a simulation
    from ..model.nominal import check_sizes

    check_sizes(case)
    announce_compile()
    res = run_case(case, full=bool(args.out))
    if args.out:
        write_history(res, case, args.out)
    s = res.summary
    out = _clean(s)
    out["side_final_m"] = [out.pop(f"side_final_{k}") for k in (1, 2, 3)]
    out["case"] = case.name
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"geocentric run of case '{case.name}': status {res.status} {res.fail_reason}")
    for k, v in out.items():
        if k not in ("case", "status", "fail_reason"):
            print(f"  {k:<28} {v}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(
        prog="mc",
        description="tether-mc: Monte Carlo dispersion pipeline for a rotating "
        "triangular tethered formation (Zabolotnov & Chen 2023)",
    )
    from ..version import __version__

    ap.add_argument("--version", action="version", version=f"tether-mc {__version__}")
    ap.add_argument("-v", "--verbose", action="count", default=0, help="more log messages (-vv: debug)")
    ap.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors in the log")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("params", help="list every case parameter with unit, default and source")
    _add_case_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("nominal", help="compute the nominal deployment program (Lagrange model)")
    _add_case_args(p)
    p.add_argument("--out", default=None, help="write the program table (Parquet)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file that mc did not write")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_nominal)

    p = sub.add_parser("simulate", help="simulate one deployment with the geocentric model (4.1-4.10)")
    _add_case_args(p)
    p.add_argument("--out", default=None, help="write the full time history (Parquet)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file that mc did not write")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_simulate)

    from .campaign import add_cli as add_campaign
    from .compare_command import add_cli as add_compare
    from .fidelity_command import add_cli as add_fidelity
    from .init import add_cli as add_init
    from .report import add_cli as add_report
    from .rare_command import add_cli as add_rare
    from .sweep_command import add_cli as add_sweep

    add_init(sub)
    add_campaign(sub)
    add_report(sub)
    add_sweep(sub)
    add_compare(sub)
    add_fidelity(sub)
    add_rare(sub)
    return ap


class _LogFormat(logging.Formatter):
    """``[mc.campaign.run] message`` for information, ``[...] warning: message`` above it."""

    def format(self, record):
        level = "" if record.levelno == logging.INFO else f"{record.levelname.lower()}: "
        return f"[{record.name}] {level}{record.getMessage()}"


def _configure_logging(verbose: int, quiet: bool) -> None:
    """The ``mc`` loggers go to stderr (info by default; -q warnings; -v/-vv debug).  Progress bars and
    lines are not log messages: they stay as they are."""
    logger = logging.getLogger("mc")
    for h in [h for h in logger.handlers if getattr(h, "mc_cli", False)]:
        logger.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler.mc_cli = True
    handler.setFormatter(_LogFormat())
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO)
    logger.propagate = False


def _silence_stdout() -> None:
    """After a closed pipe (``mc ... | head``): send what is left to /dev/null, so that neither our
    output nor the interpreter's final flush raises again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # pragma: no cover - stdout is not a real file
        pass


def _sigterm_as_interrupt(signum, frame):  # noqa: ARG001
    """SIGTERM is handled like Ctrl-C: finished work is kept, staging folders are removed, exit 130."""
    raise Terminated


def main(argv=None) -> int:
    """Parse, dispatch, and turn every user-facing error into one line on stderr and its exit code.

    A closed stdout (``mc params | head``) ends the command quietly with 141 (128 + SIGPIPE, what a
    tool killed by the broken pipe reports), as other Unix tools do.
    """
    try:
        ap = build_parser()
        args = ap.parse_args(argv)
        _configure_logging(args.verbose, args.quiet)
    except BrokenPipeError:  # --help into a closed pipe
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    old_term = None
    try:
        old_term = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    except ValueError:  # not the main thread (a library caller): leave the signals alone
        pass
    try:
        rc = int(args.func(args) or 0)
        sys.stdout.flush()
        return rc
    except McError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"mc {args.command}: error: {msg}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        print(f"mc {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
