"""A cheap, deterministic stand-in for :func:`mc.model.simulate.run_case` (tests and benchmarks).

It lives in the package (not in tests/) so that process-pool and dask workers can import it.
The summary values are smooth functions of the case (masses, spins, thrust, ...) so that
sensitivity tools see structure; ``echo = True`` adds the full received case as JSON
(``case_json``, stored in the dataset's ``extra_json`` column) so tests can prove each dispersed
value reached the runner.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass

import numpy as np

from mc.outputs import SUMMARY

from .types import RunOutput

__all__ = ["FakeRunner", "run_id_of"]


def run_id_of(case) -> int:
    """The campaign run id encoded in the case name ``<spec>#<id>`` (-1 if none)."""
    name = getattr(case, "name", "")
    try:
        return int(name.rsplit("#", 1)[1])
    except (IndexError, ValueError):
        return -1


@dataclass(frozen=True)
class FakeRunner:
    sleep_s: float = 0.0                 # sleep per run (kill/progress tests)
    fail_ids: frozenset = frozenset()    # runs that return status 3 (a simulator-level failure)
    raise_ids: frozenset = frozenset()   # runs that raise RuntimeError
    slow_ids: frozenset = frozenset()    # runs that sleep slow_s instead of sleep_s
    slow_s: float = 0.0
    n_out: int | None = 21               # history length (None: the case's n_out)
    echo: bool = False                   # add case_json to the summary
    busy_s: float = 0.0                  # burn this much CPU per run (benchmarks: a stand-in for work)
    fail_if_below: tuple = ()            # (a, b): the run does not form when case.a < case.b -- with a
                                         # uniform(0, 1) draw of a and a design value b, P(fail) = b exactly

    def __call__(self, case) -> RunOutput:
        rid = run_id_of(case)
        if rid in self.raise_ids:
            raise RuntimeError(f"fake failure in run {rid}\nsecond line that must not reach the table")
        delay = self.slow_s if rid in self.slow_ids else self.sleep_s
        if delay:
            time.sleep(delay)
        if self.busy_s:
            t_end = time.perf_counter() + self.busy_s
            x = 0.0
            while time.perf_counter() < t_end:
                x += math.sqrt(x + 1.0)
        m = np.asarray(case.masses_kg, dtype=float)
        w0 = np.asarray(case.omega0_radps, dtype=float)
        F = np.asarray(case.thrust_N, dtype=float)
        phi = np.asarray(case.phi_deg, dtype=float)
        dD = np.asarray(case.dD_over_D, dtype=float)
        asym = np.asarray(case.inertia_asym, dtype=float)
        # a made-up "final spin": angular momentum grows with thrust impulse, shrinks with mass
        omega_final = float(np.linalg.norm(w0) * 0.2 + 1e-3 * F.sum() * case.t_e_s / m.sum()
                            * math.sin(math.radians(phi.mean())) / (1.0 + case.E_Pa / 1e12))
        side = case.L_d_m * (1.0 + 0.01 * (F - F.mean()) + 1e-3 * (m - m.mean()))
        alpha_max = float(5.0 + 100.0 * dD.sum() + 20.0 * asym.sum() + 50.0 * abs(w0[0]) + 50.0 * abs(w0[1]))
        failed = rid in self.fail_ids
        below = bool(self.fail_if_below) and getattr(case, self.fail_if_below[0]) < getattr(case, self.fail_if_below[1])
        n = self.n_out or case.n_out or 21   # case.n_out = 0: the two-step grid, not known here
        t = np.linspace(0.0, case.t_end_s, n)
        summary = {
            "status": 3 if failed else 0,
            "fail_reason": "fake: integration failure" if failed else "",
            "omega_final": omega_final,
            "omega_final_rel": omega_final / 0.02,
            "side_final_1": float(side[0]), "side_final_2": float(side[1]), "side_final_3": float(side[2]),
            "alpha_max_deg": alpha_max,
            "alpha_prev_dev_max_deg": 0.5 * alpha_max,
            "alpha_max_all_deg": 1.5 * alpha_max,
            "alpha_prev_dev_max_all_deg": 0.75 * alpha_max,
            "tension_max_N": float(F.max() * 3.0 + case.m_e_kg),
            "tension_min_after_deploy_N": float(0.01 + 0.001 * m.min()),
            "slack_events_after_deploy": int(alpha_max > 10.0),
            "dist_min_m": float(case.l0_m + 0.01 * case.v_sep_mps),
            "formed": not failed and not below and alpha_max < 30.0,
            "steps": 1000 + rid % 7,
            "rejected": rid % 3,
            "rhs_evals": 6000 + 6 * (rid % 7),
            "wall_s": 1e-3 + self.busy_s,   # nominal, deterministic (tests compare it)
        }
        for o in SUMMARY:   # every other contract column: a deterministic made-up value
            if o.name not in summary:
                summary[o.name] = (rid % 5 if o.dtype.startswith("int") else
                                   (rid % 2 == 0) if o.dtype == "bool" else float(rid % 11) * 0.1)
        if self.echo:
            summary["case_json"] = json.dumps(dataclasses.asdict(case))
        hist = {"t": t, "omega": omega_final * (1.0 - np.exp(-t / 100.0))}
        for k in (1, 2, 3):
            a = alpha_max * np.sin(t / 50.0 + k) * np.exp(-t / 500.0)
            T = F[k - 1] * (1.0 + 0.1 * np.cos(t / 30.0))
            for name, v in ((f"alpha_{k}", a), (f"alpha_prev_{k}", 60.0 + 0.5 * a), (f"T_{k}", T)):
                hist[f"{name}_min"] = v - 0.01 * abs(v)
                hist[f"{name}_max"] = v + 0.01 * abs(v)
            hist[f"L_{k}"] = case.l0_m + (case.L_d_m - case.l0_m) * (1.0 - np.exp(-t / 200.0))
        return RunOutput(summary=summary, history=hist)
