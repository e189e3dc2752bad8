"""Campaign datasets for the report tests and benchmarks, made by mc.campaign.run_campaign with
mc.campaign.fake.SyntheticRunner in place of the simulator (the one dataset dialect).

    python tests/helpers/fake_campaign.py runs/fake -n 500

``make_fake_campaign(path, n, violate={kind: [run ids]})`` plants known requirement
violations so that tests know k exactly; ``expected_failures(info)`` gives k per check name
of pipelines/requirements.toml.  ``make_saltelli_campaign`` alone writes its files by hand: its
inputs x_1..x_3 of the Ishigami function are no case parameters.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from mc.campaign.api import run_campaign
from mc.campaign.writing import _base_case_table
from mc.campaign.fake import SyntheticRunner
from mc.campaign.spec import case_to_dict
from mc.model.case import load_case

# kind of planted violation -> check name in pipelines/requirements.toml
VIOLATION_CHECK = {
    "failed": (),  # fails every check
    "not_formed": ("formed",),
    "short_tether": ("tether_length",),
    "spread": ("equilateral", "tether_length"),
    "spin": ("final_spin",),
    "alpha": ("alpha_bounded",),
    "alpha_prev": ("alpha_prev_bounded",),
    "slack": ("no_slack",),
    "collision": ("no_collision",),
    "reel_push": ("reel_push",),
    "reel_brake": ("reel_brake",),
    "reel_power": ("reel_power",),
}
CHECK_NAMES = [
    "completed",
    "formed",
    "tether_length",
    "equilateral",
    "final_spin",
    "alpha_bounded",
    "alpha_prev_bounded",
    "no_slack",
    "no_collision",
    "reel_push",
    "reel_brake",
    "reel_power",
]


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _chunk_record(index: int, a: int, b: int, summary_file: Path, n_failed: int) -> dict:
    """A chunk's record as mc.campaign writes it into the manifest."""
    part = {
        "file": f"summary/{summary_file.name}",
        "sha256": _sha(summary_file),
        "bytes": summary_file.stat().st_size,
        "rows": b - a,
    }
    return {
        "index": index,
        "run_start": a,
        "run_stop": b,
        "rows": b - a,
        "n_failed": n_failed,
        "summary": part,
        "history": None,
    }


def restamp(path) -> None:
    """Record again the checksums of a campaign's parts after a test edited one in place on purpose (the
    readers refuse a part whose checksum differs from its record, as --resume does)."""
    path = Path(path)

    def fix(rec: dict) -> None:
        for key in ("summary", "history"):
            part = rec.get(key)
            if part:
                f = path / part["file"]
                part.update(sha256=_sha(f), bytes=f.stat().st_size)

    mf = path / "manifest.json"
    man = json.loads(mf.read_text())
    for rec in man.get("chunks", []):  # a manifest of the older format holds the records too
        fix(rec)
    mf.write_text(json.dumps(man))
    for cf in sorted((path / "chunks").glob("chunk-*.json")):
        rec = json.loads(cf.read_text())
        fix(rec)
        cf.write_text(json.dumps(rec))


def chunk_list(out: Path) -> list[dict]:
    """The completion records of a campaign's chunks (``chunks/``), in chunk order; the manifest holds none
    (it names the folder, ``chunk_records``), and its counts are their sums."""
    from mc.campaign.dataset_store import CHUNK_RECORDS_KEY, load_chunk_records, read_manifest

    recs = [r for _, r in sorted(load_chunk_records(out).items())]
    m = read_manifest(out)
    assert "chunks" not in m and m[CHUNK_RECORDS_KEY] == "chunks"
    assert m["counts"]["chunks_done"] == len(recs) and m["counts"]["runs_done"] == sum(r["rows"] for r in recs)
    return recs


def real_manifest(
    path: Path,
    *,
    n: int,
    seed: int,
    design: str,
    chunk_size: int,
    inputs: list[str],
    chunks: list[dict],
    histories: bool,
    saltelli_problem=None,
    second_order=None,
) -> dict:
    """The keys of the manifest that mc.campaign.run_campaign writes (the one dataset dialect), for a
    synthetic campaign whose files this module writes itself."""
    from mc.campaign.dataset_store import FORMAT, software_versions

    text = '# synthetic campaign (tests/helpers/fake_campaign.py)\nbase = "paper_table"\n'
    n_runs = sum(c["rows"] for c in chunks)
    return {
        "format": FORMAT,
        "name": path.name,
        "status": "complete",
        "n": n,
        "n_runs": n_runs,
        "design": design,
        "seed": seed,
        "chunk_size": chunk_size,
        "n_chunks": len(chunks),
        "history": "all" if histories else "none",
        "spec": {"origin": "synthetic", "name": path.name, "base": "paper_table", "text": text},
        "base_case": case_to_dict(load_case("paper_table")),
        "base_case_table": _base_case_table(load_case("paper_table")),
        "columns": {"inputs": list(inputs), "outputs": [], "unit_columns": [], "nondeterministic": ["wall_s"]},
        "saltelli_problem": saltelli_problem,
        "second_order": second_order,
        "software": {**software_versions(), "git_revision": None, "git_dirty": None},
        "counts": {"runs_done": n_runs, "runs_failed": sum(c["n_failed"] for c in chunks), "chunks_done": len(chunks)},
        "chunks": chunks,
        "nominal": None,
    }


