"""Step trace of stick-slip runs: what a reel stick-slip cycle costs the integrator, and how regular it is
(the figures behind docs/MODEL.md "Micro-steps" and "Recurring events").

    .venv/bin/python benchmarks/switch_trace.py                   # nominal, paper_table, 4 default runs
    .venv/bin/python benchmarks/switch_trace.py --runs 0,3 --micro off --anticipate off

Each run is integrated as run_case integrates it (mc.model.simulate._simulate's arguments), with
integrate(..., trace=...) recording every accepted step (mc.core.dopri5 TR_* columns).  Printed per run:
steps, RHS evaluations, located events; micro-steps and the quantiles of their Euler error estimates;
the steps that end at a tether's slack switch (a taut/slack event followed by a micro-step) and how many
of those were re-taken; the per-tether taut -> slack interval and its cycle-to-cycle change.  Nothing
is asserted.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

import mc.model.simulate as sim  # noqa: E402
from mc.campaign import case_for_run, load_spec, sample  # noqa: E402
from checkout_compat import Record, integrate  # noqa: E402
from mc.core import dopri5 as dp, geocentric as g, models  # noqa: E402
from mc.model.case import load_case  # noqa: E402
from mc.model.geosetup import build_setup  # noqa: E402


def traced(case, program, micro=True, anticipate=True, max_steps=1_000_000):
    """(integrate's result tuple, trace rows of the accepted steps) of one run."""
    setup = build_setup(case, program)
    y_out = np.empty((setup.t_out.size, g.N_STATE))
    stats = np.zeros(g.ext_stats_size(setup.t_out.size))
    g.init_stats(stats)
    trace = np.full((max_steps, dp.N_TRACE), np.nan)
    res = integrate(
        models.MODEL_GEOCENTRIC,
        setup.y0,
        setup.modes0.copy(),
        setup.params,
        0.0,
        case.t_end_s,
        dp.controls(
            case.rtol,
            setup.atol,
            max_rhs=case.max_rhs_evals,
            max_events=case.max_events,
            anticipate=anticipate,
            micro=micro,
        ),
        Record(np.array([case.t_e_s]), setup.t_out, y_out, stats, trace),
    )
    return res, trace[: min(int(res[2]), max_steps)]


def summarize(label, res, tr) -> None:
    ev = tr[:, dp.TR_EVENT].astype(int)
    flags = tr[:, dp.TR_FLAGS].astype(int)
    micro = (flags & int(dp.TRF_MICRO)) != 0
    retaken = (flags & int(dp.TRF_RETAKEN)) != 0
    print(f"{label}: status {res[0]}, steps {res[2]}, rejected {res[3]}, RHS {res[4]}, events {res[5]}")
    if micro.any():
        q = np.quantile(tr[micro, dp.TR_ERR], [0.5, 0.99, 1.0])
        print(
            f"   micro-steps {micro.sum()}: Euler error estimate median {q[0]:.2g}, 99th pct {q[1]:.2g}, "
            f"max {q[2]:.2g}; their h / controller's proposal max {np.max(tr[micro, dp.TR_H] / tr[micro, dp.TR_H_CTRL]):.2g}"
        )
    taut = (ev >= 0) & (ev < 3)
    slack = taut & ~micro & np.r_[micro[1:], False]  # a taut/slack switch followed by a micro-step
    print(
        f"   steps ending at a slack switch (followed by a micro-step) {slack.sum()}, re-taken "
        f"{(slack & retaken).sum()}; all re-taken steps {retaken.sum()}; anticipated steps "
        f"{((flags & int(dp.TRF_ANTICIPATED)) != 0).sum()}"
    )
    t = tr[:, dp.TR_T]
    for k in range(3):
        i_taut = np.flatnonzero((ev == k) & micro)  # the taut switch, at the end of a micro-step
        i_slack = np.flatnonzero((ev == k) & ~micro)
        if len(i_taut) < 3 or len(i_slack) == 0:
            continue
        nxt = np.searchsorted(i_slack, i_taut)
        ok = nxt < len(i_slack)
        dur = t[i_slack[nxt[ok]]] - t[i_taut[ok]]
        rel = np.abs(np.diff(dur)) / dur[1:]
        print(
            f"   tether {k + 1}: {len(dur)} cycles, taut -> slack median {np.median(dur):.4g} s, change from "
            f"cycle to cycle median {np.median(rel):.2%}, 90th pct {np.quantile(rel, 0.9):.2%}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--runs", default="0,3,7,11", help="runs of dispersions/default.toml (of its 24-run sample, seed --seed)"
    )
    ap.add_argument("--seed", type=int, default=99)
    ap.add_argument("--micro", choices=("on", "off"), default="on")
    ap.add_argument("--anticipate", choices=("on", "off"), default="on")
    a = ap.parse_args(argv)
    kw = dict(micro=a.micro == "on", anticipate=a.anticipate == "on")
    for name in ("nominal", "paper_table"):
        case = load_case(name)
        summarize(name, *traced(case, sim.nominal_program_for(case), **kw))
    spec = load_spec(str(ROOT / "dispersions" / "default.toml"))
    ids = [int(s) for s in a.runs.split(",") if s]
    df = sample(spec, a.seed, max(24, max(ids) + 1))  # the 24-run sample of bench_simulate --acceptance
    program = sim.nominal_program_for(spec.base)
    for i in ids:
        summarize(f"default.toml run {i} (seed {a.seed})", *traced(case_for_run(spec, df.iloc[i]), program, **kw))
    return 0


if __name__ == "__main__":
    sys.exit(main())
