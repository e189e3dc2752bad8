"""``mc fidelity CAMPAIGN --set tether_nodes=8``: does the verdict survive a higher-fidelity model?

Re-flies every failing run of a campaign and a random sample of its passing runs with the same inputs and
program (common random numbers) and the ``--set`` case fields replaced (mc.campaign.reflight.refly_fidelity),
stores the rows in CAMPAIGN/fidelity.parquet (+ fidelity.json) and prints the paired analysis
(mc.analysis.fidelity); ``mc check`` and ``mc report`` show it from then on.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from mc.errors import InputError

__all__ = ["add_cli", "cmd_fidelity", "format_fidelity"]

MAX_FLIPS_SHOWN = 20
"""Runs whose verdict changed listed by the text output (``--json`` lists every run)."""


def _passing(text: str):
    if text == "all":
        return None
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a count >= 0 or 'all', got {text!r}") from None
    if k < 0:
        raise argparse.ArgumentTypeError(f"expected a count >= 0 or 'all', got {text!r}")
    return k


def add_cli(sub) -> None:
    p = sub.add_parser(
        "fidelity",
        help="re-fly the failing runs and a sample of the passing ones with other case fields (tether mass)",
        description="Re-fly every failing run of a campaign and a random sample of its passing runs with the same "
        "inputs and program (common random numbers) and the --set case fields replaced (e.g. tether_nodes=8: "
        "tethers with mass); store the rows in CAMPAIGN/fidelity.parquet and print the paired analysis: the verdict "
        "per run before / after, the 2x2 table, McNemar's exact test, the paired difference of failure rates with "
        "an exact interval, the changes of final spin, final sides and peak tension.  mc check and mc report then "
        "show it.",
    )
    p.add_argument("campaign", help="campaign directory (runs/NAME)")
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        required=True,
        metavar="FIELD=VALUE",
        help="a case field to replace (repeatable; any field of `mc params`, a TOML value), e.g. tether_nodes=8",
    )
    p.add_argument(
        "--passing",
        type=_passing,
        default=200,
        help="passing runs to re-fly, drawn at random (default 200; 'all': every run, a paired campaign)",
    )
    p.add_argument("--seed", type=int, default=None, help="seed of the passing sample (default: the campaign's)")
    p.add_argument("--jobs", type=int, default=1, help="parallel workers (-1: all cores; default 1)")
    p.add_argument("--requirements", default=None, help="requirements TOML (default pipelines/requirements.toml)")
    p.add_argument("--json", action="store_true", help="print the analysis as one JSON object")
    p.set_defaults(func=cmd_fidelity)


def cmd_fidelity(ns: argparse.Namespace) -> int:
    """``mc fidelity``: re-fly, store, print the paired analysis.

    Parameters
    ----------
    ns : argparse.Namespace
        The parsed options (see ``mc fidelity --help``).

    Returns
    -------
    int
        0 when every chosen run was flown and judged (also when verdicts changed: that is the result), 1 when
        some failing run could not be judged.
    """
    from mc.analysis.check import check
    from mc.campaign.api import spec_from_manifest
    from mc.campaign.reflight import choose_sample, refly_fidelity
    from mc.campaign.rerun import parse_case_sets

    from .compile_note import announce_compile

    man, spec = spec_from_manifest(ns.campaign)
    sets = parse_case_sets(ns.sets, spec.base)  # a bad field or value: one line, exit 2, nothing flown
    if ns.jobs == 0 or ns.jobs < -1:
        raise InputError(f"--jobs: expected a positive number of workers or -1 (all cores), got {ns.jobs}")
    res = check(ns.campaign, ns.requirements, print_table=False, allow_incomplete=True)
    failing = sorted(int(i) for i in res.overall.failed_run_ids)
    ids = [int(i) for i in res.margins["run_id"]] if res.margins is not None else []
    passing_all = sorted(set(ids) - set(failing))
    seed = ns.seed if ns.seed is not None else int(man.get("seed") or 0)
    passing = choose_sample(passing_all, ns.passing, seed)
    label = ", ".join(f"{k}={v!r}" for k, v in sets.items())
    print(
        f"{ns.campaign}: re-flying {len(failing)} failing and {len(passing)} of {len(passing_all)} passing runs "
        f"with {label} (seed {seed}, jobs {ns.jobs})",
        file=sys.stderr,
    )
    announce_compile()
    refly_fidelity(
        ns.campaign,
        {"failing": failing, "passing": passing},
        sets,
        jobs=ns.jobs,
        info={"seed": seed, "n_passing": len(passing_all), "requirements": str(res.requirements)},
        log=lambda m: print(f"[mc fidelity] {m}", file=sys.stderr),
    )
    fid = check(ns.campaign, ns.requirements, print_table=False, allow_incomplete=True).fidelity
    if ns.json:
        print(json.dumps(fid.to_dict(), indent=1))
    else:
        print(format_fidelity(fid))
    return 1 if fid.not_reflown else 0


def _pp(x: float) -> str:
    return f"{100 * x:+.3g} %" if math.isfinite(x) else "n/a"


def format_fidelity(fid) -> str:
    """The analysis as text: the 2x2 table, the tests, the changes and the runs whose verdict changed."""
    t, m, d = fid.table, fid.mcnemar, fid.difference
    lines = [
        fid.text(),
        f"  re-flown: {len(fid.failing_ids)} failing (all), {len(fid.passing_ids)} of {fid.n_passing} passing, "
        f"each as it is (before: the reference, this code) and with the change (after); {fid.wall_s:.1f} s"
        if fid.wall_s is not None
        else "",
        "                 after FAIL  after PASS",
        f"  before FAIL   {t['fail_fail']:10d}  {t['fail_pass']:10d}",
        f"  before PASS   {t['pass_fail']:10d}  {t['pass_pass']:10d}",
        f"  McNemar exact on the discordant pairs ({m['fail_b_only']} fail only after, {m['fail_a_only']} only "
        f"before): two-sided p = {m['p_two_sided']:.3g}, more failures after p = {m['p_b_worse']:.3g}",
        f"  paired difference p_after - p_before = {_pp(d['estimate'])}, {d['confidence']:.0%} interval "
        f"[{_pp(d['interval'][0])}, {_pp(d['interval'][1])}] ({d['method']})",
    ]
    if fid.not_reproduced:
        lines.append(
            f"  {len(fid.not_reproduced)} stored verdicts not reproduced by this code's reference re-flight (runs "
            f"{', '.join(map(str, fid.not_reproduced[:MAX_FLIPS_SHOWN]))}): 'before' is the reference re-flight"
        )
    if "p_no_change" in d:
        lines.append(f"  exact test of no change for this campaign (hypergeometric): p = {d['p_no_change']:.3g}")
    lines.append("  change after - before (runs completed both times): median [min, max]")
    for c in fid.changes:
        lines.append(
            f"    {c['output']:<16} {c['median_diff']:+.4g} [{c['min_diff']:+.4g}, {c['max_diff']:+.4g}] {c['unit']}"
            f"  (n {c['n']}; median {c['median_before']:.5g} -> {c['median_after']:.5g})"
        )
    flips = [r for r in fid.per_run if r["before"] != r["after"]]
    for r in flips[:MAX_FLIPS_SHOWN]:
        lines.append(f"  run {r['run_id']}: {r['before']} -> {r['after']} {','.join(r['failed_after'])}".rstrip())
    if len(flips) > MAX_FLIPS_SHOWN:
        lines.append(f"  ... {len(flips) - MAX_FLIPS_SHOWN} more runs changed verdict (--json lists every run)")
    return "\n".join(x for x in lines if x)
