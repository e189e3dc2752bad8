"""Anticipated steps on and off (mc.core.dopri5.integrate(..., anticipate=...)), run by run.

    .venv/bin/python benchmarks/anticipation_check.py                 # 20 runs of each dispersion spec
    .venv/bin/python benchmarks/anticipation_check.py --n 10 --tight 12

For each spec in dispersions/ (design and --seed): the ratio on/off of RHS evaluations, steps and events
per run (median, max), the per-run relative change of omega_final; with --tight K, the first K runs of
dispersions/paper_perturbed.toml again at rtol 1e-9 and atol x 1e-2 (anticipation off), and the error of
omega_final against that run with anticipation on and off.  Nothing is asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

import mc.model.simulate as sim  # noqa: E402
from mc.campaign import case_for_run, load_spec, sample  # noqa: E402
from checkout_compat import replace_controls  # noqa: E402

_real_integrate = sim.integrate
_flag = {"anticipate": True}


def _integrate(*args):
    return _real_integrate(*replace_controls(args, anticipate=_flag["anticipate"]))


def run(case, program, anticipate: bool) -> dict:
    _flag["anticipate"] = anticipate
    return dict(sim.run_case(case, program, history=False).summary)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=20, help="runs per spec (default 20)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--tight", type=int, default=0, help="runs of paper_perturbed.toml against a tight run")
    a = ap.parse_args(argv)
    sim.integrate = _integrate
    for name in ("paper_perturbed", "default"):
        spec = load_spec(str(ROOT / "dispersions" / f"{name}.toml"))
        df = sample(spec, a.seed, a.n)
        program = sim.nominal_program_for(spec.base)
        r = []
        for i in range(a.n):
            c = case_for_run(spec, df.iloc[i])
            on, off = run(c, program, True), run(c, program, False)
            r.append(
                (
                    on["rhs_evals"] / off["rhs_evals"],
                    on["steps"] / off["steps"],
                    on["events"] / max(off["events"], 1),
                    abs(on["omega_final"] / off["omega_final"] - 1),
                    on["status"],
                    off["status"],
                )
            )
        r = np.array(r)
        print(
            f"{name}.toml, {a.n} runs, seed {a.seed}: on/off RHS median {np.median(r[:, 0]):.3f} max "
            f"{r[:, 0].max():.3f}; steps median {np.median(r[:, 1]):.3f} max {r[:, 1].max():.3f}; events median "
            f"{np.median(r[:, 2]):.3f}; |omega_final change| median {np.median(r[:, 3]):.1e} max "
            f"{r[:, 3].max():.1e}; failed on/off {int((r[:, 4] != 0).sum())}/{int((r[:, 5] != 0).sum())}",
            flush=True,
        )
    if a.tight:
        spec = load_spec(str(ROOT / "dispersions" / "paper_perturbed.toml"))
        df = sample(spec, a.seed, a.tight)
        program = sim.nominal_program_for(spec.base)
        e_on, e_off = [], []
        for i in range(a.tight):
            c = case_for_run(spec, df.iloc[i])
            on, off = run(c, program, True)["omega_final"], run(c, program, False)["omega_final"]
            tight = run(dataclasses.replace(c, rtol=1e-9, atol_pos_m=c.atol_pos_m * 1e-2), program, False)[
                "omega_final"
            ]
            e_on.append(abs(on / tight - 1))
            e_off.append(abs(off / tight - 1))
            print(f"  run {i}: omega_final on {on:.8f} off {off:.8f} tight {tight:.8f}", flush=True)
        print(
            f"paper_perturbed.toml, {a.tight} runs: |omega_final / tight - 1| median on {np.median(e_on):.1e} "
            f"off {np.median(e_off):.1e}; max on {max(e_on):.1e} off {max(e_off):.1e}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
