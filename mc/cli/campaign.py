"""CLI hook: ``mc run`` and ``mc rerun``.

The main CLI (mc/cli/__init__.py) calls :func:`add_cli` on its subparsers; each subcommand sets
``func`` (and ``handler``) to a function taking the argparse namespace and returning the exit
code.  :func:`main` is a standalone entry (tests).

Exit codes: 0 done (failed runs are data, not errors), 1 rerun differs / runner raised,
2 bad spec or options (one line on stderr, nothing written), 130 interrupted (finished chunks kept).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import traceback
from pathlib import Path

from mc.errors import McError
from mc.paths import check_output_file, write_atomic_with

__all__ = ["add_cli", "cmd_run", "cmd_rerun", "main"]


def add_cli(subparsers) -> None:
    from ..campaign.sampling import DESIGNS
    p = subparsers.add_parser(
        "run", help="run a Monte Carlo campaign from a dispersion spec",
        description="Run (or resume) a Monte Carlo campaign; writes OUT/manifest.json, OUT/summary/*.parquet, "
                    "OUT/histories/*.parquet.  Re-running the same command resumes: complete chunks are kept.")
    p.add_argument("spec", help="dispersion spec (dispersions/*.toml)")
    p.add_argument("-n", "--n", type=int, required=True,
                   help="number of runs (saltelli: base samples N, a power of 2; runs = N*(2G+2) or N*(G+2))")
    p.add_argument("--out", required=True, help="campaign directory, e.g. runs/NAME")
    p.add_argument("--seed", type=int, default=None, help="campaign seed (default: the spec's, else 0)")
    p.add_argument("--design", choices=DESIGNS, default=None, help="sampling design (default: the spec's, else random)")
    p.add_argument("--jobs", type=int, default=1, help="parallel workers (-1: all cores; default 1)")
    p.add_argument("--backend", choices=("loky", "threads", "dask"), default="loky",
                   help="loky processes, threads (nogil simulator), or dask (LocalCluster of --jobs workers)")
    p.add_argument("--scheduler", default=None, help="dask scheduler address tcp://host:port (implies --backend dask)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", dest="resume", action="store_true", default=True,
                   help="continue an existing identical campaign (the default)")
    g.add_argument("--no-resume", dest="resume", action="store_false",
                   help="refuse to touch an existing campaign")
    p.add_argument("--chunk-size", type=int, default=None, help="runs per chunk (default: min(50, max(5, ceil(runs/32))))")
    p.add_argument("--history", default="all",
                   help="keep time histories of: all | none | failed | first:K | ids:i,j,k (join with '+')")
    p.add_argument("--run-budget", type=float, default=None, metavar="S",
                   help="per-run wall-clock budget in s; a run over it is a failed row (status 102)")
    p.add_argument("--base", default=None, help="override the spec's base case (built-in name or case file)")
    p.add_argument("--progress", choices=("auto", "tqdm", "log", "none"), default="auto",
                   help="progress display (auto: a bar on a TTY, log lines otherwise)")
    p.set_defaults(func=cmd_run, handler=cmd_run)

    r = subparsers.add_parser(
        "rerun", help="reproduce one run of a campaign from its manifest",
        description="Re-run run i of a campaign from its manifest (spec text, seed, N, design) and compare the "
                    "result with the stored row.")
    r.add_argument("campaign", help="campaign directory (runs/NAME)")
    r.add_argument("--run", type=int, required=True, help="run id")
    r.add_argument("--out", default=None, help="write the run's time history to this parquet file")
    r.add_argument("--json", action="store_true", help="print inputs, stored and reproduced outputs as JSON")
    r.set_defaults(func=cmd_rerun, handler=cmd_rerun)


def cmd_run(ns: argparse.Namespace) -> int:
    from ..campaign.api import run_campaign
    try:
        res = run_campaign(ns.spec, ns.n, ns.out, seed=ns.seed, design=ns.design, jobs=ns.jobs, backend=ns.backend,
                           scheduler=ns.scheduler, resume=ns.resume, chunk_size=ns.chunk_size, history=ns.history,
                           progress=None if ns.progress == "auto" else ns.progress,
                           run_budget_s=ns.run_budget, base=ns.base)
    except McError as exc:
        print(str(exc).splitlines()[0], file=sys.stderr)
        return 2
    if res.interrupted:
        return 130
    print(f"{res.out_dir}: {res.n_done}/{res.n_runs} runs, {res.n_failed} failed "
          f"({res.chunks_run} chunks run, {res.chunks_skipped} kept) in {res.wall_s:.1f} s")
    return 0


def _jsonable(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else (1e308 * 10 if v > 0 else -1e308 * 10)
    if hasattr(v, "item"):
        return _jsonable(v.item())
    return v


def cmd_rerun(ns: argparse.Namespace) -> int:
    from ..campaign.api import compare_rerun, rerun
    from ..campaign.execute import _history_arrays
    if ns.out:
        check_output_file(ns.out)   # before the run: a bad path must not cost a simulation
    try:
        row, out = rerun(ns.campaign, ns.run, full=bool(ns.out))
    except McError as exc:
        print(str(exc).splitlines()[0], file=sys.stderr)
        return 2
    except Exception:  # noqa: BLE001 - the runner raised: show the whole traceback, it is a debugging tool
        traceback.print_exc()
        return 1
    stored = "status" in row
    diffs = compare_rerun(row, out) if stored else []
    summ = {k: _jsonable(v) for k, v in (getattr(out, "summary", {}) or {}).items()}
    if ns.out:
        import numpy as np
        import pandas as pd
        full = getattr(out, "full", None)
        if full:      # the simulator's full time history: every state and derived channel, SI units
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
        table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                               b"tether_mc.units": json.dumps(units).encode()})
        write_atomic_with(ns.out, lambda tmp: pq.write_table(table, tmp))
    if ns.json:
        print(json.dumps({"run_id": ns.run, "row": {k: _jsonable(v) for k, v in row.items()},
                          "rerun_summary": summ, "stored": stored, "identical": stored and not diffs,
                          "differs": diffs}, indent=1, default=str))
    else:
        print(f"run {ns.run} of {ns.campaign}: status {summ.get('status')} {summ.get('fail_reason') or ''}".rstrip())
        keys = [k for k in summ if k != "case_json"]
        for k in keys:
            mark = "  DIFFERS (stored %r)" % row.get(k) if k in diffs else ""
            print(f"  {k:28s} {summ[k]!r}{mark}")
        if not stored:
            print("  (no stored row: the run's chunk is not complete)")
        else:
            print("  reproduced bit for bit" if not diffs else f"  {len(diffs)} output(s) differ from the stored row")
    return 1 if diffs else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mc")
    sub = ap.add_subparsers(dest="command", required=True)
    add_cli(sub)
    ns = ap.parse_args(argv)
    return ns.func(ns)
