"""Design sweeps: one dispersion campaign per design point, with common random numbers (``mc sweep``).

The sweep file and its syntax: :mod:`mc.campaign.sweep_spec`.

Each design point is the base case with the point's values; it flies **its own nominal program**
(the program of the point's undispersed base case), so program-only parameters are design choices
here, not scatter.  **Common random numbers**: every point runs the same spec with the same seed, n
and sampling design, so run i draws the same unit-hypercube sample -- hence the same dispersion
values, unless the design parameter is itself dispersed around the point's value -- at every point,
and differences between points are paired.

**Sequential points and adaptive refinement** (``until_decided``, ``refine``): a point's campaign
stops as soon as the anytime-valid sequential test (:class:`mc.analysis.stats.SequentialTest`, the
rule of ``mc run --until-decided``) decides PASS or FAIL on the point's own requirements, so a
failing point costs a few dozen runs and a passing one ~330 at 1 %; its looks and verdict are
written to the point's ``sequential.json`` and the sweep manifest.  The runs stay common random
numbers: run i of every point draws the same sample, so two points share the prefix of run ids the
shorter one ran.  With ``refine = R`` the grid's values are the coarse grid of a finer one with
2^R - 1 equally spaced values between neighbours; after each level every grid cell whose corners
(the points at the current spacing) do not all have the same verdict gets the points of the next
spacing inside it (edge midpoints, face and cell centres), and only those are run.  The points
found so are a deterministic function of the sweep file and the results, so the same command
resumes them.  The sequential test itself is supplied by the caller (``stop_for``: the CLI builds it
from the analysis layer's requirements and test), keeping this module below the analysis layer.

Dataset: ``OUT/sweep.json`` (the sweep's manifest: sweep text, points, their base cases and nominal
program summaries, per-point campaign counts) and ``OUT/points/pNNN/``, one ordinary campaign
(:func:`mc.campaign.api.run_campaign`) per point.  Re-running resumes point by point and, inside a
point, chunk by chunk with ``mc run``'s guarantees; a changed sweep file is refused.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path


from mc.model.case import Case
from mc.paths import check_output_dir, make_dirs, write_json_atomic

from . import dataset_store as ds
from .dataset_store import SWEEP_MANIFEST
from .api import CampaignOptions, run_campaign
from .execute import CampaignError
from .spec import case_to_dict
from .sweep_spec import (
    NOMINAL_FIELDS,
    Sweep,
    SweepError,
    SweepPoint,
    _base_of,
    _make_point,
    _point_label,
    load_sweep,
    parse_sweep,
    point_spec,
    refine_points,
    sequential_sweep,
)

__all__ = [
    "SweepError",
    "Sweep",
    "SweepPoint",
    "load_sweep",
    "parse_sweep",
    "run_sweep",
    "check_sweep_programs",
    "point_spec",
    "refine_points",
    "sequential_sweep",
    "SWEEP_MANIFEST",
    "POINTS_DIR",
    "NOMINAL_FIELDS",
]

POINTS_DIR = "points"
SWEEP_FORMAT = 1


def _nominal_summary(case: Case) -> dict:
    from mc.model.simulate import nominal_program_for

    s = dataclasses.asdict(nominal_program_for(case).summary)
    return {k: s[k] for k in NOMINAL_FIELDS if k in s}


def check_sweep_programs(sweep: Sweep) -> None:
    """Refuse a sweep whose design point has a nominal program that does not deploy.

    Every point's program is checked (:func:`mc.model.nominal.check_deploys`) before any point runs; the
    first that does not deploy is refused, named by its label.  Points added by refinement are checked
    when their campaign is planned.

    Parameters
    ----------
    sweep : Sweep
        The sweep.

    Raises
    ------
    mc.errors.NotDeployed
        A point's program does not deploy the formation (exit 1).
    """
    from mc.model.nominal import check_deploys
    from mc.model.simulate import nominal_program_for

    for p in sweep.points:
        check_deploys(
            nominal_program_for(p.case),
            what=f"{sweep.origin}: point {p.index + 1} ({_point_label(p.values)})",
        )


def _write_manifest(obj: dict, path: Path) -> None:
    write_json_atomic(obj, path)


def _old_sweep_manifest(out: Path, ident: str, resume: bool) -> dict | None:
    """The manifest of the sweep in ``out`` (None: a new sweep); refuses what may not be touched."""
    mpath = out / SWEEP_MANIFEST
    old = None
    if mpath.exists():
        try:
            old = json.loads(mpath.read_text())
        except (OSError, ValueError) as exc:
            raise CampaignError(f"{mpath}: unreadable sweep manifest: {exc}") from None
        if not resume:
            raise CampaignError(f"{out}: already holds a sweep; pass --resume to continue it, or another --out")
        if old.get("identity") != ident:
            raise CampaignError(
                f"{out}: the sweep file differs from the one this sweep was made with "
                f"(points, spec, n, seed or design changed); refusing to mix; use another --out"
            )
    elif out.exists() and (not out.is_dir() or any(not _fresh_entry(q) for q in out.iterdir())):
        raise CampaignError(f"{out}: exists and is not a sweep (no {SWEEP_MANIFEST}); choose another --out")
    return old


def _fresh_entry(q: Path) -> bool:
    """What a new sweep's folder holds before its manifest: its lock and an empty points/ folder."""
    return q.name == ds.LOCK or (q.name == POINTS_DIR and q.is_dir() and not any(q.iterdir()))


