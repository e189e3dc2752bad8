"""Sensitivity methods against exact indices, through the campaign machinery (mc.campaign.run_campaign
with mc.campaign.fake.ReferenceRunner): Ishigami (a = 7, b = 0.1) and Sobol' G (a = 0, 1, 4.5, 9, 99, 99).

Used by tests/analysis/test_sensitivity_reference.py (a quick reduced case, and the 20-seed coverage test marked
slow) and benchmarks/sensitivity_validation.py (the table in docs/STATISTICS.md).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mc.campaign.api import run_campaign
from mc.campaign.fake import SOBOL_G_A, ReferenceRunner

ISHIGAMI_SPEC = """base = "paper_table"
[params]
dD_over_D = { dist = "uniform", low = 0.0, high = 0.1 }
"""
G_SPEC = """base = "paper_table"
[params]
dD_over_D = { dist = "uniform", low = 0.0, high = 0.1 }
inertia_asym = { dist = "uniform", low = 0.0, high = 0.1 }
"""
FUNCTIONS = {
    "ishigami": (ISHIGAMI_SPEC, tuple(("dD_over_D", k, 0.0, 0.1) for k in range(3))),
    "sobol_g": (
        G_SPEC,
        tuple(("dD_over_D", k, 0.0, 0.1) for k in range(3)) + tuple(("inertia_asym", k, 0.0, 0.1) for k in range(3)),
    ),
}
COLUMNS = {
    "ishigami": ["dD_over_D_1", "dD_over_D_2", "dD_over_D_3"],
    "sobol_g": ["dD_over_D_1", "dD_over_D_2", "dD_over_D_3", "inertia_asym_1", "inertia_asym_2", "inertia_asym_3"],
}


def exact_indices(function: str) -> tuple[np.ndarray, np.ndarray]:
    """(S1, ST) in closed form: Ishigami (Sobol' and Levitan 1999), Sobol' G (Saltelli et al. 2010)."""
    if function == "ishigami":
        a, b = 7.0, 0.1
        V = a**2 / 8 + b * math.pi**4 / 5 + b**2 * math.pi**8 / 18 + 0.5
        V1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
        V2 = a**2 / 8
        V13 = b**2 * math.pi**8 * (1 / 18 - 1 / 50)
        return np.array([V1, V2, 0.0]) / V, np.array([V1 + V13, V2, V13]) / V
    a = np.asarray(SOBOL_G_A)
    Vi = 1.0 / (3.0 * (1.0 + a) ** 2)
    V = np.prod(1.0 + Vi) - 1.0
    ST = np.array([Vi[i] * np.prod(np.delete(1.0 + Vi, i)) for i in range(a.size)]) / V
    return Vi / V, ST


def campaign(root, function: str, n: int, *, design: str, seed: int, outlier_share: float = 0.0) -> Path:
    """Fly a campaign of the reference function (n: runs, or base samples for saltelli) into root."""
    spec_text, inputs = FUNCTIONS[function]
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    spec = root / f"{function}.spec.toml"
    spec.write_text(spec_text)
    out = root / f"{function}-{design}-{n}-{seed}-{outlier_share:g}"
    runner = ReferenceRunner(function=function, inputs=inputs, seed=seed, outlier_share=outlier_share)
    run_campaign(
        spec,
        n,
        out,
        seed=seed,
        design=design,
        chunk_size=4096,
        runner=runner,
        progress="none",
        history="none",
        resume=True,
    )
    return out


def covered(est, lo, hi, exact) -> np.ndarray:
    """Per input: the exact value lies in [lo, hi]."""
    return (np.asarray(lo) <= exact) & (exact <= np.asarray(hi))


def one_seed(root, function: str, seed: int, *, n_saltelli: int, n_given: int, given_boot: int = 30) -> dict:
    """Every method's coverage of the exact indices on one seed: {method: bool array per input}, and the
    Sobol check's status."""
    from mc.analysis.dataset_reader import open_campaign
    from mc.analysis.gsa import given_data_indices, sobol_checked

    S1, ST = exact_indices(function)
    cols = COLUMNS[function]
    res = {}
    c = open_campaign(campaign(root, function, n_saltelli, design="saltelli", seed=seed))
    pr = c.manifest["saltelli_problem"]
    y = c.summary["omega_final"].to_numpy(float)
    tab, chk = sobol_checked(pr, y, second_order=False, num_resamples=200, seed=seed)
    tab = tab.set_index("input").loc[cols]
    res["Sobol S1 (SALib)"] = covered(tab["S1"], tab["S1"] - tab["S1_conf"], tab["S1"] + tab["S1_conf"], S1)
    res["Sobol ST (SALib)"] = covered(tab["ST"], tab["ST"] - tab["ST_conf"], tab["ST"] + tab["ST_conf"], ST)
    res["status"] = chk["status"]
    c = open_campaign(campaign(root, function, n_given, design="random", seed=seed))
    t = given_data_indices(
        c.summary[cols].to_numpy(float), c.summary["omega_final"].to_numpy(float), cols, n_boot=given_boot, seed=seed
    )
    t = t.set_index("input").loc[cols]
    res["rank-Sobol S1 (OpenTURNS)"] = covered(t["S1"], t["S1_lo"], t["S1_hi"], S1)
    return res


def outlier_case(root, function: str, seed: int, *, n_saltelli: int, n_given: int, share: float = 0.002) -> dict:
    """A planted rare regime (``share`` of the runs with a 1000x output and stick-slip): the Sobol check's
    status and concentration; the clean runs' rank-Sobol coverage; PAWN's ranking with and without it."""
    from mc.analysis.sensitivity import sensitivity

    S1, _ = exact_indices(function)
    cols = COLUMNS[function]
    sal = sensitivity(
        campaign(root, function, n_saltelli, design="saltelli", seed=seed, outlier_share=share),
        ["omega_final"],
        n_boot=0,
        given=False,
    )
    rnd = sensitivity(
        campaign(root, function, n_given, design="random", seed=seed, outlier_share=share), ["omega_final"], n_boot=0
    )
    g = rnd.given["omega_final"]
    clean = g["clean"]["table"].set_index("input").loc[cols]
    allr = g["all completed"]["table"].set_index("input").loc[cols]
    return dict(
        status=sal.sobol_check["omega_final"]["status"],
        concentration=sal.sobol_check["omega_final"]["concentration"],
        n_rare=g["all completed"]["n"] - g["clean"]["n"],
        clean_covered=covered(clean["S1"], clean["S1_lo"], clean["S1_hi"], S1),
        all_covered=covered(allr["S1"], allr["S1_lo"], allr["S1_hi"], S1),
        pawn_clean=list(clean["pawn"].sort_values(ascending=False).index),
        pawn_all=list(allr["pawn"].sort_values(ascending=False).index),
    )
