"""Table-driven bad-input suite: every row is a command, its exit code, a fragment of its one-line
message, and a check that nothing was written or changed (the whole working folder is hashed before
and after, and the output path is stat'ed).  Rows cover every finding of the reliability review and
the validation rules of cases, specs, requirements, pipelines and command-line options.  The
commands run in-process (``mc.cli.main``) to keep the suite quick.

A final check traces which ``raise`` statements of the validation modules the rows reached, and
fails when a rule has no row (except the few listed in UNREACHABLE_FROM_THE_CLI, with the reason).
"""

from __future__ import annotations

import hashlib
import os
import re
import stat
import sys
from pathlib import Path

import pytest

from mc.campaign import run_campaign
from mc.campaign.fake import FakeRunner
from mc.cli import main
from mc.paths import OwnedDir

SPEC_OK = 'base = "nominal"\n[params]\nt_e_s = { dist = "uniform", half_width = 1 }\n'
PIPE_OK = (
    '[run]\nspec = "spec.toml"\nn = 4\nout = "c"\n[report]\ncampaign = "c"\nout = "r"\n'
    '[check]\ncampaign = "c"\nmax_failure_rate = 0.5\n'
)
BIN = bytes(range(256)) * 4
SWEEP_RANGE = (
    'dispersions = "s.toml"\nn = 4\n[design]\nkind = "{kind}"\nn_points = {n}\n'
    "[design.params.T_min_N]\nlow = 0.1\nhigh = 0.3\n"
)
SWEEP_GRID = (
    'dispersions = "s.toml"\nn = 4\n[design]\n[design.params.T_min_N]\nvalues = {a}\n'
    "[design.params.w_g_kgps]\nvalues = {b}\n"
)
SWEEP_OK = 'dispersions = "s.toml"\nn = 4\n[design]\n[design.params.T_min_N]\nvalues = [0.1, 0.2]\n'


def spec(params: str = 't_e_s = { dist = "uniform", half_width = 1 }', top: str = "") -> str:
    return f'base = "nominal"\n{top}\n[params]\n{params}\n'


def req(check: str = "", extra: str = "") -> str:
    body = check if check else 'column = "status"\nop = "=="\nvalue = 0\nreason = "r"'
    return f'{extra}\n[[check]]\nname = "c1"\n{body}\n'


RUN = ["run", "s.toml", "-n", "4", "--out", "out"]  # s.toml is the row's spec file
CHECK = ["check", "../../camp", "--requirements", "r.toml"]
PIPE = ["pipeline", "p.toml"]