def _point_options(sweep: Sweep, jobs: int, backend: str, run_budget) -> CampaignOptions:
    """The campaign options of every design point (each resumed where it stopped)."""
    return CampaignOptions(
        seed=sweep.seed,
        design=sweep.dispersion_design,
        jobs=jobs,
        backend=backend,
        resume=True,
        chunk_size=sweep.chunk_size,
        history=sweep.history,
        run_budget=run_budget,
        resume_hint="run the same mc sweep command again to continue (it resumes point by point)",
    )


def _point_record(p: SweepPoint, old_pts: dict[int, dict]) -> dict:
    """The sweep manifest's record of a point; what an earlier call found for it is kept (same values)."""
    rec = old_pts.get(p.index) or {}
    if rec and rec.get("values") != p.values:
        rec = {}
    return {
        "index": p.index,
        "dir": f"{POINTS_DIR}/{p.dirname}",
        "values": p.values,
        "label": _point_label(p.values),
        "fine": list(p.fine),
        "level": 0,
        "base_case": case_to_dict(p.case),
        "nominal": rec.get("nominal"),
        "status": rec.get("status", "pending"),
        "counts": rec.get("counts"),
        "sequential": rec.get("sequential"),
    }


def _refined_points(sweep: Sweep, points: list[SweepPoint], pts: list[dict], level: int) -> list[SweepPoint]:
    """The points that refinement ``level`` adds where the verdicts of a cell's corners differ."""
    fields = {f.name: f for f in dataclasses.fields(Case)}
    known = {p.fine: p for p in points}
    verdicts = {p.fine: (r.get("sequential") or {}).get("verdict") for p, r in zip(points, pts)}
    base_case = _base_of(sweep)
    new = []
    for q in refine_points(sweep, known, verdicts, level):
        row = {nm: sweep.value_at(a, q[a]) for a, nm in enumerate(sweep.params)}
        new.append(_make_point(len(points) + len(new), row, sweep.params, fields, base_case, sweep.origin, q))
    return new


