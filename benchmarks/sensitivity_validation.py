"""Coverage of the exact Sobol' indices by each sensitivity method's interval, through the campaign
machinery (mc.campaign.fake.ReferenceRunner), and the planted rare regime; prints the tables of
docs/STATISTICS.md ("Validation of the sensitivity methods").

    PYTHONPATH=. python benchmarks/sensitivity_validation.py --seeds 20 --n-saltelli 256 --n-given 1000
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.helpers.sensitivity_reference import COLUMNS, exact_indices, one_seed, outlier_case  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--n-saltelli", type=int, default=256, help="Saltelli base samples (runs: N (D + 2))")
    ap.add_argument("--n-given", type=int, default=1000, help="runs of the random design (given-data methods)")
    ap.add_argument("--functions", nargs="+", default=["ishigami", "sobol_g"])
    ap.add_argument("--outlier-seeds", type=int, default=5)
    a = ap.parse_args()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for f in a.functions:
            S1, ST = exact_indices(f)
            cov, status = {}, []
            for s in range(a.seeds):
                r = one_seed(Path(tmp), f, s, n_saltelli=a.n_saltelli, n_given=a.n_given)
                status.append(r.pop("status"))
                for k, v in r.items():
                    cov.setdefault(k, []).append(v)
            D = len(COLUMNS[f])
            print(
                f"\n{f}: coverage of the exact index by the 95 % interval, {a.seeds} seeds "
                f"(Saltelli N={a.n_saltelli}: {a.n_saltelli * (D + 2)} runs; random design: {a.n_given} runs)"
            )
            print(f"| method | {' | '.join(f'x{j + 1}' for j in range(D))} |")
            print(f"|---|{'---|' * D}")
            print(f"| exact S1 | {' | '.join(f'{v:.4f}' for v in S1)} |")
            print(f"| exact ST | {' | '.join(f'{v:.4f}' for v in ST)} |")
            for k, v in cov.items():
                print(f"| {k} | {' | '.join(f'{x:.0%}' for x in np.mean(v, axis=0))} |")
            print(f"Sobol check status over the seeds: {dict(zip(*np.unique(status, return_counts=True)))}")
            for s in range(a.outlier_seeds):
                o = outlier_case(Path(tmp), f, s, n_saltelli=a.n_saltelli, n_given=a.n_given)
                print(
                    f"outlier seed {s}: Sobol status {o['status']}, top 1 % carry {o['concentration']:.0%}; "
                    f"{o['n_rare']} rare run(s) of {a.n_given}; rank-Sobol S1 covers exact: clean "
                    f"{o['clean_covered'].astype(int).tolist()}, all {o['all_covered'].astype(int).tolist()}; "
                    f"PAWN ranking clean {o['pawn_clean'][:3]} all {o['pawn_all'][:3]}"
                )
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