# (id, files written before the command, argv, exit code, fragment of the one-line message)
ROWS = [
    # --- findings of the review: destroyed files, tracebacks, unbounded work, noise ----------------
    ("nominal-out-fifo", {"fifo": "FIFO"}, ["nominal", "--out", "fifo"], 2, "exists and is a FIFO"),
    ("nominal-out-device", {}, ["nominal", "--out", "/dev/null"], 2, "exists and is a device"),
    ("nominal-out-directory", {"d/keep": "x"}, ["nominal", "--out", "d"], 2, "exists and is a directory"),
    ("nominal-out-below-file", {"f": "x"}, ["nominal", "--out", "f/x.parquet"], 2, "is a file, not a directory"),
    ("simulate-out-below-file", {"f": "x"}, ["simulate", "--out", "f/x.parquet"], 2, "is a file, not a directory"),
    ("simulate-out-fifo", {"fifo": "FIFO"}, ["simulate", "--out", "fifo"], 2, "exists and is a FIFO"),
    (
        "rerun-out-below-file",
        {"f": "x"},
        ["rerun", "../../camp", "--run", "0", "--out", "f/x.parquet"],
        2,
        "is a file, not a directory",
    ),
    (
        "rerun-out-directory",
        {"d/keep": "x"},
        ["rerun", "../../camp", "--run", "0", "--out", "d"],
        2,
        "exists and is a directory",
    ),
    (
        "run-out-below-file",
        {"f": "x", "s.toml": SPEC_OK},
        ["run", "s.toml", "-n", "4", "--out", "f/c"],
        2,
        "is a file, not a directory",
    ),
    (
        "run-out-is-file",
        {"f": "x", "s.toml": SPEC_OK},
        ["run", "s.toml", "-n", "4", "--out", "f"],
        2,
        "not a directory",
    ),
    (
        "run-out-foreign-folder",
        {"d/keep": "x", "s.toml": SPEC_OK},
        ["run", "s.toml", "-n", "4", "--out", "d"],
        2,
        "exists and is not a campaign",
    ),
    ("report-out-is-file", {"f": "x"}, ["report", "../../camp", "--out", "f"], 2, "not a directory"),
    ("report-out-below-file", {"f": "x"}, ["report", "../../camp", "--out", "f/rep"], 2, "not a directory"),
    (
        "report-out-foreign-png",
        {"rep/mine.png": "x"},
        ["report", "../../camp", "--out", "rep"],
        2,
        "did not write (e.g. mine.png)",
    ),
    (
        "report-fails-old-report-intact",
        {"OLDREPORT": "rep"},
        ["report", "../../camp", "--out", "rep", "--requirements", "missing.toml"],
        2,
        "requirements file not found",
    ),
    (
        "report-fails-no-empty-folder",
        {},
        ["report", "../../camp", "--out", "new/rep", "--requirements", "x.toml"],
        2,
        "requirements file not found",
    ),
    (
        "run-n-1e9",
        {"s.toml": SPEC_OK},
        ["run", "s.toml", "-n", "1000000000", "--out", "out"],
        2,
        "exceed the limit of 10000000",
    ),
    (
        "run-scheduler-not-an-address",
        {"s.toml": SPEC_OK},
        RUN + ["--scheduler", "notanaddress"],
        2,
        "--scheduler: 'notanaddress': expected an address",
    ),
    (
        "run-scheduler-bad-port",
        {"s.toml": SPEC_OK},
        RUN + ["--scheduler", "tcp://host:99999"],
        2,
        "expected an address",
    ),
    ("run-spec-binary", {"s.toml": BIN}, RUN, 2, "not a text (UTF-8) file"),
    ("run-spec-nul", {"s.toml": 'base = "nominal"\x00\n'}, RUN, 2, "holds NUL bytes"),
    ("run-spec-directory", {"s.toml/x": "x"}, RUN, 2, "is a directory, not a regular file"),
    ("run-spec-missing", {}, RUN, 2, "s.toml: file not found"),
    ("case-binary", {"c.toml": BIN}, ["params", "--case", "c.toml"], 2, "not a text (UTF-8) file"),
    ("reqs-binary", {"r.toml": BIN}, CHECK, 2, "not a text (UTF-8) file"),
    ("pipeline-binary", {"p.toml": BIN}, PIPE, 2, "not a text (UTF-8) file"),
    (
        "nominal-thrust-1e6-bounded",
        {},
        ["nominal", "--set", "thrust_N=[1e6,1e6,1e6]", "--set", "nominal_max_rhs_evals=20000"],
        2,
        "nominal_max_rhs_evals) exhausted",
    ),
    (
        "simulate-L_d-0.3-bounded",
        {},
        ["simulate", "--set", "L_d_m=0.3", "--set", "nominal_max_rhs_evals=20000"],
        2,
        "nominal_max_rhs_evals) exhausted",
    ),
    (
        "simulate-thrust-out-checked-first",
        {"f": "x"},
        ["simulate", "--set", "thrust_N=[1e6,1e6,1e6]", "--out", "f/x.parquet"],
        2,
        "is a file, not a directory",
    ),
    # --- issue 20: shared clusters and folders, bounds before allocation, honest messages -----------
    (
        "nominal-out-foreign-file",
        {"notes.txt": "my notes"},
        ["nominal", "--out", "notes.txt"],
        2,
        "notes.txt: --out: exists and was not written by mc; refusing to replace it",
    ),
    (
        "simulate-out-foreign-file",
        {"notes.txt": "my notes"},
        ["simulate", "--out", "notes.txt"],
        2,
        "exists and was not written by mc",
    ),
    (
        "simulate-out-foreign-parquet",
        {"x.parquet": "PAR1 not ours PAR1"},
        ["simulate", "--out", "x.parquet"],
        2,
        "exists and was not written by mc",
    ),
    (
        "rerun-out-foreign-file",
        {"notes.txt": "my notes"},
        ["rerun", "../../camp", "--run", "0", "--out", "notes.txt"],
        2,
        "exists and was not written by mc",
    ),
    (
        "pipe-check-json-foreign",
        {"p.toml": PIPE_OK + 'json = "v.json"\n', "v.json": '{"mine": 1}'},
        PIPE,
        2,
        "check.json: exists and was not written by mc",
    ),
    (
        "nominal-t-end-1e12",
        {},
        ["nominal", "--set", "t_end_s=1e12"],
        2,
        "t_end_s = 1e+12 s gives a nominal program of 1e+13 rows (step 0.1 s) needing ~",
    ),
    ("simulate-t-end-1e12", {}, ["simulate", "--set", "t_end_s=1e12"], 2, "the limit is 1e+07 rows"),
    (
        "simulate-n-out-1e9",
        {},
        ["simulate", "--set", "n_out=1000000000"],
        2,
        "the output grid (n_out = 1000000000) has 1e+09 points needing ~",
    ),
    ("simulate-dt-out-tiny", {}, ["simulate", "--set", "dt_out_deploy_s=1e-9"], 2, "the output grid (t_end_s /"),
    (
        "run-spec-t-end-1e12",
        {
            "s.toml": spec(
                't_e_s = { dist = "uniform", half_width = 1 }\nt_end_s = { dist = "uniform", low = 3000, high = 1e12 }'
            )
        },
        RUN,
        2,
        "the drawn extremes (t_end_s = ",
    ),
    (
        "run-base-t-end-1e12",
        {"c.toml": 'base = "nominal"\nt_end_s = 1e12\n', "s.toml": SPEC_OK},
        RUN + ["--base", "c.toml"],
        2,
        "gives a nominal program of 1e+13 rows",
    ),
    (
        "run-spec-too-large",
        {"s.toml": SPEC_OK + ("# padding\n" * 120_000)},
        RUN,
        2,
        "spec is 1.1 MiB, the limit is 1 MiB",
    ),
    (
        "run-until-decided-bad-requirements",
        {"s.toml": SPEC_OK, "r.toml": req('column = "nope"\nop = "=="\nvalue = 0\nreason = "r"')},
        RUN + ["--until-decided", "--requirements", "r.toml"],
        2,
        "check 'c1': column 'nope' not in the campaign summary",
    ),
    (
        "run-until-decided-missing-requirements",
        {"s.toml": SPEC_OK},
        RUN + ["--until-decided", "--requirements", "none.toml"],
        2,
        "none.toml",
    ),
    (
        "run-resume-other-run-budget",
        {},
        ["run", "../../spec.toml", "-n", "8", "--out", "../../camp", "--seed", "3", "--resume", "--run-budget", "1000"],
        2,
        "--run-budget: the campaign was made with --run-budget rhs=100000000,events=",
    ),
    (
        "run-folder-locked",
        {"s.toml": SPEC_OK, "out": "LOCKED"},
        RUN + ["--resume"],
        2,
        "out: locked by another writer (pid ",
    ),
    (  # issue 29 B.4: a link named .mc-lock is refused, the user's file it points at left whole
        "run-lock-symlink-to-user-file",
        {"s.toml": SPEC_OK, "victim.txt": "precious", "out": "LINKED-LOCK:../victim.txt"},
        RUN + ["--resume"],
        2,
        "the campaign's lock is a symbolic link; remove it (rm out/.mc-lock)",
    ),
    (  # ... and a dangling one does not create its target outside the folder
        "run-lock-dangling-symlink",
        {"s.toml": SPEC_OK, "out": "LINKED-LOCK:../created-by-mc.txt"},
        RUN + ["--resume"],
        2,
        "the campaign's lock is a symbolic link",
    ),
    (
        "run-lock-fifo",
        {"s.toml": SPEC_OK, "out": "FIFO-LOCK"},
        RUN + ["--resume"],
        2,
        "out/.mc-lock: the campaign's lock is not a regular file",
    ),
    # --- issue 29 B.5/B.6: mc check and mc report verify what they read (checksums, manifest, side files) --
    (
        "check-swapped-summary-part",
        {"cc": "DAMAGED:swap-part", "r.toml": req()},
        ["check", "cc", "--requirements", "r.toml"],
        2,
        "chunk 1: summary/part-00001.parquet: sha256 checksum mismatch (corrupted); the data cannot be trusted; repair it: mc run ",
    ),
    (
        "check-flipped-footer-byte",
        {"cc": "DAMAGED:flip-footer", "r.toml": req()},
        ["check", "cc", "--requirements", "r.toml"],
        2,
        "chunk 0: summary/part-00000.parquet: sha256 checksum mismatch",
    ),
    (
        "check-other-campaigns-manifest",
        {"cc": "DAMAGED:swap-manifest", "r.toml": req()},
        ["check", "cc", "--requirements", "r.toml"],
        2,
        "differs from chunks/chunk-00000.json (another campaign's manifest?); the data cannot be trusted; restore the campaign's own manifest.json",
    ),
    (
        "report-swapped-summary-part",
        {"cc": "DAMAGED:swap-part", "r.toml": req()},
        ["report", "cc", "--out", "rep"],
        2,
        "chunk 1: summary/part-00001.parquet: sha256 checksum mismatch",
    ),
    (
        "report-flipped-footer-byte",
        {"cc": "DAMAGED:flip-footer", "r.toml": req()},
        ["report", "cc", "--out", "rep"],
        2,
        "sha256 checksum mismatch (corrupted); the data cannot be trusted; repair it: mc run ",
    ),
    (
        "report-other-campaigns-manifest",
        {"cc": "DAMAGED:swap-manifest", "r.toml": req()},
        ["report", "cc", "--out", "rep"],
        2,
        "(another campaign's manifest?)",
    ),
    (
        "report-truncated-history-part",
        {"cc": "DAMAGED:truncate-history", "r.toml": req()},
        ["report", "cc", "--out", "rep"],
        2,
        "chunk 1: histories/part-00001.parquet has 100 bytes",
    ),
    (
        "report-truncated-nominal",
        {"cc": "DAMAGED:truncate-nominal", "r.toml": req()},
        ["report", "cc", "--out", "rep"],
        2,
        "nominal.parquet has 100 bytes, the record says",
    ),
    (
        "check-empty-program",
        {"cc": "DAMAGED:empty-program", "r.toml": req()},
        ["check", "cc", "--requirements", "r.toml"],
        2,
        "program.parquet has 0 bytes, the record says 204 (truncated?)",
    ),
    # --- issue 29 B.7: a bad sweep input writes nothing (no sweep.json, no points/ to refuse the fix) ----
    (
        "sweep-history-bogus",
        {"s.toml": SPEC_OK, "sw.toml": SWEEP_OK.replace("n = 4", 'n = 4\nhistory = "bogus"')},
        ["sweep", "sw.toml", "--out", "out"],
        2,
        "mc sweep: error: sw.toml: history: 'bogus': expected all, none",
    ),
    (
        "sweep-n-huge",
        {"s.toml": SPEC_OK, "sw.toml": SWEEP_OK.replace("n = 4", "n = 1000000000000")},
        ["sweep", "sw.toml", "--out", "out"],
        2,
        "runs exceed the limit of 10000000 per campaign",
    ),
    # --- issue 29 C.9: the number of design points is bounded before any point is made ---------------------
    (
        "sweep-sobol-1e12-points",
        {"s.toml": SPEC_OK, "sw.toml": SWEEP_RANGE.format(kind="sobol", n=10**12)},
        ["sweep", "sw.toml", "--out", "out"],
        2,
        "design.n_points: the sobol has 1e+12 design points, more than the limit of 10000 per sweep",
    ),
    (
        "sweep-lhs-1e6-points",
        {"s.toml": SPEC_OK, "sw.toml": SWEEP_RANGE.format(kind="lhs", n=10**6)},
        ["sweep", "sw.toml", "--out", "out"],
        2,
        "the lhs has 1e+06 design points",
    ),
    (
        "sweep-grid-1000x1000",
        {"s.toml": SPEC_OK, "sw.toml": SWEEP_GRID.format(a=list(range(1, 1001)), b=list(range(1, 1001)))},
        ["sweep", "sw.toml", "--out", "out"],
        2,
        "design: the 1000 x 1000 grid has 1e+06 design points, more than the limit of 10000",
    ),
    # --- issue 29 C.10/C.11: tracebacks and accepted nonsense of the pipeline and mc report ------------------
    (
        "pipe-args-unknown-placeholder",
        {"p.toml": PIPE_OK, "spec.toml": SPEC_OK},
        PIPE + ["--set", 'run.args=["--seed","{nope}"]'],
        2,
        "run.args[1]: '{nope}': unknown placeholder {nope} (known: ",
    ),
    (
        "pipe-args-lone-brace",
        {"p.toml": PIPE_OK, "spec.toml": SPEC_OK},
        PIPE + ["--set", 'run.args=["{"]'],
        2,
        "run.args[0]: '{': Single '{' encountered in format string",
    ),
    (
        "pipe-check-baseline-margin",
        {"p.toml": PIPE_OK, "spec.toml": SPEC_OK},
        PIPE + ["--set", "check.baseline_margin=1.5"],
        2,
        "check.baseline_margin: must be in [0, 1), got 1.5",
    ),
    (
        "pipe-report-memory-nan",
        {"p.toml": PIPE_OK, "spec.toml": SPEC_OK},
        PIPE + ["--set", "report.memory_mb=nan"],
        2,
        "report.memory_mb: expected a finite number of MB > 0, got nan",
    ),
    (
        "pipe-report-n-boot-negative",
        {"p.toml": PIPE_OK, "spec.toml": SPEC_OK},
        PIPE + ["--set", "report.n_boot=-5"],
        2,
        "report.n_boot: must be > 0, got -5",
    ),
    (
        "report-memory-mb-nan",
        {},
        ["report", "../../camp", "--out", "rep", "--memory-mb", "nan"],
        2,
        "--memory-mb: expected a finite number of MB > 0, got 'nan'",
    ),
    (
        "report-memory-mb-0",
        {},
        ["report", "../../camp", "--out", "rep", "--memory-mb", "0"],
        2,
        "--memory-mb: expected a finite number of MB > 0, got '0'",
    ),
    (
        "report-n-boot-negative",
        {},
        ["report", "../../camp", "--out", "rep", "--n-boot", "-5"],
        2,
        "--n-boot: expected an integer >= 1, got '-5'",
    ),
    (
        "sweep-report-manifest-is-a-list",
        {"sd": "SWEEP:list"},
        ["sweep-report", "sd", "--out", "rep"],
        2,
        "mc sweep-report: error: sd/sweep.json: not a sweep manifest written by mc sweep (expected a JSON object",
    ),
    (
        "sweep-report-point-folder-deleted",
        {"sd": "SWEEP:no-point"},
        ["sweep-report", "sd", "--out", "rep"],
        2,
        "sd: point 2 (T_min_N=0.2) is complete in sweep.json, but its campaign cannot be read",
    ),
    (
        "run-scheduler-tls",
        {"s.toml": SPEC_OK},
        RUN + ["--backend", "dask", "--scheduler", "tls://127.0.0.1:45999"],
        2,
        "--scheduler: 'tls://127.0.0.1:45999': tls:// is not supported: it needs TLS certificates",
    ),
    (
        "run-scheduler-inproc",
        {"s.toml": SPEC_OK},
        RUN + ["--backend", "dask", "--scheduler", "inproc://foo"],
        2,
        "inproc:// is not supported: an in-process scheduler exists only inside the Python process that started it",
    ),
    (  # refused at once by a TCP probe, before anything is written (it took dask's 20 s connect timeout)
        "run-scheduler-refused",
        {"s.toml": SPEC_OK},
        RUN + ["--backend", "dask", "--scheduler", "tcp://127.0.0.1:9"],
        2,
        "--scheduler: cannot connect to tcp://127.0.0.1:9: Connection refused",
    ),
    (
        "simulate-t-end-below-grid-step",
        {},
        ["simulate", "--case", "nominal", "--set", "t_end_s=1e-9", "--set", "t_e_s=1e-10"],
        2,
        "t_end_s = 1e-09 s is shorter than the nominal program's grid step (0.1 s): nothing to deploy",
    ),
    ("run-error-prefix", {"s.toml": SPEC_OK}, RUN + ["--jobs", "0"], 2, "mc run: error: --jobs"),
    ("rerun-error-prefix", {}, ["rerun", "../../camp", "--run", "99"], 2, "mc rerun: error: "),
    (
        "pipe-fidelity-passing-negative",
        {"p.toml": PIPE_OK + '[fidelity]\ncampaign = "c"\nset = {rtol = 1e-9}\npassing = -1\n'},
        PIPE,
        2,
        "fidelity.passing: must be >= 0",
    ),
    (
        "pipe-fidelity-set-not-a-table",
        {"p.toml": PIPE_OK + '[fidelity]\ncampaign = "c"\nset = 8\n'},
        PIPE,
        2,
        "fidelity.set: expected a table of case fields",
    ),
    (
        "pipe-fidelity-before-run",
        {
            "p.toml": 'stages = ["fidelity", "run", "check"]\n'
            + PIPE_OK
            + '[fidelity]\ncampaign = "c"\nset = {rtol = 1e-9}\n'
        },
        PIPE,
        2,
        "'fidelity' re-flies the campaign's runs: it comes after 'run'",
    ),
    (
        "pipe-fidelity-enabled-not-a-stage",
        {"p.toml": PIPE_OK + '[fidelity]\nenabled = true\ncampaign = "c"\nset = {rtol = 1e-9}\n'},
        PIPE,
        2,
        "fidelity.enabled: true, but 'fidelity' is not in stages",
    ),
    (
        "pipe-stage-twice",
        {"p.toml": 'stages = ["run", "run", "check"]\n' + PIPE_OK},
        PIPE,
        2,
        "stages: 'run' is listed 2 times; each stage runs once",
    ),
    # --- command-line options ----------------------------------------------------------------------
    ("run-jobs-0", {"s.toml": SPEC_OK}, RUN + ["--jobs", "0"], 2, "--jobs: expected a positive integer"),
    ("run-chunk-size-0", {"s.toml": SPEC_OK}, RUN + ["--chunk-size", "0"], 2, "--chunk-size: expected a positive"),
    ("run-history-bad", {"s.toml": SPEC_OK}, RUN + ["--history", "first:x"], 2, "--history: 'first:x'"),
    ("run-history-negative-id", {"s.toml": SPEC_OK}, RUN + ["--history", "ids:-3"], 2, "--history"),
    ("run-history-list-bad", {"s.toml": SPEC_OK}, RUN + ["--history", "ids:"], 2, "--history"),
    ("run-run-budget-seconds", {"s.toml": SPEC_OK}, RUN + ["--run-budget", "seconds=3"], 2, "--run-budget"),
    ("run-run-budget-zero", {"s.toml": SPEC_OK}, RUN + ["--run-budget", "0"], 2, "--run-budget"),
    ("run-chunk-watchdog-negative", {"s.toml": SPEC_OK}, RUN + ["--chunk-watchdog", "-1"], 2, "--chunk-watchdog"),
    ("run-seed-negative", {"s.toml": SPEC_OK}, RUN + ["--seed", "-1"], 2, "seed: expected an integer >= 0"),
    ("run-n-0", {"s.toml": SPEC_OK}, ["run", "s.toml", "-n", "0", "--out", "out"], 2, "n: expected a run count >= 1"),
    ("run-n-not-int", {"s.toml": SPEC_OK}, ["run", "s.toml", "-n", "x", "--out", "out"], 2, "invalid int value"),
    ("run-design-bad", {"s.toml": SPEC_OK}, RUN + ["--design", "grid"], 2, "invalid choice"),
    (
        "run-saltelli-not-pow2",
        {"s.toml": SPEC_OK},
        ["run", "s.toml", "-n", "3", "--out", "out", "--design", "saltelli"],
        2,
        "power of 2",
    ),
    ("run-base-unknown", {"s.toml": SPEC_OK}, RUN + ["--base", "nosuchcase"], 2, "unknown case"),
    (
        "run-scheduler-with-threads",
        {"s.toml": SPEC_OK},
        RUN + ["--backend", "threads", "--scheduler", "tcp://h:1"],
        2,
        "needs --backend dask",
    ),
    (
        "run-no-resume-existing",
        {"s.toml": SPEC_OK},
        ["run", "s.toml", "-n", "4", "--out", "../../camp", "--no-resume"],
        2,
        "already holds a campaign",
    ),
    (
        "run-resume-other-seed",
        {},
        ["run", "../../spec.toml", "-n", "8", "--out", "../../camp", "--seed", "9", "--resume"],
        2,
        "seed: the campaign was made with --seed 3",
    ),
    (
        "run-resume-other-n",
        {},
        ["run", "../../spec.toml", "-n", "9", "--out", "../../camp", "--seed", "3", "--resume"],
        2,
        "n: the campaign was made with -n 8",
    ),
    (
        "run-resume-other-spec",
        {"s.toml": spec('t_e_s = { dist = "uniform", half_width = 2 }')},
        ["run", "s.toml", "-n", "8", "--out", "../../camp", "--seed", "3", "--chunk-size", "4", "--resume"],
        2,
        "differs from the campaign's spec",
    ),
    ("rerun-run-out-of-range", {}, ["rerun", "../../camp", "--run", "99"], 2, "expected a run id in 0..7"),
    ("rerun-not-a-campaign", {"d/x": "x"}, ["rerun", "d", "--run", "0"], 2, "not a campaign"),
    ("check-missing-campaign", {}, ["check", "nope"], 2, "campaign directory not found"),
    ("check-empty-campaign", {"e/x": "x"}, ["check", "e"], 2, "no manifest.json"),
    ("check-bad-manifest", {"m/manifest.json": "{not json"}, ["check", "m"], 2, "unreadable manifest"),
    (
        "check-rate-out-of-range",
        {},
        ["check", "../../camp", "--max-failure-rate", "2"],
        2,
        "expected a number in (0, 1)",
    ),
    ("check-confidence-bad", {}, ["check", "../../camp", "--confidence", "x"], 2, "expected a number in (0, 1)"),
    ("report-missing-campaign", {}, ["report", "nope", "--out", "rep"], 2, "campaign directory not found"),
    ("sensitivity-missing", {}, ["sensitivity", "nope"], 2, "campaign directory not found"),
    ("unknown-command", {}, ["frobnicate"], 2, "invalid choice"),
    # --- cases (mc params validates the case) ------------------------------------------------------
    ("case-unknown-builtin", {}, ["params", "--case", "nosuch"], 2, "nosuch: unknown case (built-in:"),
    ("case-file-missing", {}, ["params", "--case", "missing.toml"], 2, "missing.toml: file not found"),
    ("case-invalid-toml", {"c.toml": "x = = 1"}, ["params", "--case", "c.toml"], 2, "c.toml: invalid TOML"),
    ("case-base-not-string", {"c.toml": "base = 3"}, ["params", "--case", "c.toml"], 2, "base: expected a case name"),
    ("case-unknown-key", {"c.toml": "frobs = 1"}, ["params", "--case", "c.toml"], 2, "frobs: unknown parameter"),
    ("case-set-no-equals", {}, ["params", "--set", "t_e_s"], 2, "--set t_e_s: expected key=value"),
    ("case-set-unknown", {}, ["params", "--set", "frobs=1"], 2, "--set: frobs: unknown parameter"),
    ("case-not-a-number", {}, ["params", "--set", "t_e_s=abc"], 2, "t_e_s: expected a number, got 'abc'"),
    ("case-bool-for-number", {}, ["params", "--set", "t_e_s=true"], 2, "t_e_s: expected a number"),
    ("case-not-finite", {}, ["params", "--set", "t_e_s=nan"], 2, "t_e_s: must be finite"),
    ("case-not-positive", {}, ["params", "--set", "L_d_m=-1"], 2, "L_d_m: must be > 0 (m)"),
    ("case-negative", {}, ["params", "--set", "inertia_asym=[0,-0.1,0]"], 2, "inertia_asym[1]: must be >= 0"),
    ("case-string-expected", {}, ["params", "--set", "program_case=3"], 2, "program_case: expected a string"),
    ("case-int-expected", {}, ["params", "--set", "n_out=2.5"], 2, "n_out: expected an integer"),
    ("case-int-negative", {}, ["params", "--set", "n_out=-2"], 2, "n_out: must be >= 0"),
    ("case-int-not-positive", {}, ["params", "--set", "max_rhs_evals=0"], 2, "max_rhs_evals: must be > 0"),
    ("case-vector-length", {}, ["params", "--set", "masses_kg=[1,2]"], 2, "masses_kg: expected a list of 3 numbers"),
    ("case-matrix-shape", {}, ["params", "--set", "cm_offset_dir=[1,2,3]"], 2, "expected 3 lists of 3 numbers"),
    (
        "case-zero-direction",
        {},
        ["params", "--set", "cm_offset_dir=[[0,0,0],[0,1,0],[0,1,0]]"],
        2,
        "cm_offset_dir[0]: direction must be non-zero",
    ),
    (
        "case-bool-expected",
        {},
        ["params", "--set", "sep_impulse_at_attachment=3"],
        2,
        "sep_impulse_at_attachment: expected true or false",
    ),
    (
        "case-legacy-brake-key",
        {},
        ["params", "--set", "brake_only_force=true"],
        2,
        "brake_only_force: replaced by the reel force limits",
    ),
    ("case-l0-above-Ld", {}, ["params", "--set", "l0_m=600"], 2, "l0_m: initial tether length must be below L_d_m"),
    ("case-te-after-tend", {}, ["params", "--set", "t_e_s=3000"], 2, "t_e_s: cut-off time must precede t_end_s"),
    ("case-n-out-1", {}, ["params", "--set", "n_out=1"], 2, "n_out: need 0 (two-step grid) or at least 2"),
    ("case-reel-limits", {}, ["params", "--set", "U_min_N=5", "--set", "U_max_N=1"], 2, "U_min_N: reel force limits"),
    ("case-inertia-asym-2", {}, ["params", "--set", "inertia_asym=[2,0,0]"], 2, "inertia_asym[0]: must be < 2"),
    ("case-dD-0.5", {}, ["params", "--set", "dD_over_D=[0.5,0,0]"], 2, "dD_over_D[0]: centre of mass"),
    # --- dispersion specs (mc run validates the spec before anything is written) -------------------
    ("spec-invalid-toml", {"s.toml": "base = "}, RUN, 2, "s.toml: invalid TOML"),
    ("spec-unknown-top-key", {"s.toml": 'base = "nominal"\nfrobs = 1\n'}, RUN, 2, "frobs: unknown key"),
    (
        "spec-no-base",
        {"s.toml": '[params]\nt_e_s = { dist = "uniform", half_width = 1 }\n'},
        RUN,
        2,
        "base: expected the name of a built-in case",
    ),
    ("spec-base-unknown", {"s.toml": 'base = "nosuch"\n'}, RUN, 2, "base: nosuch: unknown case"),
    ("spec-design-bad", {"s.toml": spec(top='design = "grid"')}, RUN, 2, "design: expected one of"),
    ("spec-seed-bad", {"s.toml": spec(top="seed = -4")}, RUN, 2, "seed: expected an integer >= 0"),
    ("spec-description-bad", {"s.toml": spec(top="description = 3")}, RUN, 2, "description: expected a string"),
    ("spec-second-order-bad", {"s.toml": spec(top='second_order = "yes"')}, RUN, 2, "second_order: expected true"),
    ("spec-params-not-table", {"s.toml": 'base = "nominal"\nparams = 3\n'}, RUN, 2, "params: expected tables"),
    (
        "spec-params-name",
        {"s.toml": spec('name = { dist = "fixed", value = "x" }')},
        RUN,
        2,
        "params.name: the case name is set per run",
    ),
    (
        "spec-param-unknown",
        {"s.toml": spec('frobs = { dist = "fixed", value = 1 }')},
        RUN,
        2,
        "params.frobs: unknown parameter",
    ),
    (
        "spec-param-program-only",
        {"s.toml": spec('p_kgps2 = { dist = "normal", sigma_rel = 0.1 }')},
        RUN,
        2,
        "parameter of the nominal program only",
    ),
    ("spec-param-not-table", {"s.toml": spec("t_e_s = 3")}, RUN, 2, "expected a table with a dist key"),
    ("spec-dist-missing", {"s.toml": spec("t_e_s = { sigma = 1 }")}, RUN, 2, "t_e_s.dist: missing"),
    ("spec-dist-unknown", {"s.toml": spec('t_e_s = { dist = "cauchy" }')}, RUN, 2, "unknown distribution 'cauchy'"),
    (
        "spec-dist-on-int",
        {"s.toml": spec('n_out = { dist = "normal", sigma = 1 }')},
        RUN,
        2,
        'only dist = "fixed" is allowed',
    ),
    (
        "spec-unknown-dist-key",
        {"s.toml": spec('t_e_s = { dist = "normal", sigma = 1, frobs = 2 }')},
        RUN,
        2,
        "t_e_s.frobs: unknown key",
    ),
    ("spec-fixed-no-value", {"s.toml": spec('t_e_s = { dist = "fixed" }')}, RUN, 2, "fixed needs a value"),
    (
        "spec-normal-two-sigmas",
        {"s.toml": spec('t_e_s = { dist = "normal", sigma = 1, sigma_rel = 0.1 }')},
        RUN,
        2,
        "normal needs exactly one of",
    ),
    ("spec-sigma-negative", {"s.toml": spec('t_e_s = { dist = "normal", sigma = -1 }')}, RUN, 2, "sigma must be >= 0"),
    (
        "spec-sigma-rel-zero-mean",
        {"s.toml": spec('theta0_deg = { dist = "normal", sigma_rel = 0.1 }')},
        RUN,
        2,
        "a relative sigma needs a non-zero mean",
    ),
    (
        "spec-truncate-and-bounds",
        {"s.toml": spec('t_e_s = { dist = "normal", sigma = 1, truncate_sigma = 3, low = 1 }')},
        RUN,
        2,
        "give either truncate_sigma or low/high",
    ),
    (
        "spec-truncate-nonpositive",
        {"s.toml": spec('t_e_s = { dist = "normal", sigma = 1, truncate_sigma = 0 }')},
        RUN,
        2,
        "truncate_sigma: must be > 0",
    ),
    (
        "spec-normal-low-high",
        {"s.toml": spec('t_e_s = { dist = "normal", sigma = 1, low = 200, high = 100 }')},
        RUN,
        2,
        "low must be < high",
    ),
    (
        "spec-mean-outside",
        {"s.toml": spec('t_e_s = { dist = "normal", sigma = 1, low = 1, high = 2 }')},
        RUN,
        2,
        "lies outside the truncation bounds",
    ),
    (
        "spec-uniform-both",
        {"s.toml": spec('t_e_s = { dist = "uniform", low = 1, high = 2, half_width = 1 }')},
        RUN,
        2,
        "give either low/high or one half_width",
    ),
    (
        "spec-uniform-rel-zero-mean",
        {"s.toml": spec('theta0_deg = { dist = "uniform", half_width_rel = 0.1 }')},
        RUN,
        2,
        "a relative half-width needs a non-zero mean",
    ),
    (
        "spec-uniform-half-nonpositive",
        {"s.toml": spec('t_e_s = { dist = "uniform", half_width = 0 }')},
        RUN,
        2,
        "half_width: must be > 0",
    ),
    (
        "spec-uniform-mean-with-bounds",
        {"s.toml": spec('t_e_s = { dist = "uniform", mean = 3, low = 1, high = 5 }')},
        RUN,
        2,
        "uniform takes mean only with half_width",
    ),
    ("spec-uniform-no-bounds", {"s.toml": spec('t_e_s = { dist = "uniform" }')}, RUN, 2, "uniform needs low and high"),
    (
        "spec-uniform-low-high",
        {"s.toml": spec('t_e_s = { dist = "uniform", low = 5, high = 1 }')},
        RUN,
        2,
        "low must be < high",
    ),
    (
        "spec-scalar-got-list",
        {"s.toml": spec('t_e_s = { dist = "normal", sigma = [1, 2, 3] }')},
        RUN,
        2,
        "expected a number for a scalar parameter",
    ),
    (
        "spec-vector-wrong-length",
        {"s.toml": spec('masses_kg = { dist = "normal", sigma = [1, 2] }')},
        RUN,
        2,
        "expected a number or a list of 3 numbers",
    ),
    (
        "spec-value-not-number",
        {"s.toml": spec('t_e_s = { dist = "normal", sigma = "a" }')},
        RUN,
        2,
        "t_e_s.sigma: expected a number",
    ),
    ("spec-value-not-finite", {"s.toml": spec('t_e_s = { dist = "normal", sigma = inf }')}, RUN, 2, "must be finite"),
    (
        "spec-shared-bad",
        {"s.toml": spec('masses_kg = { dist = "normal", sigma_rel = 0.01, shared = 1 }')},
        RUN,
        2,
        "shared: expected true or false",
    ),
    (
        "spec-per-sat-bad",
        {"s.toml": spec('masses_kg = { dist = "normal", sigma_rel = 0.01, per_satellite = 1 }')},
        RUN,
        2,
        "per_satellite: expected true or false",
    ),
    (
        "spec-per-sat-contradicts",
        {"s.toml": spec('masses_kg = { dist = "normal", sigma_rel = 0.01, shared = true, per_satellite = true }')},
        RUN,
        2,
        "per_satellite: contradicts shared",
    ),
    (
        "spec-directions-normal",
        {"s.toml": spec('cm_offset_dir = { dist = "normal", sigma = 1 }')},
        RUN,
        2,
        "is a set of directions; use sphere, cone or fixed",
    ),
    ("spec-sphere-on-scalar", {"s.toml": spec('t_e_s = { dist = "sphere" }')}, RUN, 2, "applies to vectors"),
    (
        "spec-cone-no-angle",
        {"s.toml": spec('dv_r1_mps = { dist = "cone", axis = [1, 0, 0] }')},
        RUN,
        2,
        "cone needs a half-angle",
    ),
    (
        "spec-cone-angle-range",
        {"s.toml": spec('dv_r1_mps = { dist = "cone", axis = [1, 0, 0], half_angle_deg = 200 }')},
        RUN,
        2,
        "expected a number in (0, 180]",
    ),
    (
        "spec-cone-axis-length",
        {"s.toml": spec('dv_r1_mps = { dist = "cone", axis = [1, 0], half_angle_deg = 10 }')},
        RUN,
        2,
        "expected a list of 3 numbers",
    ),
    (
        "spec-cone-axis-zero",
        {"s.toml": spec('dv_r1_mps = { dist = "cone", axis = [0, 0, 0], half_angle_deg = 10 }')},
        RUN,
        2,
        "axis must be non-zero",
    ),
    (
        "spec-cone-zero-base",
        {"s.toml": spec('dv_r1_mps = { dist = "cone", half_angle_deg = 10 }')},
        RUN,
        2,
        "the cone needs an explicit axis",
    ),
    (
        "spec-magnitude-not-table",
        {"s.toml": spec('dv_r1_mps = { dist = "cone", axis = [1, 0, 0], half_angle_deg = 10, magnitude = 3 }')},
        RUN,
        2,
        "expected a table like",
    ),
    (
        "spec-magnitude-dist",
        {
            "s.toml": spec(
                'dv_r1_mps = { dist = "cone", axis = [1, 0, 0], half_angle_deg = 10, magnitude = { dist = "sphere" } }'
            )
        },
        RUN,
        2,
        "magnitude dist must be",
    ),
    (
        "spec-magnitude-negative",
        {
            "s.toml": spec(
                'dv_r1_mps = { dist = "cone", axis = [1, 0, 0], half_angle_deg = 10, '
                'magnitude = { dist = "normal", mean = 0, sigma = 1 } }'
            )
        },
        RUN,
        2,
        "a magnitude can be drawn < 0",
    ),
    (
        "spec-can-draw-nonpositive",
        {"s.toml": spec('L_d_m = { dist = "normal", sigma = 400 }')},
        RUN,
        2,
        "can be drawn <= 0",
    ),
    (
        "spec-can-draw-negative",
        {"s.toml": spec('inertia_asym = { dist = "normal", mean = 0.1, sigma = 1 }')},
        RUN,
        2,
        "can be drawn < 0",
    ),
    (
        "spec-can-draw-above-limit",
        {"s.toml": spec('dD_over_D = { dist = "uniform", low = 0, high = 0.6 }')},
        RUN,
        2,
        "can be drawn >= 0.5",
    ),
    (
        "spec-cross-limit",
        {"s.toml": spec('t_e_s = { dist = "uniform", low = 100, high = 2500 }')},
        RUN,
        2,
        "t_e_s can be drawn >= t_end_s",
    ),
    (
        "spec-median-invalid",
        {
            "s.toml": 'base = "nominal"\n[params]\nU_min_N = { dist = "fixed", value = 5 }\n'
            'U_max_N = { dist = "fixed", value = 1 }\n'
        },
        RUN,
        2,
        "reel force limits need U_min_N <= U_max_N",
    ),
    (
        "spec-magnitude-fixed-no-value",
        {
            "s.toml": spec(
                'dv_r1_mps = { dist = "cone", axis = [1, 0, 0], half_angle_deg = 10, magnitude = { dist = "fixed" } }'
            )
        },
        RUN,
        2,
        "magnitude.value: fixed needs a value",
    ),
    (
        "spec-shared-cone-axes",
        {
            "s.toml": spec(
                'cm_offset_dir = { dist = "cone", half_angle_deg = 10, shared = true, '
                "axis = [[1, 0, 0], [0, 1, 0], [0, 0, 1]] }"
            )
        },
        RUN,
        2,
        "one shared direction needs one axis",
    ),
    (
        "spec-saltelli-top-correlated",
        {
            "s.toml": spec(
                't_e_s = { dist = "uniform", half_width = 1 }\nv_sep_mps = { dist = "uniform", half_width_rel = 0.1 }',
                top='design = "saltelli"',
            )
            + '[[correlation]]\na = "t_e_s"\nb = "v_sep_mps"\nrho = 0.5\n'
        },
        RUN,
        2,
        "saltelli) designs need independent inputs",
    ),
    (
        "spec-median-draw-invalid",
        {
            "s.toml": 'base = "nominal"\n[params]\nU_max_N = { dist = "fixed", value = 1 }\n'
            'U_min_N = { dist = "uniform", low = 4, high = 6 }\n'
        },
        RUN,
        2,
        "the median draw is not a valid case",
    ),
    (
        "spec-correlation-not-tables",
        {"s.toml": spec(top="correlation = 3")},
        RUN,
        2,
        "correlation: expected [[correlation]] tables",
    ),
    (
        "spec-correlation-missing-key",
        {"s.toml": spec() + '[[correlation]]\na = "t_e_s"\nrho = 0.5\n'},
        RUN,
        2,
        ".b: missing",
    ),
    (
        "spec-correlation-not-dispersed",
        {"s.toml": spec() + '[[correlation]]\na = "t_e_s"\nb = "L_d_m"\nrho = 0.5\n'},
        RUN,
        2,
        "is not a dispersed normal/uniform draw",
    ),
    (
        "spec-correlation-self",
        {"s.toml": spec() + '[[correlation]]\na = "t_e_s"\nb = "t_e_s"\nrho = 0.5\n'},
        RUN,
        2,
        "cannot be correlated with itself",
    ),
    (
        "spec-correlation-rho",
        {
            "s.toml": spec(
                't_e_s = { dist = "uniform", half_width = 1 }\nv_sep_mps = { dist = "uniform", half_width_rel = 0.1 }'
            )
            + '[[correlation]]\na = "t_e_s"\nb = "v_sep_mps"\nrho = 1.5\n'
        },
        RUN,
        2,
        "rho: expected a number in (-1, 1)",
    ),
    (
        "spec-correlation-twice",
        {
            "s.toml": spec(
                't_e_s = { dist = "uniform", half_width = 1 }\nv_sep_mps = { dist = "uniform", half_width_rel = 0.1 }'
            )
            + '[[correlation]]\na = "t_e_s"\nb = "v_sep_mps"\nrho = 0.5\n'
            + '[[correlation]]\na = "v_sep_mps"\nb = "t_e_s"\nrho = 0.5\n'
        },
        RUN,
        2,
        "given twice",
    ),
    (
        "spec-correlation-not-pd",
        {
            "s.toml": spec(
                't_e_s = { dist = "uniform", half_width = 1 }\n'
                'v_sep_mps = { dist = "uniform", half_width_rel = 0.1 }\n'
                'L_d_m = { dist = "uniform", half_width_rel = 0.1 }'
            )
            + '[[correlation]]\na = "t_e_s"\nb = "v_sep_mps"\nrho = 0.95\n'
            + '[[correlation]]\na = "t_e_s"\nb = "L_d_m"\nrho = 0.95\n'
            + '[[correlation]]\na = "v_sep_mps"\nb = "L_d_m"\nrho = -0.95\n'
        },
        RUN,
        2,
        "not positive definite",
    ),
    (
        "spec-saltelli-correlated",
        {
            "s.toml": spec(
                't_e_s = { dist = "uniform", half_width = 1 }\nv_sep_mps = { dist = "uniform", half_width_rel = 0.1 }'
            )
            + '[[correlation]]\na = "t_e_s"\nb = "v_sep_mps"\nrho = 0.5\n'
        },
        ["run", "s.toml", "-n", "4", "--out", "out", "--design", "saltelli"],
        2,
        "saltelli) designs need independent",
    ),
    (
        "spec-saltelli-nothing-dispersed",
        {"s.toml": 'base = "nominal"\n'},
        ["run", "s.toml", "-n", "4", "--out", "out", "--design", "saltelli"],
        2,
        "saltelli needs at least one dispersed",
    ),
    # --- requirements (mc check) -----------------------------------------------------------------
    ("req-missing", {}, CHECK, 2, "r.toml: requirements file not found"),
    ("req-invalid-toml", {"r.toml": "[[check]"}, CHECK, 2, "r.toml: invalid TOML"),
    ("req-unknown-top", {"r.toml": req(extra="frobs = 1")}, CHECK, 2, "frobs: unknown top-level key"),
    ("req-parameters-not-table", {"r.toml": req(extra="parameters = 3")}, CHECK, 2, "parameters: expected a table"),
    (
        "req-parameter-not-number",
        {"r.toml": req(extra='[parameters]\nx = "a"')},
        CHECK,
        2,
        "parameters.x: expected a number",
    ),
    ("req-no-check", {"r.toml": 'title = "t"\n'}, CHECK, 2, "expected at least one [[check]] table"),
    ("req-check-not-table", {"r.toml": "check = [1]\n"}, CHECK, 2, "check[0]: expected a table"),
    # --- margin measures and the verification level (issue 31) ---------------------------------------
    (
        "req-scale-two-sided",
        {"r.toml": req('column = "status"\nop = "within_abs"\nvalue = 0\ntol = 1\nscale = 2\nreason = "r"')},
        CHECK,
        2,
        "scale: only used with a one-sided op",
    ),
    (
        "req-margin-not-tables",
        {"r.toml": req('column = "status"\nop = "=="\nvalue = 0\nreason = "r"\nmargin = 3')},
        CHECK,
        2,
        "margin: expected [[check.margin]] tables",
    ),
    (
        "req-margin-flag",
        {
            "r.toml": req(
                'column = "status"\nop = "=="\nvalue = 0\nreason = "r"\n[[check.margin]]\ncolumn = "status"\nop = "=="\nvalue = 0'
            )
        },
        CHECK,
        2,
        "a margin term needs a graded test",
    ),
    (
        "req-margin-column-missing",
        {
            "r.toml": req(
                'column = "status"\nop = "=="\nvalue = 0\nreason = "r"\n[[check.margin]]\ncolumn = "nope"\n'
                'op = ">"\nvalue = 0.0\nscale = 1.0'
            )
        },
        CHECK,
        2,
        "margin column 'nope' not in the campaign summary",
    ),
    ("req-acceptance-not-table", {"r.toml": req(extra="acceptance = 3")}, CHECK, 2, "acceptance: expected a table"),
    ("req-acceptance-no-level", {"r.toml": req(extra="[acceptance]\nconfidence = 0.9")}, CHECK, 2, "give success"),
    (
        "req-acceptance-no-confidence",
        {"r.toml": req(extra="[acceptance]\nsuccess = 0.99")},
        CHECK,
        2,
        "acceptance.confidence: missing",
    ),
    ("pipe-level-disagree", {"p.toml": PIPE_OK + "success = 0.9\n"}, PIPE, 2, "disagree"),
    (
        "req-name-bad",
        {"r.toml": '[[check]]\nname = "a b"\ncolumn = "status"\nop = "=="\nvalue = 0\nreason = "r"\n'},
        CHECK,
        2,
        "name: expected a word",
    ),
    (
        "req-name-duplicate",
        {"r.toml": req() + req().replace('name = "c1"', 'name = "c1"')},
        CHECK,
        2,
        "duplicate check name",
    ),
    (
        "req-unknown-key",
        {"r.toml": req('column = "status"\nop = "=="\nvalue = 0\nreason = "r"\nfrobs = 1')},
        CHECK,
        2,
        "frobs: unknown key",
    ),
    (
        "req-column-and-columns",
        {"r.toml": req('column = "status"\ncolumns = ["status"]\nop = "=="\nvalue = 0\nreason = "r"')},
        CHECK,
        2,
        "give exactly one of column",
    ),
    (
        "req-columns-bad",
        {"r.toml": req('columns = [1]\nop = "=="\nvalue = 0\nreason = "r"')},
        CHECK,
        2,
        "expected column name(s)",
    ),
    (
        "req-reduce-bad",
        {"r.toml": req('columns = ["status"]\nreduce = "median"\nop = "=="\nvalue = 0\nreason = "r"')},
        CHECK,
        2,
        "reduce: expected one of",
    ),
    (
        "req-op-bad",
        {"r.toml": req('column = "status"\nop = "~"\nvalue = 0\nreason = "r"')},
        CHECK,
        2,
        "op: expected one of",
    ),
    ("req-value-missing", {"r.toml": req('column = "status"\nop = "=="\nreason = "r"')}, CHECK, 2, "value: missing"),
    (
        "req-value-bad-name",
        {"r.toml": req('column = "status"\nop = "=="\nvalue = "nope"\nreason = "r"')},
        CHECK,
        2,
        "is not a number, a name in [parameters], case.X or nominal.X",
    ),
    # limits that follow the case (issue 26): case.X / nominal.X and rel_to
    (
        "req-case-ref-unknown",
        {"r.toml": req('column = "omega_final"\nop = "<="\nvalue = "case.nope"\nreason = "r"')},
        CHECK,
        2,
        "'case.nope': campaign ../../camp's case has no 'nope'",
    ),
    (
        "req-case-ref-not-a-number",
        {"r.toml": req('column = "omega_final"\nop = "<="\nvalue = "case.masses_kg"\nreason = "r"')},
        CHECK,
        2,
        "'case.masses_kg' is [",
    ),
    (
        "req-rel-to-bool",
        {"r.toml": req('column = "formed"\nop = "=="\nvalue = true\nrel_to = "case.L_d_m"\nreason = "r"')},
        CHECK,
        2,
        "rel_to: a boolean value cannot be scaled",
    ),
    (
        "req-rel-to-bad-name",
        {"r.toml": req('column = "omega_final"\nop = "<="\nvalue = 1.2\nrel_to = "x"\nreason = "r"')},
        CHECK,
        2,
        "rel_to: 'x' is not a number, a name in [parameters]",
    ),
    (
        "case-base-file-missing",
        {"c.toml": 'base = "gone.toml"'},
        ["params", "--case", "c.toml"],
        2,
        "c.toml: base: gone.toml: file not found",
    ),
    (
        "req-bool-op",
        {"r.toml": req('column = "formed"\nop = "<="\nvalue = true\nreason = "r"')},
        CHECK,
        2,
        "a boolean needs op",
    ),
    (
        "req-tol-missing",
        {"r.toml": req('column = "omega_final"\nop = "within_rel"\nvalue = 1\nreason = "r"')},
        CHECK,
        2,
        "needs tol",
    ),
    (
        "req-tol-bad-name",
        {"r.toml": req('column = "omega_final"\nop = "within_abs"\nvalue = 1\ntol = "x"\nreason = "r"')},
        CHECK,
        2,
        "tol: 'x' is not a number",
    ),
    (
        "req-tol-negative",
        {"r.toml": req('column = "omega_final"\nop = "within_abs"\nvalue = 1\ntol = -1\nreason = "r"')},
        CHECK,
        2,
        "tol: must be > 0",
    ),
    (
        "req-tol-infinite",
        {"r.toml": req('column = "omega_final"\nop = "within_abs"\nvalue = 1\ntol = inf\nreason = "r"')},
        CHECK,
        2,
        "tol: must be finite",
    ),
    (
        "req-within-rel-zero",
        {"r.toml": req('column = "omega_final"\nop = "within_rel"\nvalue = 0\ntol = 0.1\nreason = "r"')},
        CHECK,
        2,
        "within_rel needs a non-zero reference",
    ),
    (
        "req-tol-unused",
        {"r.toml": req('column = "status"\nop = "=="\nvalue = 0\ntol = 1\nreason = "r"')},
        CHECK,
        2,
        "tol: only used with within_rel",
    ),
    ("req-reason-missing", {"r.toml": req('column = "status"\nop = "=="\nvalue = 0')}, CHECK, 2, "reason: missing"),
    (
        "req-unit-bad",
        {"r.toml": req('column = "status"\nop = "=="\nvalue = 0\nreason = "r"\nunit = 3')},
        CHECK,
        2,
        "unit: expected a string",
    ),
    (
        "req-tolerance-not-tables",
        {"r.toml": req(extra="tolerance = 3")},
        CHECK,
        2,
        "tolerance: expected [[tolerance]] tables",
    ),
    ("req-tolerance-not-table", {"r.toml": req(extra="tolerance = [3]")}, CHECK, 2, "tolerance[0]: expected a table"),
    (
        "req-tolerance-unknown-key",
        {
            "r.toml": req() + '[[tolerance]]\ncolumn = "omega_final"\nside = "lower"\n'
            "coverage = 0.9\nconfidence = 0.9\nfrobs = 1\n"
        },
        CHECK,
        2,
        "frobs: unknown key",
    ),
    (
        "req-tolerance-column",
        {"r.toml": req() + '[[tolerance]]\ncolumn = 3\nside = "lower"\ncoverage = 0.9\nconfidence = 0.9\n'},
        CHECK,
        2,
        "column: expected a column name",
    ),
    (
        "req-tolerance-side",
        {"r.toml": req() + '[[tolerance]]\ncolumn = "omega_final"\nside = "both"\ncoverage = 0.9\nconfidence = 0.9\n'},
        CHECK,
        2,
        "side: expected 'lower' or 'upper'",
    ),
    (
        "req-tolerance-coverage",
        {"r.toml": req() + '[[tolerance]]\ncolumn = "omega_final"\nside = "lower"\ncoverage = 1.5\nconfidence = 0.9\n'},
        CHECK,
        2,
        "must be in (0, 1)",
    ),
    (
        "req-tolerance-unknown-column",
        {"r.toml": req() + '[[tolerance]]\ncolumn = "nope"\nside = "lower"\ncoverage = 0.9\nconfidence = 0.9\n'},
        CHECK,
        2,
        "tolerance.nope: column not in the campaign summary",
    ),
    (
        "req-check-unknown-column",
        {"r.toml": req('column = "nope"\nop = "=="\nvalue = 0\nreason = "r"')},
        CHECK,
        2,
        "column 'nope' not in the campaign summary",
    ),
    # --- pipelines --------------------------------------------------------------------------------
    ("pipe-missing", {}, PIPE, 2, "p.toml: pipeline file not found"),
    ("pipe-invalid-toml", {"p.toml": "[run"}, PIPE, 2, "p.toml: invalid TOML"),
    ("pipe-unknown-top", {"p.toml": "frobs = 1\n" + PIPE_OK}, PIPE, 2, "frobs: unknown key (expected name, stages"),
    ("pipe-name-bad", {"p.toml": "name = 3\n" + PIPE_OK}, PIPE, 2, "name: expected a string"),
    ("pipe-stages-bad", {"p.toml": 'stages = ["run", "deploy"]\n' + PIPE_OK}, PIPE, 2, "stages: expected a list"),
    (
        "pipe-sweep-mixed",
        {"p.toml": 'stages = ["sweep", "check"]\n[sweep]\nsweep = "s.toml"\nout = "o"\n' + PIPE_OK},
        PIPE,
        2,
        "a design sweep is a pipeline of its own",
    ),
    ("pipe-last-not-check", {"p.toml": 'stages = ["run", "report"]\n' + PIPE_OK}, PIPE, 2, "the last stage must be"),
    (
        "pipe-stage-not-table",
        {"p.toml": 'run = 3\n[check]\ncampaign = "c"\nmax_failure_rate = 0.5\n'},
        PIPE,
        2,
        "run: expected a table",
    ),
    (
        "pipe-stage-unknown-key",
        {"p.toml": PIPE_OK.replace("n = 4", "n = 4\nfrobs = 1")},
        PIPE,
        2,
        "run.frobs: unknown key",
    ),
    ("pipe-missing-key", {"p.toml": PIPE_OK.replace('spec = "spec.toml"\n', "")}, PIPE, 2, "run.spec: missing"),
    (
        "pipe-bool-bad",
        {"p.toml": PIPE_OK.replace("n = 4", "n = 4\nresume = 1")},
        PIPE,
        2,
        "run.resume: expected true/false",
    ),
    ("pipe-int-bad", {"p.toml": PIPE_OK.replace("n = 4", 'n = "4"')}, PIPE, 2, "run.n: expected an integer"),
    ("pipe-int-nonpositive", {"p.toml": PIPE_OK.replace("n = 4", "n = 0")}, PIPE, 2, "run.n: must be > 0"),
    (
        "pipe-float-bad",
        {"p.toml": PIPE_OK.replace("max_failure_rate = 0.5", 'max_failure_rate = "x"')},
        PIPE,
        2,
        "check.max_failure_rate: expected a number",
    ),
    (
        "pipe-rate-range",
        {"p.toml": PIPE_OK.replace("max_failure_rate = 0.5", "max_failure_rate = 1.5")},
        PIPE,
        2,
        "check.max_failure_rate: must be in (0, 1)",
    ),
    (
        "pipe-list-bad",
        {"p.toml": PIPE_OK.replace("n = 4", "n = 4\nargs = [{x = 1}]")},
        PIPE,
        2,
        "run.args: expected a list of strings",
    ),
    ("pipe-string-bad", {"p.toml": PIPE_OK.replace('out = "c"', "out = 3")}, PIPE, 2, "run.out: expected a string"),
    ("pipe-set-unknown-stage", {"p.toml": PIPE_OK}, PIPE + ["--set", "deploy.n=3"], 2, "unknown stage 'deploy'"),
    ("pipe-report-out-is-file", {"p.toml": PIPE_OK, "r": "x"}, PIPE, 2, "report.out: exists and is a file"),
    (
        "pipe-run-out-below-file",
        {"p.toml": PIPE_OK.replace('out = "c"', 'out = "f/c"'), "f": "x"},
        PIPE,
        2,
        "f/c: cannot write: a parent of it is a file",
    ),
    (
        "pipe-check-json-directory",
        {"p.toml": PIPE_OK + 'json = "d"\n', "d/x": "x"},
        PIPE,
        2,
        "check.json: exists and is a directory",
    ),
]