def run_sweep(
    sweep_or_path,
    out_dir,
    *,
    jobs: int = 1,
    backend: str = "loky",
    resume: bool = True,
    runner=None,
    progress=None,
    run_budget=None,
    nominal=None,
    stop_for=None,
) -> dict:
    """Run (or resume) every design point's campaign under ``out_dir``.

    Refinement (``design.refine``) adds points level by level where the verdicts of a cell's corners
    differ.  Interrupted (Ctrl-C): the manifest says ``incomplete``; the same call resumes.

    Parameters
    ----------
    sweep_or_path : Sweep, str or Path
        The sweep (or its file, ``sweeps/*.toml``).
    out_dir : str or Path
        The sweep folder: ``sweep.json`` and one campaign per point.
    jobs, backend : int, str
        Workers and backend of each point's campaign (as :class:`CampaignOptions`).
    resume : bool
        Continue an existing identical sweep (False: refuse to touch one).
    runner : callable, optional
        As for :func:`run_campaign` (default: the real simulator against each point's own nominal program).
    progress : str, optional
        As for :func:`run_campaign`; ``'none'`` also silences the per-point line.
    run_budget : str, int, dict or None
        Per-run budgets of every point (as :class:`CampaignOptions`).
    nominal : callable, optional
        ``nominal(Case) -> dict`` of :data:`NOMINAL_FIELDS` (default: the nominal program of the point's
        base case; tests with a fake runner pass a stand-in).
    stop_for : callable, optional
        ``stop_for(sweep, point, nominal) -> (stop, state)``, the sequential test of one point
        (``run_campaign(stop=...)``; ``state`` holds ``k``, ``n``, ``verdict`` and the looks); required by
        ``until_decided``; the CLI builds it (:func:`mc.cli.campaign.sequential_stop`).

    Returns
    -------
    dict
        The sweep manifest as written.
    """
    sweep = sweep_or_path if isinstance(sweep_or_path, Sweep) else load_sweep(sweep_or_path)
    if sweep.until_decided and stop_for is None:
        raise CampaignError(f"{sweep.origin}: until_decided: run_sweep needs stop_for (the sequential test)")
    out = check_output_dir(out_dir)
    ident = sweep.identity()
    _old_sweep_manifest(out, ident, resume)
    options = _point_options(sweep, jobs, backend, run_budget)
    _check_point_plans(sweep, out, options, runner)
    if runner is None:
        check_sweep_programs(sweep)  # before the first run of any point (NotDeployed: exit 1)
    make_dirs(out / POINTS_DIR)
    with ds.campaign_lock(out, "mc sweep"):  # issue 29 B.8: a second mc sweep on the folder is refused
        old = _old_sweep_manifest(out, ident, resume)  # again, under the lock
        return _run_sweep_locked(sweep, out, old, ident, options, runner, progress, nominal, stop_for)


def _check_point_plans(sweep: Sweep, out: Path, options: CampaignOptions, runner) -> None:
    """Plan every design point's campaign (its options, history policy, run count and sizes: what
    :func:`mc.campaign.api.plan_campaign` refuses) before the sweep writes anything, so that a bad sweep
    input leaves no ``sweep.json`` nor ``points/`` that would then refuse the corrected file (issue 29 B.7).
    The programs are checked apart (:func:`check_sweep_programs`); nothing runs here."""
    from mc.errors import InputError

    from .api import plan_campaign

    stand_in = runner if runner is not None else _never_run
    for p in sweep.points:
        try:
            plan_campaign(point_spec(sweep, p), sweep.n, out / POINTS_DIR / p.dirname, options, runner=stand_in)
        except InputError as exc:
            msg = str(exc)
            if msg.startswith("--"):  # an option of the point's campaign is a key of the sweep file
                key, _, why = msg[2:].partition(":")
                raise type(exc)(f"{sweep.origin}: {key.replace('-', '_')}:{why}") from None
            raise


def _never_run(case):  # pragma: no cover - a planning stand-in, never called
    raise AssertionError("planning only")


