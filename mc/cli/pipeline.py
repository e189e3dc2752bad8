"""Pipelines: ``run -> report -> check`` described in TOML (pipelines/dispersion.toml,
pipelines/ci.toml).

Syntax::

    name = "default"                   # substituted for {name} in any string below
    stages = ["run", "fidelity", "report", "check"]   # fidelity: optional, see [fidelity]

    [run]                              # `mc run SPEC -n N --out OUT --seed S --jobs K [--resume]`
    spec = "dispersions/default.toml"
    # base = "nominal"                 # --base: fly the spec's scatter around another case (empty: the spec's)
    n = 500
    seed = 1
    jobs = 2
    out = "runs/{name}"
    resume = true                      # --resume / --no-resume
    # design = "lhs"                   # --design (default: the spec's)
    # args = ["--chunk-size", "50"]    # more mc run arguments
    # until_decided = true             # `mc run --until-decided`: stop at the first PASS / FAIL (n = the
    # requirements = "..."             #   maximum; design random), with these requirements, level (default
    # success = 0.9973                 #   the check stage's) and confidence; `mc check` then judges by the
    # confidence = 0.90                #   sequential verdict (OUT/sequential.json)
    # command = ["python", "tests/helpers/fake_campaign.py", "{out}", "-n", "{n}"]  # replaces mc run

    [fidelity]                         # `mc fidelity CAMPAIGN --set K=V --passing P`: between run and report
    enabled = false                    # true: re-fly the failing runs and P passing ones with `set`
    campaign = "runs/{name}"
    set = {tether_nodes = 8}           # case fields replaced (tethers with mass, issue 27)
    passing = 200                      # passing runs drawn at random (seed: the campaign's)

    [report]
    campaign = "runs/{name}"
    out = "reports/{name}"
    requirements = "pipelines/requirements.toml"

    [check]
    campaign = "runs/{name}"
    requirements = "pipelines/requirements.toml"
    success = 0.9973                   # the level: success probability (or max_failure_rate = 0.0027; both
    confidence = 0.90                  #   given must agree); default the requirements' [acceptance]
    placeholder = false                # true: the level is not yet measured (warns)
    # baseline = "runs/ci-baseline"    # also `mc compare BASELINE CAMPAIGN`: exit 1 when the campaign is
    # baseline_margin = 0.0            #   worse (significantly; with a margin: not shown within it)
    allow_incomplete = false           # true: judge an incomplete campaign on the runs done (else never PASS)

A design study is the one-stage pipeline ``stages = ["sweep"]``::

    [sweep]                            # `mc sweep SWEEP --out OUT --jobs K [--report R]`
    sweep = "sweeps/tension_floor.toml"
    out = "runs/sweeps/{name}"
    jobs = 2
    # report = "reports/sweeps/{name}"  # default OUT/report

Its verdict: 0 when the sweep report recommends at least one design point (every requirement passes
at the sweep's confidence), 1 when none does, 2 when the stage broke.

Before the first run the pipeline (and ``mc run``) warns when ``run.n`` cannot reach PASS at the check's
level even with 0 failures (``mc plan`` prints the runs needed).


One path rule (as in every input file): a relative path written *in the pipeline file* is relative to
the folder of that file (the shipped ``pipelines/*.toml`` say ``../dispersions/default.toml``); one given
*on the command line* (``--set run.spec=...``) is relative to the current folder.  The path keys are
:data:`PATH_KEYS`; ``run.base`` only when it names a file (``*.toml`` or with a ``/``).
The return value is the check's exit code (0 pass, 1 fail); any broken stage (mc run
failing, a bad requirements file, a missing campaign) returns 2, never a verdict.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import signal
import subprocess
import sys
import traceback
from pathlib import Path
from typing import Any

from mc.errors import InputError, McError, NotDeployed, Terminated
from mc.model.case import parse_override
from mc.paths import OwnedDir, check_output_dir, check_output_file, is_path_ref, read_toml, write_text_atomic

__all__ = ["load_pipeline", "run_pipeline", "mc_command", "STAGES", "PATH_KEYS"]

STAGES = ("run", "fidelity", "report", "check", "sweep")
_KEYS = {
    "fidelity": {
        "enabled": bool,
        "campaign": str,
        "set": dict,
        "passing": int,
        "seed": int,
        "jobs": int,
        "requirements": str,
    },
    "sweep": {"sweep": str, "out": str, "jobs": int, "report": str},
    "run": {
        "spec": str,
        "base": str,
        "n": int,
        "seed": int,
        "jobs": int,
        "out": str,
        "resume": bool,
        "design": str,
        "command": list,
        "args": list,
        "until_decided": bool,
        "requirements": str,
        "success": float,
        "max_failure_rate": float,
        "confidence": float,
    },
    "report": {
        "campaign": str,
        "out": str,
        "requirements": str,
        "nominal": str,
        "n_boot": int,
        "success": float,
        "max_failure_rate": float,
        "confidence": float,
        "memory_mb": float,
        "allow_incomplete": bool,
    },
    "check": {
        "campaign": str,
        "requirements": str,
        "success": float,
        "max_failure_rate": float,
        "confidence": float,
        "placeholder": bool,
        "json": str,
        "allow_incomplete": bool,
        "baseline": str,
        "baseline_margin": float,
    },
}
PATH_KEYS = {
    "fidelity": ("campaign", "requirements"),
    "run": ("spec", "base", "out", "requirements"),
    "report": ("campaign", "out", "requirements", "nominal"),
    "check": ("campaign", "requirements", "json", "baseline"),
    "sweep": ("sweep", "out", "report"),
}
"""The keys of each stage that hold paths (relative ones in the file: to the file's folder)."""

_REQUIRED = {
    "fidelity": ("campaign", "set"),
    "run": ("spec", "n", "out"),
    "report": ("campaign", "out"),
    "check": ("campaign",),
    "sweep": ("sweep", "out"),
}


def mc_command() -> list[str]:
    """The ``mc`` entry point of this interpreter's environment."""
    exe = Path(sys.executable).with_name("mc")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("mc")
    if found:
        return [found]
    return [sys.executable, "-c", "import sys; from mc.cli import main; sys.exit(main())"]


def _typed(stage: str, key: str, v: Any, origin: str):
    t = _KEYS[stage][key]
    where = f"{origin}: {stage}.{key}"
    if t is bool:
        if not isinstance(v, bool):
            raise InputError(f"{where}: expected true/false, got {v!r}")
    elif t is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise InputError(f"{where}: expected an integer, got {v!r}")
        if key in ("n", "jobs", "n_boot") and v <= 0:
            raise InputError(f"{where}: must be > 0, got {v!r}")
        if key == "passing" and v < 0:
            raise InputError(f"{where}: must be >= 0 (passing runs re-flown), got {v!r}")
    elif t is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{where}: expected a number, got {v!r}")
        v = float(v)
        if key in ("success", "max_failure_rate", "confidence") and not 0 < v < 1:
            raise InputError(f"{where}: must be in (0, 1), got {v!r}")
        if key == "memory_mb" and not (math.isfinite(v) and v > 0):  # before the run stage, not after it
            raise InputError(f"{where}: expected a finite number of MB > 0, got {v!r}")
        if key == "baseline_margin" and not 0 <= v < 1:
            raise InputError(f"{where}: must be in [0, 1), got {v!r}")
    elif t is list:
        if not isinstance(v, list) or not all(isinstance(x, (str, int, float)) for x in v):
            raise InputError(f"{where}: expected a list of strings, got {v!r}")
    elif t is dict:  # fidelity.set: case fields, validated by the Case's own metadata when the stage runs
        if not isinstance(v, dict) or not v:
            raise InputError(f"{where}: expected a table of case fields, e.g. {{tether_nodes = 8}}, got {v!r}")
    elif not isinstance(v, str):
        raise InputError(f"{where}: expected a string, got {v!r}")
    return v


def _apply_overrides(data: dict, overrides, given: set | None = None) -> dict:
    """``data`` with the ``--set`` overrides applied; the (stage, key) of each one goes into ``given``."""
    if not overrides:
        return data
    items = []
    if isinstance(overrides, dict):
        for k, v in overrides.items():
            if isinstance(v, dict):
                items += [(f"{k}.{kk}", vv) for kk, vv in v.items()]
            else:
                items.append((k, v))
    else:
        items = [parse_override(o) for o in overrides]
    for key, v in items:
        if "." in key:
            st, k = key.split(".", 1)
            if st not in STAGES:
                raise InputError(f"--set {key}: unknown stage {st!r} (expected {', '.join(STAGES)})")
            if "." in k:  # fidelity.set.tether_nodes=8: a key of a table
                k, sub = k.split(".", 1)
                tab = data.setdefault(st, {}).get(k)
                v = {**(tab if isinstance(tab, dict) else {}), sub: v}
            data.setdefault(st, {})[k] = v
            if given is not None:
                given.add((st, k))
        else:
            data[key] = v
    return data


def _in_file(st: str, k: str, v: str, folder: Path) -> str:
    """A path key of the pipeline file, resolved against the file's folder (normalised, still relative
    when the file's path was)."""
    if k == "base" and not is_path_ref(v):
        return v  # a built-in case name
    if not v or Path(v).is_absolute():
        return v
    return os.path.normpath(folder / v)


def load_pipeline(path, overrides=None) -> dict:
    p = Path(path)
    data = read_toml(p, "pipeline file", InputError)
    given: set = set()  # (stage, key) set on the command line: relative to the current folder
    data = _apply_overrides(data, overrides, given)
    origin = str(p)
    bad = set(data) - {"name", "stages", "description", *STAGES}
    if bad:
        raise InputError(
            f"{origin}: {sorted(bad)[0]}: unknown key (expected name, stages, [run], [fidelity], [report], [check], "
            "[sweep])"
        )
    name = data.get("name", p.stem)
    if not isinstance(name, str) or not name:
        raise InputError(f"{origin}: name: expected a string")
    stages = data.get("stages", ["run", "report", "check"])
    if not isinstance(stages, list) or not stages or any(s not in STAGES for s in stages):
        raise InputError(f"{origin}: stages: expected a list drawn from {', '.join(STAGES)}, got {stages!r}")
    dup = sorted({s for s in stages if stages.count(s) > 1}) if isinstance(stages, list) else []
    if dup:
        raise InputError(f"{origin}: stages: {dup[0]!r} is listed {stages.count(dup[0])} times; each stage runs once")
    if "sweep" in stages and stages != ["sweep"]:
        raise InputError(f'{origin}: stages: a design sweep is a pipeline of its own: stages = ["sweep"]')
    if stages[-1] not in ("check", "sweep"):
        raise InputError(f"{origin}: stages: the last stage must be 'check' (the pipeline's verdict)")
    if "fidelity" in stages and "run" in stages and stages.index("fidelity") < stages.index("run"):
        raise InputError(f"{origin}: stages: 'fidelity' re-flies the campaign's runs: it comes after 'run'")
    fid = data.get("fidelity")
    if isinstance(fid, dict) and fid.get("enabled") is True and "fidelity" not in stages:
        raise InputError(f"{origin}: fidelity.enabled: true, but 'fidelity' is not in stages (put it after 'run')")
    cfg = {"name": name, "stages": stages, "origin": origin}
    for st in STAGES:
        sec = data.get(st, {})
        if not isinstance(sec, dict):
            raise InputError(f"{origin}: {st}: expected a table")
        out = {}
        for k, v in sec.items():
            if k not in _KEYS[st]:
                raise InputError(f"{origin}: {st}.{k}: unknown key (expected one of {', '.join(sorted(_KEYS[st]))})")
            v = _typed(st, k, v, origin)
            if isinstance(v, str):
                v = v.replace("{name}", name)
                if k in PATH_KEYS[st] and (st, k) not in given:
                    v = _in_file(st, k, v, p.parent)
            out[k] = v
        if st in stages:
            for k in _REQUIRED[st]:
                if k not in out:
                    raise InputError(f"{origin}: {st}.{k}: missing")
        if st == "run":
            _check_placeholders(out, origin)
        cfg[st] = out
    return cfg


def _check_placeholders(c: dict, origin: str) -> None:
    """run.command and run.args are formatted with the run stage's own keys ({out}, {seed}, ...): an
    unknown placeholder or a lone brace is one line here, not a KeyError / ValueError traceback later."""
    fmt = {k: v for k, v in c.items() if not isinstance(v, list)}
    for key in ("command", "args"):
        for i, x in enumerate(c.get(key, [])):
            try:
                str(x).format(**fmt)
            except (KeyError, IndexError) as exc:
                raise InputError(
                    f"{origin}: run.{key}[{i}]: {x!r}: unknown placeholder {{{exc.args[0]}}} (known: "
                    f"{', '.join('{' + k + '}' for k in sorted(fmt))}; write {{{{ }}}} for a literal brace)"
                ) from None
            except ValueError as exc:
                raise InputError(
                    f"{origin}: run.{key}[{i}]: {x!r}: {exc} (write {{{{ }}}} for a literal brace)"
                ) from None


def _say(msg: str) -> None:
    logging.getLogger(__name__).info(msg)


def pipeline_level(cfg: dict, stage: str = "check") -> tuple[float, float]:
    """(allowed failure rate, confidence) of a stage: its own success / max_failure_rate / confidence, else
    the check stage's, else the [acceptance] of the requirements it names (mc.analysis.check.verdict_level)."""
    from ..analysis.check import verdict_level
    from ..analysis.requirements import load_requirements

    c, chk = cfg.get(stage, {}), cfg.get("check", {})
    src = c if any(k in c for k in ("success", "max_failure_rate")) else chk
    reqs = load_requirements(c.get("requirements") or chk.get("requirements"))
    try:
        return verdict_level(
            reqs, src.get("max_failure_rate"), c.get("confidence", chk.get("confidence")), src.get("success")
        )
    except McError as exc:
        raise InputError(f"{cfg.get('origin', 'pipeline')}: {stage}: {str(exc).split(': ', 1)[-1]}") from None


def warn_unreachable(cfg: dict) -> None:
    """Before the first run: a warning when run.n cannot reach PASS at the check stage's level."""
    from ..analysis.stats import cannot_pass_warning

    if "run" not in cfg["stages"] or "check" not in cfg["stages"]:
        return
    rate, conf = pipeline_level(cfg)
    msg = cannot_pass_warning(int(cfg["run"]["n"]), rate, conf, sequential=bool(cfg["run"].get("until_decided")))
    if msg:
        logging.getLogger(__name__).warning(f"warning: {cfg['origin']}: run.n = {cfg['run']['n']}: {msg}")


def _compare_baseline(c: dict, confidence: float) -> int:
    """``check.baseline``: ``mc compare BASELINE CAMPAIGN``; 1 when the campaign is worse than the stored
    baseline campaign at the check's confidence (``baseline_margin``: a non-inferiority margin)."""
    from ..analysis.compare import compare, format_compare

    r = compare(
        c["baseline"],
        c["campaign"],
        c.get("requirements"),
        confidence=confidence,
        margin=c.get("baseline_margin", 0.0),
    )
    print(format_compare(r))
    _say(f"check: baseline {c['baseline']}: {r.verdict} (exit {r.exit_code})")
    return r.exit_code


def _stage_run(c: dict, level: tuple[float, float] | None = None) -> int:
    fmt = {k: v for k, v in c.items() if not isinstance(v, list)}
    if "command" in c:
        cmd = [str(x).format(**fmt) for x in c["command"]]
    else:
        cmd = mc_command() + ["run", c["spec"], "-n", str(c["n"]), "--out", c["out"]]
        if "seed" in c:
            cmd += ["--seed", str(c["seed"])]
        if "jobs" in c:
            cmd += ["--jobs", str(c["jobs"])]
        if "design" in c:
            cmd += ["--design", c["design"]]
        if c.get("base"):  # the spec's base case overridden (mc run --base)
            cmd += ["--base", c["base"]]
        if "resume" in c:
            cmd += ["--resume" if c["resume"] else "--no-resume"]
        if c.get("until_decided"):  # sequential stopping; the verdict is the check stage's
            cmd += ["--until-decided"]
        if level is not None:  # the level: mc run warns when n cannot reach PASS at it (and stops by it)
            cmd += ["--max-failure-rate", repr(level[0]), "--confidence", repr(level[1])]
        if "requirements" in c:
            cmd += ["--requirements", c["requirements"]]
    cmd += [str(x).format(**fmt) for x in c.get("args", [])]
    rc = _call("run", cmd)
    if rc is None:
        return 2
    decided = c.get("until_decided") and rc == 1 and (Path(c["out"]) / "sequential.json").is_file()
    if rc != 0 and not decided:  # --until-decided exits 1 on FAIL / undecided: a verdict, not a break
        _say(f"run: exited {rc}: stage broken")
        return 2
    if not Path(c["out"]).is_dir():
        _say(f"run: {c['out']} was not written: stage broken")
        return 2
    return 0


STAGE_STOP_S = 60.0
"""How long an interrupted pipeline waits for its running stage to keep its work and end (then SIGKILL)."""


def _call(stage: str, cmd: list[str]) -> int | None:
    """Run one stage's command (echoed first); its exit status, or None when it cannot start."""
    _say(f"{stage}: " + " ".join(cmd))
    try:
        proc = subprocess.Popen(cmd)
    except OSError as exc:
        _say(f"{stage}: cannot start: {exc}")
        return None
    try:
        return proc.wait()
    except KeyboardInterrupt as exc:
        # Ctrl-C reached the stage too (one process group); a SIGTERM sent to the pipeline alone is passed on.
        # Either way the stage ends as it would on its own (finished chunks kept) before the pipeline does.
        if isinstance(exc, Terminated) and proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=STAGE_STOP_S)
        except (subprocess.TimeoutExpired, KeyboardInterrupt):
            proc.kill()
            proc.wait()
        raise