UNREACHABLE_FROM_THE_CLI = {
    # (module file, message fragment): why no command can reach it
    ("sampling.py", "design: unknown design"): "resolve_design refuses the design first",
    ("sampling.py", "row lacks columns"): "internal consistency of the sampler's own table",
    ("sampling.py", "seed: expected an integer >= 0"): "the spec's seed is checked by parse_spec first",
    ("sampling.py", "design: expected one of"): "argparse choices and parse_spec check the design first",
    ("sampling.py", "variance-based (saltelli)"): "parse_spec refuses correlated saltelli specs first",
    ("requirements.py", "has no {src} quantities"): "every campaign mc run writes records its case and program",
}


def _tree(root: Path) -> dict:
    """Everything under root: relative path -> (kind, size, sha256 of files)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = os.lstat(p)
            digest = hashlib.sha256(p.read_bytes()).hexdigest() if stat.S_ISREG(st.st_mode) else ""
            out[str(p.relative_to(root))] = (stat.S_IFMT(st.st_mode), st.st_size, digest)
    return out


def _stat(path: str):
    try:
        st = os.lstat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    return stat.S_IFMT(st.st_mode), st.st_size, st.st_mtime_ns, st.st_ino


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    w = tmp_path_factory.mktemp("world")
    (w / "spec.toml").write_text(SPEC_OK)
    run_campaign(w / "spec.toml", 8, w / "camp", seed=3, chunk_size=4, runner=FakeRunner(), progress="none")
    (w / "rows").mkdir()
    return w


_HOLDERS: list = []
HOLD_LOCK = """
import sys, time
from mc.campaign.dataset_store import campaign_lock
with campaign_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(600)
"""


@pytest.fixture(scope="module", autouse=True)
def _stop_holders():
    yield
    for h in _HOLDERS:
        h.kill()
        h.wait()


def _prepare(d: Path, files: dict) -> None:
    for name, content in files.items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if content == "LOCKED":  # a campaign whose folder another live process holds (its writer)
            import subprocess

            run_campaign(d / "s.toml", 4, p, runner=FakeRunner(), progress="none")
            h = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(p)], stdout=subprocess.PIPE, text=True)
            _HOLDERS.append(h)
            assert h.stdout.readline().strip() == "held"
        elif isinstance(content, str) and content.startswith("LINKED-LOCK:"):  # a campaign whose .mc-lock is a link
            run_campaign(d / "s.toml", 4, p, runner=FakeRunner(), progress="none")
            (p / ".mc-lock").unlink(missing_ok=True)
            os.symlink(content.split(":", 1)[1], p / ".mc-lock")
        elif content == "FIFO-LOCK":  # a campaign whose .mc-lock is a FIFO: refused, the open does not block
            run_campaign(d / "s.toml", 4, p, runner=FakeRunner(), progress="none")
            (p / ".mc-lock").unlink(missing_ok=True)
            os.mkfifo(p / ".mc-lock")
        elif isinstance(content, str) and content.startswith("DAMAGED:"):  # a copy of the world's campaign, hurt
            _damaged_campaign(d, p, content.split(":", 1)[1])
        elif isinstance(content, str) and content.startswith("SWEEP:"):  # a finished sweep, then hurt
            _damaged_sweep(d, p, content.split(":", 1)[1])
        elif content == "FIFO":
            os.mkfifo(p)
        elif content == "OLDREPORT" or name == "OLDREPORT":
            with OwnedDir(d / content, ".mc-report.json", owner="mc report") as stage:
                (stage / "index.html").write_text("old report")
                (stage / "envelope_alpha.png").write_text("old png")
        elif isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)


def _damaged_campaign(d: Path, p: Path, how: str) -> None:
    """A campaign at p (8 runs, 2 chunks, histories) hurt as issue 29 B.5/B.6 hurt it: a summary part of
    another campaign swapped in, a footer byte flipped, another campaign's manifest, a truncated history
    part or nominal.parquet, a 0-byte program.parquet."""
    import json
    import shutil

    (d / "s.toml").write_text(SPEC_OK)
    run_campaign(d / "s.toml", 8, p, seed=3, chunk_size=4, runner=FakeRunner(), progress="none")
    if how in ("swap-part", "swap-manifest"):
        run_campaign(d / "s.toml", 8, d / "other", seed=4, chunk_size=4, runner=FakeRunner(), progress="none")
        name = "summary/part-00001.parquet" if how == "swap-part" else "manifest.json"
        shutil.copyfile(d / "other" / name, p / name)
    elif how == "flip-footer":
        f = p / "summary" / "part-00000.parquet"
        b = bytearray(f.read_bytes())
        b[-12] ^= 0x01
        f.write_bytes(bytes(b))
    elif how in ("truncate-history", "truncate-nominal"):
        f = p / ("histories/part-00001.parquet" if how == "truncate-history" else "nominal.parquet")
        f.write_bytes(f.read_bytes()[:100])
    elif how == "empty-program":  # a program recorded as the simulator's runner records it, then emptied
        f = p / "program.parquet"
        f.write_bytes(b"PAR1" + bytes(200))
        m = json.loads((p / "manifest.json").read_text())
        m["nominal"]["program"] = {"file": f.name, "sha256": hashlib.sha256(f.read_bytes()).hexdigest(), "bytes": 204}
        (p / "manifest.json").write_text(json.dumps(m))
        f.write_bytes(b"")


def _damaged_sweep(d: Path, p: Path, how: str) -> None:
    """A finished two-point sweep at p (fake runner), its sweep.json replaced by a list, or a point's folder
    deleted (issue 29 C.10/C.11)."""
    import shutil

    from mc.campaign.sweep_run import run_sweep

    (d / "s.toml").write_text(SPEC_OK)
    (d / "sw.toml").write_text(SWEEP_OK)
    run_sweep(d / "sw.toml", p, runner=FakeRunner(), nominal=lambda case: {"omega_final": 0.015}, progress="none")
    if how == "list":
        (p / "sweep.json").write_text("[1, 2, 3]\n")
    elif how == "no-point":
        shutil.rmtree(p / "points" / "p001")


def _out_arg(argv: list[str]) -> str | None:
    for flag in ("--out",):
        if flag in argv:
            return argv[argv.index(flag) + 1]
    return None


@pytest.mark.parametrize("rid,files,argv,rc,fragment", ROWS, ids=[r[0] for r in ROWS])
def test_bad_input(world, monkeypatch, capsys, rid, files, argv, rc, fragment):
    d = world / "rows" / rid
    d.mkdir()
    _prepare(d, files)
    monkeypatch.chdir(d)
    before = _tree(world)
    out = _out_arg(argv)
    out_before = _stat(out) if out else None
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse: usage errors
        code = exc.code
    err = capsys.readouterr().err
    lines = [
        ln
        for ln in err.splitlines()
        if ln.strip()
        and not ln.startswith("[pipeline] ")
        and not ln.startswith("[mc run]")
        and not ln.startswith("[mc] compiling")
    ]
    assert code == rc, err
    assert "Traceback" not in err
    assert len(lines) == 1, f"expected one line, got: {err!r}"
    assert fragment in lines[0], lines[0]
    assert _tree(world) == before, "the command wrote or changed files"
    if out:
        assert _stat(out) == out_before, f"{out} changed"


def test_every_validation_rule_has_a_row():
    """Every raise of a user-facing error in the validation modules is reached by a row (traced)."""
    import mc.analysis.requirements as rq
    import mc.campaign.sampling as sa
    import mc.campaign.spec as sp
    import mc.cli.pipeline as pl
    import mc.model.case as ca

    files = {Path(m.__file__).name: Path(m.__file__) for m in (ca, sp, sa, rq, pl)}
    sites = {}
    for name, path in files.items():
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"raise (CaseError|SpecError|InputError|CampaignError)\(", line):
                sites[(name, i)] = line.strip()
    assert len(sites) > 100
    hit = _TRACE.get("hit")
    if not hit:
        pytest.skip("run with the table (the trace is collected while the rows run)")
    missing = []
    for (name, i), line in sorted(sites.items()):
        if (name, i) in hit:
            continue
        if any(name == f and frag in line for (f, frag) in UNREACHABLE_FROM_THE_CLI):
            continue
        missing.append(f"{name}:{i}: {line}")
    assert not missing, "validation rules without a row:\n" + "\n".join(missing)


_TRACE: dict = {}


@pytest.fixture(autouse=True, scope="module")
def _trace_raises():
    """Record the lines of the validation modules that the rows execute."""
    targets = (
        "model/case.py",
        "campaign/spec.py",
        "campaign/sampling.py",
        "analysis/requirements.py",
        "cli/pipeline.py",
    )
    hit = set()

    def local(frame, event, arg):
        if event == "line":
            hit.add((Path(frame.f_code.co_filename).name, frame.f_lineno))
        return local

    def glob(frame, event, arg):
        fn = frame.f_code.co_filename
        if fn.endswith(targets):
            return local
        return None

    old = sys.gettrace()
    sys.settrace(glob)
    _TRACE["hit"] = hit
    yield
    sys.settrace(old)