def _run_sweep_locked(sweep, out, old, ident, options: CampaignOptions, runner, progress, nominal, stop_for) -> dict:
    """:func:`run_sweep` once its inputs are checked and the sweep folder is locked; ``options``: every
    point's campaign options (:func:`_point_options`)."""
    mpath = out / SWEEP_MANIFEST
    nominal = nominal or _nominal_summary
    prov, versions = ds.git_revision(), ds.software_versions()
    created = (old or {}).get("created_utc") or ds.utc_now()
    old_pts = {p["index"]: p for p in (old or {}).get("points", [])}
    points: list[SweepPoint] = []
    pts: list[dict] = []

    def add(p: SweepPoint) -> None:
        points.append(p)
        pts.append(_point_record(p, old_pts))

    for p in sweep.points:
        add(p)

    spec_text = Path(sweep.spec_path).read_text()

    def manifest(status: str) -> dict:
        return _sweep_manifest(sweep, out.name, status, created, ident, spec_text, versions, prov, pts)

    _write_manifest(manifest("running"), mpath)
    interrupted = False
    t0 = time.monotonic()

    def run_point(p: SweepPoint, rec: dict) -> bool:
        """One point's campaign; False when interrupted."""
        if rec["nominal"] is None:
            rec["nominal"] = {k: float(v) for k, v in nominal(p.case).items()}
            _write_manifest(manifest("running"), mpath)
        if progress != "none":
            print(f"[mc sweep] point {p.index + 1}/{len(points)} {rec['label']}", file=sys.stderr)
        stop, state = stop_for(sweep, p, rec["nominal"]) if sweep.until_decided else (None, None)
        res = run_campaign(
            point_spec(sweep, p),
            sweep.n,
            out / rec["dir"],
            options,
            runner=runner,
            progress=progress,
            stop=stop,
        )
        _record_point_result(rec, res, stop, state, out / rec["dir"])
        _write_manifest(manifest("running"), mpath)
        return not res.interrupted

    try:
        interrupted = _run_levels(sweep, points, pts, add, run_point)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        done = all(r["status"] == "complete" for r in pts)
        m = manifest("complete" if done and not interrupted else "incomplete")
        m["interrupted"] = interrupted
        m["wall_s_last_call"] = round(time.monotonic() - t0, 3)
        _write_manifest(m, mpath)
    return m


def _record_point_result(rec: dict, res, stop, state, point_dir: Path) -> None:
    """A point's campaign result into its manifest record; a finished sequential point's last look and
    its sequential.json."""
    rec["counts"] = {"runs": res.n_runs, "done": res.n_done, "failed_status": res.n_failed}
    finished = (res.complete or res.stopped) and not res.interrupted
    rec["status"] = "complete" if finished else "incomplete"
    if state is not None and finished:
        if not res.stopped:  # the last look: all n runs
            stop(point_dir, res.n_runs)
        write_json_atomic(state, point_dir / "sequential.json")
        rec["sequential"] = {k: state[k] for k in ("k", "n", "verdict")}


def _run_levels(sweep, points, pts, add, run_point) -> bool:
    """The points level by level: the design's, then each refinement level's new points (add() appends
    a point and its record).  Returns True when a point's campaign was interrupted."""
    queue = list(zip(points, pts))
    level = 0
    while True:
        for p, rec in queue:
            rec["level"] = level
            if not run_point(p, rec):
                return True
        if level >= sweep.refine:
            return False
        queue = []
        for p in _refined_points(sweep, points, pts, level):
            add(p)
            queue.append((p, pts[-1]))
        level += 1
        if not queue:
            return False


def _sweep_manifest(
    sweep: Sweep,
    name: str,
    status: str,
    created: str,
    ident: str,
    spec_text: str,
    versions: dict,
    prov: dict,
    pts: list,
) -> dict:
    """The sweep manifest (``OUT/sweep.json``): the sweep file, spec and requirements texts, the design,
    and one record per point (values, base case, nominal summary, status, counts, sequential verdict)."""
    return {
        "format": SWEEP_FORMAT,
        "kind": "sweep",
        "name": name,
        "status": status,
        "created_utc": created,
        "updated_utc": ds.utc_now(),
        "identity": ident,
        "sweep": {"origin": sweep.origin, "name": sweep.name, "text": sweep.text, "description": sweep.description},
        "spec": {"path": sweep.spec_path, "text": spec_text},
        "requirements": {
            "path": sweep.requirements_path,
            "text": sweep.requirements_text,
            "max_failure_rate": sweep.max_failure_rate,
            "confidence": sweep.confidence,
            "follow_nominal": sweep.follow_nominal,
        },
        "design": {
            "kind": sweep.kind,
            "params": list(sweep.params),
            "units": sweep.units,
            "until_decided": sweep.until_decided,
            "refine": sweep.refine,
            "axes": [list(a) for a in sweep.axes],
        },
        "n": sweep.n,
        "seed": sweep.seed,
        "dispersion_design": sweep.dispersion_design,
        "common_random_numbers": "run i of every point draws the same unit-hypercube sample "
        "(same spec, seed, n and design)"
        + ("; sequential points share the prefix of run ids both ran" if sweep.until_decided else ""),
        "software": {**versions, "git_revision": prov["revision"], "git_dirty": prov["dirty"]},
        "points": pts,
    }
