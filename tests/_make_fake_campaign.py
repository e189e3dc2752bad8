"""Synthetic campaign datasets with the layout mc.campaign writes (runs/<name>/), for the
report tests and benchmarks.  Nothing here runs the simulator.

    python tests/_make_fake_campaign.py runs/fake -n 500

``make_fake_campaign(path, n, violate={kind: [run ids]})`` plants known requirement
violations so that tests know k exactly; ``expected_failures(info)`` gives k per check name
of pipelines/requirements.toml.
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

from mc.campaign.spec import case_to_dict
from mc.campaign.api import _base_case_table
from mc.model.case import load_case

OMEGA_NOM = 0.0151
L_D = 500.0
T_END = 2000.0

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
}
CHECK_NAMES = ["completed", "formed", "tether_length", "equilateral", "final_spin", "alpha_bounded",
               "alpha_prev_bounded", "no_slack", "no_collision"]


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _chunk_record(index: int, a: int, b: int, summary_file: Path, n_failed: int) -> dict:
    """A chunk's record as mc.campaign writes it into the manifest."""
    part = {"file": f"summary/{summary_file.name}", "sha256": _sha(summary_file),
            "bytes": summary_file.stat().st_size, "rows": b - a}
    return {"index": index, "run_start": a, "run_stop": b, "rows": b - a, "n_failed": n_failed,
            "summary": part, "history": None}


def real_manifest(path: Path, *, n: int, seed: int, design: str, chunk_size: int, inputs: list[str],
                  chunks: list[dict], histories: bool, saltelli_problem=None, second_order=None) -> dict:
    """The keys of the manifest that mc.campaign.run_campaign writes (the one dataset dialect), for a
    synthetic campaign whose files this module writes itself."""
    from mc.campaign.dataset import FORMAT, software_versions
    text = "# synthetic campaign (tests/_make_fake_campaign.py)\nbase = \"paper_table\"\n"
    n_runs = sum(c["rows"] for c in chunks)
    return {
        "format": FORMAT, "name": path.name, "status": "complete", "n": n, "n_runs": n_runs, "design": design,
        "seed": seed, "chunk_size": chunk_size, "n_chunks": len(chunks), "history": "all" if histories else "none",
        "spec": {"origin": "synthetic", "name": path.name, "base": "paper_table", "text": text},
        "base_case": case_to_dict(load_case("paper_table")),
        "base_case_table": _base_case_table(load_case("paper_table")),
        "columns": {"inputs": list(inputs), "outputs": [], "unit_columns": [], "nondeterministic": ["wall_s"]},
        "saltelli_problem": saltelli_problem, "second_order": second_order,
        "software": {**software_versions(), "git_revision": None, "git_dirty": None},
        "counts": {"runs_done": n_runs, "runs_failed": sum(c["n_failed"] for c in chunks), "chunks_done": len(chunks)},
        "chunks": chunks, "nominal": None,
    }


def sample_inputs(n: int, rng: np.random.Generator) -> pd.DataFrame:
    d = {}
    for k in (1, 2, 3):
        d[f"masses_kg_{k}"] = rng.normal(10.0, 0.2, n)
    d["omega0_radps_1"] = rng.normal(0.0, 0.005, n)
    d["omega0_radps_2"] = rng.normal(0.0, 0.005, n)
    d["omega0_radps_3"] = rng.normal(0.1, 0.005, n)
    for k in (1, 2, 3):
        d[f"dD_over_D_{k}"] = rng.uniform(0.0, 0.1, n)
    for k in (1, 2, 3):
        d[f"inertia_asym_{k}"] = rng.uniform(0.0, 0.1, n)
    for k in (1, 2, 3):
        d[f"thrust_N_{k}"] = rng.normal(1.0, 0.03, n)
    for k in (1, 2, 3):
        d[f"phi_deg_{k}"] = rng.normal(100.0, 1.0, n)
    d["t_e_s"] = rng.normal(150.0, 2.0, n)
    d["E_Pa"] = np.full(n, 25e9)  # constant input: must be dropped by the sensitivity analysis
    d["m_e_kg"] = rng.normal(0.2, 0.01, n)
    return pd.DataFrame(d)