def _toml_value(v) -> str:
    """A case field's value as the TOML text ``mc fidelity --set`` parses back."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def _stage_fidelity(c: dict, cfg: dict) -> int:
    """mc fidelity on the campaign when enabled (the failing runs and a sample of the passing ones re-flown with
    ``set``); 0 done or disabled, 2 broken."""
    if not c.get("enabled", False):
        _say("fidelity: skipped (fidelity.enabled = false; make dispersion FIDELITY=1 enables it)")
        return 0
    cmd = mc_command() + ["fidelity", c["campaign"]]
    for k, v in c["set"].items():
        cmd += ["--set", f"{k}={_toml_value(v)}"]
    cmd += ["--passing", str(c.get("passing", 200))]
    if "seed" in c:
        cmd += ["--seed", str(c["seed"])]
    jobs = c.get("jobs", cfg.get("run", {}).get("jobs"))
    if jobs:
        cmd += ["--jobs", str(jobs)]
    req = c.get("requirements") or cfg.get("check", {}).get("requirements")
    if req:
        cmd += ["--requirements", req]
    rc = _call("fidelity", cmd)
    if rc != 0:
        _say(f"fidelity: exited {rc}: stage broken")
        return 2
    return 0


def _stage_sweep(c: dict) -> int:
    """mc sweep, then the verdict of its report: 0 some design point recommended, 1 none."""
    import json

    report = c.get("report") or str(Path(c["out"]) / "report")
    cmd = mc_command() + ["sweep", c["sweep"], "--out", c["out"], "--report", report]
    if "jobs" in c:
        cmd += ["--jobs", str(c["jobs"])]
    rc = _call("sweep", cmd)
    if rc is None:
        return 2
    summary = Path(report) / "sweep_summary.json"
    if rc not in (0, 1) or not summary.is_file():  # mc sweep: 1 = nothing recommended, a verdict
        _say(f"sweep: exited {rc}: stage broken")
        return 2
    rec = json.loads(summary.read_text()).get("recommended", [])
    _say(f"sweep: recommended design points: {', '.join(rec) if rec else 'none'}")
    return 0 if rec else 1


def check_pipeline_program(cfg: dict) -> None:
    """Before the first stage: the nominal program the run stage (or every sweep point) flies deploys the
    formation (:func:`mc.model.nominal.check_deploys`; :class:`mc.errors.NotDeployed`, exit 1)."""
    from mc.model.nominal import check_deploys
    from mc.model.simulate import nominal_program_for

    st = cfg["stages"]
    if "run" in st and "command" not in cfg["run"]:
        from mc.campaign.spec import load_spec

        spec = load_spec(cfg["run"]["spec"], base=cfg["run"].get("base") or None)
        check_deploys(nominal_program_for(spec.base), what=f"{cfg['origin']}: run.spec {spec.origin}")
    if "sweep" in st:
        from mc.campaign.sweep_run import check_sweep_programs, load_sweep

        check_sweep_programs(load_sweep(cfg["sweep"]["sweep"]))


def check_pipeline_outputs(cfg: dict) -> None:
    """Every stage's output path is usable (PathError otherwise), checked before the first stage runs."""
    from mc.analysis.html import REPORT_MANIFEST

    st = cfg["stages"]
    if "run" in st and "command" not in cfg["run"]:
        check_output_dir(cfg["run"]["out"], f"{cfg['origin']}: run.out")
    if "report" in st:
        OwnedDir(cfg["report"]["out"], REPORT_MANIFEST, owner="mc report", what=f"{cfg['origin']}: report.out").check()
    if "sweep" in st:
        from mc.analysis.sweep_report import check_report_dir

        check_output_dir(cfg["sweep"]["out"], f"{cfg['origin']}: sweep.out")
        check_report_dir(cfg["sweep"].get("report") or Path(cfg["sweep"]["out"]) / "report")
    if "check" in st and cfg["check"].get("json"):
        check_output_file(cfg["check"]["json"], f"{cfg['origin']}: check.json")


