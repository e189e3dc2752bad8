"""Where no_slack's margin is measured: since separation (t > 0) or after deployment (t >= t_settle).

docs/MODEL.md D23.  For each campaign, the no_slack margin and the limit state g of the requirements as they
were (``tension_min_N`` / 0.3 N: the least tension since separation) and as they are (``tension_min_after_deploy_N``
/ 0.3 N: the least tension where the criterion, ``slack_events_after_deploy == 0``, applies).  It prints per
campaign: the runs failing no_slack and overall under each, whether the two failing sets are the same run ids
(the pass/fail decisions must not move), how many passing runs sit on the flat spot (margin +2.2e-308, the
smallest float), the smallest no_slack margin and g among the passing runs, and the binding criterion.

A campaign flown before an output existed lacks its column: a margin term that reads a missing column is left
out of that file's margins (named in the output), and "before" is not available when ``tension_min_N`` is
missing.  The criteria themselves read only columns every campaign has.

    python studies/no_slack_margin.py RUNS_DIR [RUNS_DIR ...] [--before OLD.toml] [--after NEW.toml]
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def old_requirements_text() -> str:
    """pipelines/requirements.toml as it was before D23 (the newest revision with the tension_min_N margin), from git."""
    out = subprocess.run(
        [
            "git",
            "-C",
            str(ROOT),
            "log",
            "--format=%H",
            "-S",
            'column = "tension_min_N"',
            "--",
            "pipelines/requirements.toml",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    for rev in ("HEAD", out[0] + "^") if out else ("HEAD",):  # HEAD (D23 not committed yet), else before D23
        text = subprocess.run(
            ["git", "-C", str(ROOT), "show", f"{rev}:pipelines/requirements.toml"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        if 'column = "tension_min_N"' in text:
            return text
    raise SystemExit("no revision of pipelines/requirements.toml with the tension_min_N margin: give --before")


def usable(reqs, summary):
    """reqs without the margin terms whose columns the summary lacks, and the names of those left out."""
    dropped, crit = [], []
    for c in reqs.criteria:
        keep = tuple(t for t in c.terms if all(col in summary for col in t.columns))
        dropped += [f"{c.name}:{col}" for t in c.terms if t not in keep for col in t.columns if col not in summary]
        crit.append(dataclasses.replace(c, terms=keep) if c.terms else c)
    return dataclasses.replace(reqs, criteria=tuple(crit)), dropped


def describe(name, reqs, summary):
    from mc.analysis.limit_state import limit_state
    from mc.analysis.requirements import TINY

    reqs, dropped = usable(reqs, summary)
    ls = limit_state(summary, reqs)
    ns = ls.margins["no_slack"].to_numpy()
    ok = ~ls.failed
    fail_ns = ~reqs.criterion("no_slack").passes(summary)
    worst = ls.margins.loc[ok, [c.name for c in reqs.criteria if c.graded]].min()
    binding = worst.idxmin() if len(worst) else "-"
    line = (
        f"  {name:6s} no_slack fails {int(fail_ns.sum()):3d}  overall fails {int(ls.failed.sum()):3d}  "
        f"passing on the flat spot (no_slack = +TINY) {int((ok & (ns == TINY)).sum()):4d} of {int(ok.sum())}  "
        f"smallest no_slack among passing {np.nanmin(ns[ok]):.4g}  smallest g among passing {ls.g[ok].min():.4g}  "
        f"binding {binding} ({worst.min():+.4g})  n_disagree {ls.n_disagree}"
    )
    if dropped:
        line += f"  [terms left out, column missing: {', '.join(dropped)}]"
    print(line)
    return set(ls.run_id[ls.failed].tolist()), set(ls.run_id[fail_ns].tolist())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaigns", nargs="+")
    ap.add_argument("--before", help="requirements before D23 (default: from git)")
    ap.add_argument("--after", default=str(ROOT / "pipelines" / "requirements.toml"))
    a = ap.parse_args(argv)

    from mc import open_campaign
    from mc.analysis.requirements import for_campaign, load_requirements

    with tempfile.TemporaryDirectory() as tmp:
        before = a.before
        if before is None:
            before = str(Path(tmp) / "requirements_before_d23.toml")
            Path(before).write_text(old_requirements_text())
        old, new = load_requirements(before), load_requirements(a.after)
    for d in a.campaigns:
        camp = open_campaign(d)
        s = camp.summary
        m = camp.manifest
        print(f"{d}: base {m['base_case']['name']}, {len(s)} runs, {m['design']}, seed {m['seed']}")
        fa, na = describe("after", for_campaign(new, camp), s)
        if "tension_min_N" in s:
            fb, nb = describe("before", for_campaign(old, camp), s)
            print(f"  same failing runs: overall {fa == fb}, no_slack {na == nb}")
        else:
            print("  before: not available (no tension_min_N column: flown before the output existed)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