def outputs_from_inputs(x: pd.DataFrame, rng: np.random.Generator) -> pd.DataFrame:
    n = len(x)
    thrust = x[["thrust_N_1", "thrust_N_2", "thrust_N_3"]].to_numpy().mean(axis=1)
    omega = OMEGA_NOM * (1.0 + 0.6 * (x["omega0_radps_3"].to_numpy() - 0.1) / 0.1
                         + 0.8 * (thrust - 1.0) + 0.6 * (x["t_e_s"].to_numpy() - 150.0) / 150.0
                         + 0.004 * rng.standard_normal(n))
    sides = L_D * (1.0 + 0.0015 * rng.standard_normal((n, 3)))
    dd = x[["dD_over_D_1", "dD_over_D_2", "dD_over_D_3"]].to_numpy().mean(axis=1)
    ia = x[["inertia_asym_1", "inertia_asym_2", "inertia_asym_3"]].to_numpy().mean(axis=1)
    amax = 4.0 + 80.0 * dd + np.abs(rng.normal(0, 1.0, n))
    apmax = 2.0 + 60.0 * ia + np.abs(rng.normal(0, 1.0, n))
    out = pd.DataFrame({
        "omega_final": omega,
        "omega_final_rel": omega - 1.1068e-3,
        "side_final_1": sides[:, 0], "side_final_2": sides[:, 1], "side_final_3": sides[:, 2],
        "alpha_max_deg": amax, "alpha_prev_dev_max_deg": apmax,
        "alpha_max_all_deg": amax + 20.0, "alpha_prev_dev_max_all_deg": apmax + 15.0,
        "tension_max_N": 1.0 + 0.5 * (thrust - 1.0) + 0.05 * np.abs(rng.standard_normal(n)),
        "tension_min_after_deploy_N": 0.05 + 2.0 * (omega - OMEGA_NOM) + 0.002 * rng.standard_normal(n),
        "slack_events_after_deploy": np.zeros(n, np.int64),
        "dist_min_m": 0.6 + 0.05 * rng.standard_normal(n),
        "formed": np.ones(n, bool),
        "steps": rng.integers(2000, 4000, n),
        "rejected": rng.integers(0, 50, n),
        "rhs_evals": rng.integers(12000, 24000, n),
        "wall_s": rng.uniform(1.0, 3.0, n),
    })
    # stick-slip diagnostics and reel demand (mc/outputs.py), driven by the thrust scatter as in the real
    # campaigns: most runs slack during deployment
    spread = x[["thrust_N_1", "thrust_N_2", "thrust_N_3"]].to_numpy().std(axis=1)
    slack = np.where(spread > 0.01, rng.poisson(3e4, n), 0).astype(np.int64)
    out["slack_events_total"] = slack
    out["stickslip_duration_s"] = np.where(slack > 0, rng.uniform(100.0, 200.0, n), 0.0)
    out["reel_restarts"] = slack + rng.integers(50, 250, n)
    for k in (1, 2, 3):
        out[f"reel_push_max_{k}_N"] = np.where(slack > 0, rng.uniform(200.0, 400.0, n), 1e-4)
        out[f"reel_brake_max_{k}_N"] = rng.uniform(1.0, 5.0, n)
        out[f"reel_rate_max_{k}_mps"] = rng.uniform(4.0, 11.0, n)
        out[f"reel_power_max_{k}_W"] = rng.uniform(4.0, 3000.0, n)
    return out


def _apply_violations(df: pd.DataFrame, violate: dict) -> None:
    idx = {int(r): i for i, r in enumerate(df["run_id"].to_numpy())}
    for kind, ids in violate.items():
        rows = [idx[int(r)] for r in ids]
        if not rows:
            continue
        if kind == "failed":
            df.loc[rows, "status"] = 3
            df.loc[rows, "fail_reason"] = "max_steps exceeded (synthetic)"
            outs = [c for c in df.columns if c in _OUTPUT_COLS and c not in ("formed", "steps", "rejected",
                                                                              "rhs_evals", "wall_s",
                                                                              "slack_events_after_deploy")]
            df.loc[rows, outs] = np.nan
            df.loc[rows, "formed"] = False
        elif kind == "not_formed":
            df.loc[rows, "formed"] = False
        elif kind == "short_tether":
            df.loc[rows, ["side_final_1", "side_final_2", "side_final_3"]] = L_D * 0.9  # equal: not spread
        elif kind == "spread":
            # 2.04 % spread; side 1 is also 2 % short (within 1 % each allows at most 2.02 % spread)
            df.loc[rows, "side_final_1"] = L_D * 0.98
            df.loc[rows, ["side_final_2", "side_final_3"]] = L_D
        elif kind == "spin":
            df.loc[rows, "omega_final"] = OMEGA_NOM * 0.7
        elif kind == "alpha":
            df.loc[rows, "alpha_max_deg"] = 45.0
        elif kind == "alpha_prev":
            df.loc[rows, "alpha_prev_dev_max_deg"] = 40.0
        elif kind == "slack":
            df.loc[rows, "slack_events_after_deploy"] = 2
        elif kind == "collision":
            df.loc[rows, "dist_min_m"] = 0.1
        else:
            raise ValueError(kind)