# the dispersions of the synthetic campaigns.  E_Pa is dispersed below float64 resolution (sigma 1e-9 Pa, ulp
# of 25e9 is 4e-6): an input column whose values are all equal, which the sensitivity analysis must drop
SPEC = """base = "paper_table"
[params]
masses_kg = { dist = "normal", mean = 10.0, sigma = 0.2, truncate_sigma = 4 }
omega0_radps = { dist = "normal", mean = [0, 0, 0.1], sigma = 0.005, truncate_sigma = 4 }
dD_over_D = { dist = "uniform", low = 0.0, high = 0.1 }
inertia_asym = { dist = "uniform", low = 0.0, high = 0.1 }
thrust_N = { dist = "normal", mean = 1.0, sigma = 0.03, truncate_sigma = 4 }
phi_deg = { dist = "normal", mean = 100.0, sigma = 1.0, truncate_sigma = 4 }
t_e_s = { dist = "normal", mean = 150.0, sigma = 2.0, truncate_sigma = 4 }
E_Pa = { dist = "normal", mean = 25e9, sigma = 1e-9, low = 1e9, high = 5e10 }
m_e_kg = { dist = "normal", mean = 0.2, sigma = 0.01, truncate_sigma = 4 }
"""


def make_fake_campaign(
    path,
    n: int = 200,
    *,
    seed: int = 0,
    n_t: int = 41,
    violate: dict | None = None,
    chunk_size: int = 64,
    design: str = "random",
    histories: bool = True,
    resume: bool = False,
) -> dict:
    """Run a synthetic campaign into ``path``; returns info (path, n, violate, t, nominal path, summary).
    resume: as run_campaign's (True: an identical existing campaign is kept as it is)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    violate = {k: sorted(int(i) for i in v) for k, v in (violate or {}).items()}
    spec = path.parent / f"{path.name}.spec.toml"
    spec.write_text(SPEC)
    runner = SyntheticRunner(seed=seed, n_out=n_t, violate=tuple((k, tuple(v)) for k, v in violate.items()))
    run_campaign(
        spec,
        n,
        path,
        seed=seed,
        design=design,
        chunk_size=chunk_size,
        runner=runner,
        progress="none",
        history="all" if histories else "none",
        resume=resume,
    )
    summary = pd.concat(
        [pq.read_table(f).to_pandas() for f in sorted((path / "summary").glob("*.parquet"))], ignore_index=True
    )
    nominal = path / "nominal.parquet"
    t = np.linspace(0.0, load_case("paper_table").t_end_s, n_t)
    return {
        "path": path,
        "n": n,
        "violate": violate,
        "t": t,
        "summary": summary,
        "nominal": nominal if nominal.is_file() else None,
    }


def expected_failures(info: dict) -> dict:
    """k per check name (and 'overall') implied by the planted violations."""
    v = info["violate"]
    failed = set(v.get("failed", []))
    k = {}
    allbad = set(failed)
    for name in CHECK_NAMES:
        ids = set(failed)
        for kind, chks in VIOLATION_CHECK.items():
            if name in chks:
                ids |= set(v.get(kind, []))
        k[name] = len(ids)
        allbad |= ids
    k["overall"] = len(allbad)
    return k


def ishigami(X: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])


def make_saltelli_campaign(
    path, N: int = 1024, *, seed: int = 1, calc_second_order: bool = True, extra_constant: bool = True
) -> dict:
    """A 'saltelli' campaign whose omega_final is the Ishigami function of x_1..x_3 in [-pi, pi]
    (rows in Saltelli sample order, run_id = row)."""
    from SALib.sample import sobol as sobol_sample

    path = Path(path)
    (path / "summary").mkdir(parents=True, exist_ok=True)
    problem = {"num_vars": 3, "names": ["x_1", "x_2", "x_3"], "bounds": [[-math.pi, math.pi]] * 3}
    X = sobol_sample.sample(problem, N, calc_second_order=calc_second_order, seed=seed)
    n = X.shape[0]
    y = ishigami(X)
    df = pd.DataFrame({"run_id": np.arange(n, dtype=np.int64), "seed": np.arange(n), "status": 0, "fail_reason": ""})
    for j, nm in enumerate(problem["names"]):
        df[nm] = X[:, j]
    if extra_constant:
        df["E_Pa"] = 25e9
    df["omega_final"] = y
    df["alpha_max_deg"] = 5.0 + X[:, 0] ** 2
    df["formed"] = True
    f = path / "summary" / "part-00000.parquet"
    pq.write_table(pa.Table.from_pandas(df, preserve_index=False), f)
    manifest = real_manifest(
        path,
        n=n,
        seed=seed,
        design="saltelli",
        chunk_size=n,
        inputs=problem["names"] + (["E_Pa"] if extra_constant else []),
        chunks=[_chunk_record(0, 0, n, f, 0)],
        histories=False,
        saltelli_problem=problem,
        second_order=calc_second_order,
    )
    (path / "manifest.json").write_text(json.dumps(manifest))
    return {"path": path, "n": n, "N": N, "problem": problem}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("-n", type=int, default=500)
    ap.add_argument("--n-t", type=int, default=401)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--chunk-size", type=int, default=1000)
    a = ap.parse_args()
    info = make_fake_campaign(
        a.out,
        a.n,
        seed=a.seed,
        n_t=a.n_t,
        chunk_size=a.chunk_size,
        violate={"failed": [3, 17], "spin": [5], "slack": [8]},
        resume=True,
    )
    print(f"wrote {info['path']} (n={a.n})")