def run_pipeline(path, overrides=None) -> int:
    """Execute the stages; return the check's exit code (0/1), or 2 when any stage broke."""
    cfg = load_pipeline(path, overrides)
    check_pipeline_outputs(cfg)
    try:  # a level (or its requirements file) that does not parse stops the pipeline before any stage
        for st in ("run", "report", "check"):
            if st in cfg["stages"]:
                pipeline_level(cfg, st)
        if "run" in cfg["stages"] and "command" in cfg["run"]:
            warn_unreachable(cfg)  # mc run warns itself; a replacement command does not
    except McError as exc:
        _say(f"error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
        return 2
    _say(f"{cfg['origin']}: {' -> '.join(cfg['stages'])} ({cfg['name']})")
    try:
        check_pipeline_program(cfg)
    except McError as exc:  # a program that does not deploy: 1; a spec or case that cannot be read: 2
        _say(f"error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
        return exc.exit_code
    for st in cfg["stages"]:
        c = cfg[st]
        try:
            if st == "sweep":
                return _stage_sweep(c)
            if st == "run":
                run_level = pipeline_level(cfg, "run") if "check" in cfg["stages"] or c.get("until_decided") else None
                rc = _stage_run(c, run_level)
                if rc:
                    return 2
            elif st == "fidelity":
                if _stage_fidelity(c, cfg):
                    return 2
            elif st == "report":
                from ..analysis.html import make_report

                make_report(
                    c["campaign"],
                    c["out"],
                    c.get("requirements"),
                    nominal=c.get("nominal"),
                    max_failure_rate=pipeline_level(cfg, "report")[0],
                    confidence=pipeline_level(cfg, "report")[1],
                    n_boot=c.get("n_boot", 100),
                    memory_budget_mb=c.get("memory_mb", 512.0),
                    allow_incomplete=c.get("allow_incomplete", False),
                )
            else:
                from ..analysis.check import check

                rate, conf = pipeline_level(cfg, "check")
                if c.get("placeholder"):
                    _say(
                        f"warning: check.max_failure_rate = {rate:g} is a PLACEHOLDER "
                        "(to be set from the measured failure rate of the default spec plus a margin)"
                    )
                res = check(
                    c["campaign"],
                    c.get("requirements"),
                    rate,
                    conf,
                    allow_incomplete=c.get("allow_incomplete", False),
                )
                if c.get("json"):
                    write_text_atomic(res.to_json(), c["json"])
                _say(f"check: exit {res.exit_code}")
                if c.get("baseline"):
                    return max(res.exit_code, _compare_baseline(c, conf))
                return res.exit_code
        except McError as exc:
            _say(f"{st}: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
            return exc.exit_code if isinstance(exc, NotDeployed) else 2  # a design that does not deploy: 1
        except Exception:  # a crashed stage is a broken pipeline, never a verdict
            _say(f"{st}: crashed:\n{traceback.format_exc()}")
            return 2
    return 2  # unreachable: the last stage is check