_OUTPUT_COLS = ("omega_final", "omega_final_rel", "side_final_1", "side_final_2", "side_final_3",
                "alpha_max_deg", "alpha_prev_dev_max_deg", "alpha_max_all_deg", "alpha_prev_dev_max_all_deg",
                "tension_max_N", "tension_min_after_deploy_N", "slack_events_after_deploy", "dist_min_m",
                "formed", "steps", "rejected", "rhs_evals", "wall_s")


def history_block(summary: pd.DataFrame, t: np.ndarray, rng: np.random.Generator) -> dict:
    """Per-run traces (runs, n_t) of every history channel of the output contract (mc/outputs.py), in its
    units and dtypes, consistent with the summary (angles in deg; interval extremes around a sample)."""
    from mc.outputs import HISTORY_BY_NAME
    nb = len(summary)
    tt = t[None, :]
    om_f = np.nan_to_num(summary["omega_final"].to_numpy(float), nan=OMEGA_NOM)[:, None]
    amax = np.nan_to_num(summary["alpha_max_deg"].to_numpy(float), nan=10.0)[:, None]
    L = 0.25 + (L_D - 0.25) * (1.0 - np.exp(-tt / (250.0 * (1.0 + 0.05 * rng.standard_normal((nb, 1))))))
    out = {}
    for k in (1, 2, 3):
        ph = rng.uniform(0, 2 * np.pi, (nb, 1))
        a = np.abs(amax * np.exp(-tt / 700.0) * np.sin(2 * np.pi * tt / 310.0 + ph))
        ap = 60.0 + 0.5 * amax * np.exp(-tt / 900.0) * np.cos(2 * np.pi * tt / 270.0 + ph)
        for name, v in ((f"alpha_{k}", a), (f"alpha_prev_{k}", ap)):
            out[f"{name}_min"] = v - 0.02 * np.abs(v)
            out[f"{name}_max"] = v + 0.02 * np.abs(v)
    for k in (1, 2, 3):
        Lk = L * (1.0 + 0.001 * rng.standard_normal((nb, 1)))
        out[f"L_{k}"] = Lk
        T = 0.01 + 3.0 * (om_f ** 2) * Lk * (1.0 + 0.3 * np.exp(-tt / 400.0) * np.sin(2 * np.pi * tt / 120.0 + k))
        out[f"T_{k}_min"] = 0.9 * T
        out[f"T_{k}_max"] = 1.1 * T
    out["omega"] = om_f + (0.1 - om_f) * np.exp(-tt / 200.0)
    return {c: v.astype(HISTORY_BY_NAME[c].dtype) for c, v in out.items()}


