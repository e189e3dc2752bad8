"""Sweep analysis: robustness of each design point and paired differences between neighbours.

Reads what ``mc sweep`` wrote (``sweep.json`` and one campaign per point) and never the model: each
point's nominal program summary, its requirements and its base case are in the sweep manifest.

Per point: failures k of n per criterion and overall (a run fails overall when it fails any
criterion), the one-sided Clopper-Pearson upper bound at the stated confidence (the ``mc check``
rule) and the verdict PASS (upper bound < allowed rate), FAIL (lower bound > allowed rate) or
INCONCLUSIVE; the fraction of runs in reel stick-slip (``reel_restarts > 0``); percentiles of the
final spin (absolute, and relative to the point's own nominal program), of the peak tension and of the
max alpha after deployment.  Between neighbouring points (along one design parameter, the others
equal): the mean paired difference of each output over the common run ids with its t interval, and
the common-random-numbers variance ratio var(x_b - x_a) / (var(x_a) + var(x_b)) -- the variance of
the paired difference against the variance the same difference would have with independent draws
(1: no gain; 0.1: ten times fewer runs for the same interval).
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from mc.errors import DatasetError, InputError
from mc.outputs import REGIME_COLUMN

from mc.campaign.dataset_store import SWEEP_MANIFEST

from .dataset_reader import open_campaign
from .requirements import Requirements, requirements_from_dict
from .stats import cp_lower, cp_upper


STICKSLIP_COLUMN = REGIME_COLUMN


PERCENTILES = (5, 50, 95)


PAIRED_OUTPUTS = {
    "fail_overall": ("overall failure indicator", "-"),
    "stickslip": ("stick-slip indicator", "-"),
    "spin_rel_pct": ("final spin vs own nominal", "%"),
    "omega_final": ("final spin (absolute)", "1/s"),
    "tension_max_N": ("peak tension", "N"),
    "alpha_max_deg": ("max alpha after deployment", "deg"),
}


class SweepReportError(InputError):
    """A one-line error reading a sweep directory."""


@dataclass
class SweepAnalysis:
    path: Path
    manifest: dict
    params: list[str]
    units: dict
    points: pd.DataFrame  # one row per point: design values, counts, rates, bounds, percentiles
    criteria: list[str]
    paired: pd.DataFrame  # one row per (neighbour pair, output)
    confidence: float
    max_failure_rate: float
    per_run: dict = field(default_factory=dict)  # point index -> per-run frame (run_id, indicators, outputs)

    @property
    def recommended(self) -> pd.DataFrame:
        """The points whose verdict is PASS (none while no point has runs: no verdict column yet)."""
        if "verdict" not in self.points:
            return self.points.iloc[:0]
        return self.points[self.points["verdict"] == "PASS"]


def point_requirements(
    text: str, path, follow_nominal: dict, nominal: dict | None, case: dict | None = None
) -> Requirements:
    """The requirements of one design point.

    The sweep's requirements with the parameters named in ``follow_nominal`` set from the point's own
    nominal program summary (e.g. the final spin band around the point's program spin).  Used by the
    report and by ``mc sweep``'s sequential test alike.

    Parameters
    ----------
    text : str
        The requirements TOML text (as the sweep manifest stores it).
    path : str or Path or None
        Where the text came from, for error messages.
    follow_nominal : dict
        Requirement parameter -> the nominal program summary field it follows.
    nominal : dict or None
        The point's nominal program summary (None: nothing followed).
    case : dict, optional
        The point's base case (``case.X`` names in the requirements resolve against it).

    Returns
    -------
    Requirements
        The point's criteria.
    """
    data = tomllib.loads(text)
    params = dict(data.get("parameters", {}))
    for key, field_ in (follow_nominal or {}).items():
        if nominal is None or field_ not in nominal:
            raise SweepReportError(f"sweep: follow_nominal.{key}: the point has no nominal {field_}")
        params[key] = float(nominal[field_])
    data["parameters"] = params
    context = {"nominal": dict(nominal or {}), "case": dict(case or {})}  # case.X / nominal.X: the point's own
    return requirements_from_dict(data, str(path or "sweep requirements"), context=context, ctx_name="the point")


def _requirements_for(man: dict, nominal: dict | None, case: dict | None = None) -> Requirements | None:
    r = man.get("requirements") or {}
    text = r.get("text") or ""
    if not text:
        return None
    return point_requirements(text, r.get("path"), r.get("follow_nominal") or {}, nominal, case)


def _extra(df: pd.DataFrame, col: str) -> np.ndarray:
    if col in df:
        return pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
    if "extra_json" in df:

        def get(s):
            try:
                return float(json.loads(s).get(col, math.nan)) if s else math.nan
            except (ValueError, TypeError, AttributeError):
                return math.nan

        return np.array([get(s) for s in df["extra_json"]], dtype=float)
    return np.full(len(df), math.nan)


def _two_sided(k: int, n: int, conf: float) -> tuple[float, float]:
    a = (1.0 + conf) / 2.0
    return cp_lower(k, n, a), cp_upper(k, n, a)


def _fmt_value(v) -> str:
    if isinstance(v, list):
        v = v[0] if len(set(v)) == 1 else v
    if isinstance(v, float):
        return "-inf" if v == -math.inf else "inf" if v == math.inf else f"{v:g}"
    return str(v)


def _scalar(v) -> float:
    if isinstance(v, list):
        return float(v[0]) if len(set(v)) == 1 else math.nan
    return float(v)


def analyse_sweep(sweep_dir) -> SweepAnalysis:
    """Per-point statistics and neighbour differences of a sweep folder (complete or not).

    Parameters
    ----------
    sweep_dir : str or Path
        The folder ``mc sweep`` wrote (``sweep.json`` and ``points/pNNN/``).

    Returns
    -------
    SweepAnalysis
        The points table (failures per criterion with bounds, verdicts, stick-slip, output percentiles),
        the paired differences between neighbours, and what the manifest says of the design.

    Raises
    ------
    SweepReportError
        Not a sweep folder, or an unreadable manifest (one line).
    """
    path = Path(sweep_dir)
    man = _read_sweep_manifest(path)
    params = list(man["design"]["params"])
    units = dict(man["design"]["units"])
    conf = float(man["requirements"]["confidence"])
    mfr = float(man["requirements"]["max_failure_rate"])
    rows, per_run, crit_names = [], {}, []
    for pt in man["points"]:
        row, run = _analyse_point(path, man, pt, params, crit_names)
        if run is not None:
            per_run[pt["index"]] = run
        rows.append(row)
    points = pd.DataFrame(rows)
    paired = _paired(points, per_run, params, conf)
    return SweepAnalysis(
        path=path,
        manifest=man,
        params=params,
        units=units,
        points=points,
        criteria=crit_names,
        paired=paired,
        confidence=conf,
        max_failure_rate=mfr,
        per_run=per_run,
    )


def _read_sweep_manifest(path: Path) -> dict:
    """The sweep manifest of ``path``, or a one-line error when there is none or it is unreadable."""
    mp = path / SWEEP_MANIFEST
    if not mp.is_file():
        raise SweepReportError(f"{path}: not a sweep (no {SWEEP_MANIFEST})")
    try:
        man = json.loads(mp.read_text())
    except (OSError, ValueError) as exc:
        raise SweepReportError(f"{mp}: unreadable sweep manifest: {exc}") from None
    what = "not a sweep manifest written by mc sweep"
    if not isinstance(man, dict):  # issue 29 C.10: `[1, 2, 3]` was a TypeError traceback
        raise SweepReportError(f"{mp}: {what} (expected a JSON object, got a {type(man).__name__})")
    for key, kind in {"design": dict, "requirements": dict, "points": list}.items():  # what the analysis reads
        if not isinstance(man.get(key), kind):
            raise SweepReportError(f"{mp}: {what} ({key}: expected a {kind.__name__}, got {man.get(key)!r:.40})")
    if not all(isinstance(pt, dict) for pt in man["points"]):
        raise SweepReportError(f"{mp}: not a sweep manifest written by mc sweep (points: expected objects)")
    return man


def _flew_runs(pt: dict) -> bool:
    """Whether a point's record says its campaign stored runs: not pending, and not a campaign interrupted
    before its first chunk (status incomplete, counts.done 0: the folder holds a manifest and no summary)."""
    status = pt.get("status")
    if status in (None, "pending"):
        return False
    counts = pt.get("counts")
    return not (status == "incomplete" and isinstance(counts, dict) and counts.get("done") == 0)


def _analyse_point(path: Path, man: dict, pt: dict, params: list[str], crit_names: list) -> tuple[dict, object]:
    """One design point's table row and per-run frame (None when its campaign cannot be read yet)."""
    conf = float(man["requirements"]["confidence"])
    mfr = float(man["requirements"]["max_failure_rate"])
    pdir = path / pt["dir"]
    row = {
        "index": pt["index"],
        "label": pt["label"],
        **{p: _scalar(pt["values"][p]) for p in params},
        **{f"{p}__text": _fmt_value(pt["values"][p]) for p in params},
        "status": pt.get("status"),
    }
    nom = pt.get("nominal") or {}
    row["nominal_omega_final"] = float(nom.get("omega_final", math.nan))
    try:
        camp = open_campaign(pdir)
    except (InputError, DatasetError) as exc:
        if _flew_runs(pt):  # it ran: a missing or damaged folder is no "no runs yet"
            raise SweepReportError(
                f"{path}: point {pt['index'] + 1} ({pt['label']}) is {pt.get('status')} in {SWEEP_MANIFEST}, "
                f"but its campaign cannot be read: {str(exc).splitlines()[0]}; run the same mc sweep again "
                f"to repair it"
            ) from None
        row["n"] = 0
        return row, None
    df = camp.summary
    ok = camp.ok
    n = len(df)
    row["n"] = n
    row["n_incomplete_status"] = int((~ok).sum())
    reqs = _requirements_for(man, nom, pt.get("base_case"))
    run = pd.DataFrame({"run_id": df["run_id"].to_numpy()})
    any_fail = np.zeros(n, bool)
    if reqs is not None:
        any_fail = _criteria_failures(reqs, df, run, row, any_fail, conf, crit_names)
    run["fail_overall"] = any_fail.astype(float)
    k = int(any_fail.sum())
    lo, hi = _two_sided(k, n, conf)
    up1, lo1 = cp_upper(k, n, conf), cp_lower(k, n, conf)
    row.update(
        {
            "k_overall": k,
            "rate_overall": k / n if n else math.nan,
            "lo_overall": lo,
            "hi_overall": hi,
            "upper_1sided": up1,
            "lower_1sided": lo1,
            "verdict": ("PASS" if up1 < mfr else "FAIL" if lo1 > mfr else "INCONCLUSIVE") if reqs is not None else "-",
            "verdict_rule": "fixed-N Clopper-Pearson",
        }
    )
    seq = pt.get("sequential") or {}
    if seq.get("verdict"):  # a sequential point: its anytime-valid verdict (a fixed-N bound after
        row.update(
            verdict=seq["verdict"],
            verdict_rule="sequential",  # looks would over-claim)
            n_sequential=int(seq["n"]),
            k_sequential=int(seq["k"]),
        )
    row["level"] = int(pt.get("level", 0))
    _stickslip_stats(df, run, row, conf)
    _output_stats(df, ok, run, row)
    return row, run


def _criteria_failures(reqs, df, run, row, any_fail, conf, crit_names) -> np.ndarray:
    """Per-criterion failure indicators into ``run`` and counts and bounds into ``row``; the overall indicator."""
    n = len(df)
    for c in reqs.criteria:
        fail = ~c.passes(df)
        any_fail |= fail
        run[f"fail_{c.name}"] = fail.astype(float)
        if c.name not in crit_names:
            crit_names.append(c.name)
        k = int(fail.sum())
        lo, hi = _two_sided(k, n, conf)
        row.update(
            {
                f"k_{c.name}": k,
                f"rate_{c.name}": k / n if n else math.nan,
                f"lo_{c.name}": lo,
                f"hi_{c.name}": hi,
            }
        )
    return any_fail


def _stickslip_stats(df, run, row, conf) -> None:
    """The stick-slip indicator into ``run`` and its count, rate and two-sided bounds into ``row``."""
    restarts = _extra(df, STICKSLIP_COLUMN)
    ss = np.where(np.isfinite(restarts), restarts > 0, np.nan)
    run["stickslip"] = ss
    kss, nss = int(np.nansum(ss)), int(np.isfinite(ss).sum())
    lo, hi = _two_sided(kss, nss, conf)
    row.update(
        {
            "k_stickslip": kss,
            "n_stickslip": nss,
            "rate_stickslip": kss / nss if nss else math.nan,
            "lo_stickslip": lo,
            "hi_stickslip": hi,
        }
    )


def _output_stats(df, ok, run, row) -> None:
    """Final spin, peak tension and max alpha per run into ``run`` and their percentiles into ``row``."""
    n = len(df)
    om = np.where(ok, pd.to_numeric(df["omega_final"], errors="coerce").to_numpy(dtype=float), np.nan)
    run["omega_final"] = om
    run["spin_rel_pct"] = 100.0 * (om / row["nominal_omega_final"] - 1.0)
    run["tension_max_N"] = np.where(ok, pd.to_numeric(df["tension_max_N"], errors="coerce").to_numpy(float), np.nan)
    # "after deployment" is undefined when the point's program never settles (t_settle NaN): no value, not 0
    settled = np.isfinite(_extra(df, "t_settle_s")) if "t_settle_s" in df else np.ones(n, bool)
    run["alpha_max_deg"] = np.where(
        ok & settled, pd.to_numeric(df["alpha_max_deg"], errors="coerce").to_numpy(float), np.nan
    )
    for col in ("omega_final", "spin_rel_pct", "tension_max_N", "alpha_max_deg"):
        x = run[col].to_numpy()
        x = x[np.isfinite(x)]
        for q in PERCENTILES:
            row[f"{col}_p{q}"] = float(np.percentile(x, q)) if x.size else math.nan


def _neighbours(points: pd.DataFrame, params: list[str], p: str) -> list[tuple[int, int]]:
    """Pairs of point indices adjacent along p with every other design parameter equal (grid designs)."""
    others = [q for q in params if q != p]
    pairs = []
    key = (lambda r: tuple(r[f"{q}__text"] for q in others)) if others else (lambda r: ())
    groups: dict = {}
    for _, r in points.iterrows():
        groups.setdefault(key(r), []).append(r)
    for rs in groups.values():
        rs = sorted(rs, key=lambda r: r[p] if math.isfinite(r[p]) else (-1e300 if r[p] < 0 else 1e300))
        pairs += [(int(a["index"]), int(b["index"])) for a, b in zip(rs[:-1], rs[1:])]
    return pairs


def _paired(points: pd.DataFrame, per_run: dict, params: list[str], conf: float) -> pd.DataFrame:
    rows = []
    if points.empty:
        return pd.DataFrame(rows)
    lab = dict(zip(points["index"], points["label"]))
    for p in params:
        for a, b in _neighbours(points, params, p):
            if a not in per_run or b not in per_run:
                continue
            m = per_run[a].merge(per_run[b], on="run_id", suffixes=("_a", "_b"))
            for out, (title, unit) in PAIRED_OUTPUTS.items():
                xa, xb = m[f"{out}_a"].to_numpy(dtype=float), m[f"{out}_b"].to_numpy(dtype=float)
                fin = np.isfinite(xa) & np.isfinite(xb)
                xa, xb = xa[fin], xb[fin]
                n = int(xa.size)
                if n < 2:
                    continue
                d = xb - xa
                mean, sd = float(d.mean()), float(d.std(ddof=1))
                half = float(stats.t.ppf((1 + conf) / 2, n - 1) * sd / math.sqrt(n))
                v_ind = float(xa.var(ddof=1) + xb.var(ddof=1))
                rows.append(
                    {
                        "param": p,
                        "a": a,
                        "b": b,
                        "label_a": lab[a],
                        "label_b": lab[b],
                        "output": out,
                        "title": title,
                        "unit": unit,
                        "n_pairs": n,
                        "mean_diff": mean,
                        "ci_low": mean - half,
                        "ci_high": mean + half,
                        "half_width_independent": float(stats.t.ppf((1 + conf) / 2, n - 1) * math.sqrt(v_ind / n)),
                        "var_paired": sd * sd,
                        "var_independent": v_ind,
                        "variance_ratio": sd * sd / v_ind if v_ind > 0 else math.nan,
                    }
                )
    return pd.DataFrame(rows)