def make_fake_campaign(path, n: int = 200, *, seed: int = 0, n_t: int = 41, violate: dict | None = None,
                       chunk_size: int = 64, runs_per_history_file: int | None = None,
                       design: str = "random", histories: bool = True, nominal: bool = True,
                       run_id_start: int = 0, shuffle_history_rows: bool = False) -> dict:
    """Write a synthetic campaign at ``path``; returns info (path, n, violate, t, nominal path)."""
    path = Path(path)
    (path / "summary").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    violate = {k: list(v) for k, v in (violate or {}).items()}
    x = sample_inputs(n, rng)
    y = outputs_from_inputs(x, rng)
    run_ids = np.arange(run_id_start, run_id_start + n, dtype=np.int64)
    df = pd.concat([pd.DataFrame({"run_id": run_ids, "seed": seed * 1000003 + run_ids,
                                  "status": np.zeros(n, np.int64), "fail_reason": [""] * n}), x, y], axis=1)
    _apply_violations(df, violate)
    chunks = []
    for j, s in enumerate(range(0, n, chunk_size)):
        f = path / "summary" / f"part-{j:05d}.parquet"
        part = df.iloc[s:s + chunk_size]
        pq.write_table(pa.Table.from_pandas(part, preserve_index=False), f)
        chunks.append(_chunk_record(j, s, s + len(part), f, int((part["status"] != 0).sum())))
    t = np.linspace(0.0, T_END, n_t).astype(np.float32)
    if histories:
        (path / "histories").mkdir(exist_ok=True)
        rph = runs_per_history_file or chunk_size
        failed = set(violate.get("failed", []))
        for j, s in enumerate(range(0, n, rph)):
            part = df.iloc[s:s + rph].reset_index(drop=True)
            tr = history_block(part, t.astype(float), rng)
            nb = len(part)
            ids = np.repeat(part["run_id"].to_numpy(), n_t)
            cols = {"run_id": ids, "t": np.tile(t, nb)}
            cols.update({c: v.ravel() for c, v in tr.items()})
            tab = pd.DataFrame(cols)
            # failed runs stop early: their histories are truncated
            keep = np.ones(len(tab), bool)
            for i, rid in enumerate(part["run_id"].to_numpy()):
                if int(rid) in failed:
                    cut = n_t // 3 + (int(rid) % max(1, n_t // 3))
                    keep[i * n_t + cut:(i + 1) * n_t] = False
            tab = tab[keep]
            if shuffle_history_rows:
                tab = tab.sample(frac=1.0, random_state=j)
            schema = pa.schema([("run_id", pa.int64())] + [(c, pa.from_numpy_dtype(tab[c].dtype))
                                                            for c in tab.columns if c != "run_id"])
            pq.write_table(pa.Table.from_pandas(tab, schema=schema, preserve_index=False),
                           path / "histories" / f"part-{j:05d}.parquet", row_group_size=20000)
    nominal_path = None
    if nominal:
        nom = pd.DataFrame({"omega_final": [OMEGA_NOM], "alpha_max_deg": [0.0]})
        tr = history_block(nom, t.astype(float), np.random.default_rng(12345))
        tr = {c: (v * 0 + (60.0 if c.startswith("alpha_prev") else 0.0)).astype(v.dtype)
              if c.startswith("alpha") else v for c, v in tr.items()}
        cols = {"run_id": np.full(n_t, -1, np.int64), "t": t}
        cols.update({c: v.ravel() for c, v in tr.items()})
        nominal_path = path / "nominal.parquet"
        pq.write_table(pa.Table.from_pandas(pd.DataFrame(cols), preserve_index=False), nominal_path)
    inputs = list(x.columns)
    manifest = real_manifest(path, n=n, seed=seed, design=design, chunk_size=chunk_size, inputs=inputs,
                             chunks=chunks, histories=histories)
    (path / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return {"path": path, "n": n, "violate": violate, "t": t, "nominal": nominal_path, "summary": df}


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


def make_saltelli_campaign(path, N: int = 1024, *, seed: int = 1, calc_second_order: bool = True,
                           extra_constant: bool = True) -> dict:
    """A 'saltelli' campaign whose omega_final is the Ishigami function of x_1..x_3 in [-pi, pi]
    (rows in Saltelli sample order, run_id = row)."""
    from SALib.sample import sobol as sobol_sample
    path = Path(path)
    (path / "summary").mkdir(parents=True, exist_ok=True)
    problem = {"num_vars": 3, "names": ["x_1", "x_2", "x_3"], "bounds": [[-math.pi, math.pi]] * 3}
    X = sobol_sample.sample(problem, N, calc_second_order=calc_second_order, seed=seed)
    n = X.shape[0]
    y = ishigami(X)
    df = pd.DataFrame({"run_id": np.arange(n, dtype=np.int64), "seed": np.arange(n), "status": 0,
                       "fail_reason": ""})
    for j, nm in enumerate(problem["names"]):
        df[nm] = X[:, j]
    if extra_constant:
        df["E_Pa"] = 25e9
    df["omega_final"] = y
    df["alpha_max_deg"] = 5.0 + X[:, 0] ** 2
    df["formed"] = True
    f = path / "summary" / "part-00000.parquet"
    pq.write_table(pa.Table.from_pandas(df, preserve_index=False), f)
    manifest = real_manifest(path, n=n, seed=seed, design="saltelli", chunk_size=n,
                             inputs=problem["names"] + (["E_Pa"] if extra_constant else []),
                             chunks=[_chunk_record(0, 0, n, f, 0)], histories=False,
                             saltelli_problem=problem, second_order=calc_second_order)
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
    info = make_fake_campaign(a.out, a.n, seed=a.seed, n_t=a.n_t, chunk_size=a.chunk_size,
                              violate={"failed": [3, 17], "spin": [5], "slack": [8]})
    print(f"wrote {info['path']} (n={a.n})")
