"""Cost and stiffness of the lumped-mass tether (mc/core/tether_nodes.py, issue 27) under the explicit pairs.

    .venv/bin/python benchmarks/tether_nodes_cost.py                  # n = 4, 8, 16; 20 s simulated
    .venv/bin/python benchmarks/tether_nodes_cost.py --n 8 --t 40 --repeat 5

One tether of the shipped kind (L = 500 m, EA = C_s of mc/model/case.py, rho = 0.213 g/m, docs/MODEL.md) at
T = 1.5 N between fixed ends, the reel locked, no gravity (MODEL_TETHER_CHAIN), disturbed in its first
transverse mode (0.5 m) alone, with 1 mm in its first longitudinal mode, and that with the Kelvin-Voigt
damping c_d = 343 N s of docs/MODEL.md D16 (the case default is 0), is flown for --t s with
DOPRI5 and DOP853 (the integrator of mc.core.rk) at the case's tolerances (rtol 1e-7, atol 1e-6 m and
1e-8 m/s) times tol x = 100, 1, 0.01 (an accuracy-limited step shrinks by tol^(1/5) or tol^(1/8) per
factor, a stability-limited one does not).  Printed per n: the analytic periods of the first longitudinal and
transverse modes, the highest frequency omega_max of the chain's linearised longitudinal stiffness (all
segments l_s, and with a deployer segment of 0.5 l_s, the shortest under the births at 1.5 l_s before the
change to births at D (D20); births at D start it from 0: see tether_nodes_payout.py --stopped), and the
stability bound beta of each pair on the imaginary axis (|R(i y)| <= 1 for 0 < y <= beta, from the
tableaux).  Per excitation, method and tolerance: accepted and rejected steps, RHS evaluations, the mean step h, h
omega_max / beta (about 1 when the step is set by stability, not accuracy), and the integrator's CPU per
simulated second (best of --repeat, thread CPU time of solve).  Then the massless model's `nominal` run
(mc.model.simulate.run_case, three massless tethers and the satellites, 2000 s) in the same process, for
its CPU per simulated second side by side.  Nothing is asserted.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

from mc.core.rk import solve  # noqa: E402
from mc.core.rk import tableau_dop853 as tb8  # noqa: E402
from mc.core.rk import tableau_dopri5 as tb5  # noqa: E402
from mc.core.tether_chain_model import MODEL_TETHER_CHAIN, O_SLOTS, straight_chain  # noqa: E402
from mc.core.tether_nodes import NODE_STRIDE  # noqa: E402
from mc.core.models import drop_stale_caches  # noqa: E402
from mc.model.case import Case  # noqa: E402

# solve() is called directly, not through mc.model.simulate (which does this): without it a kernel whose
# dependency changed is loaded from a stale numba cache (an n_work of the previous layout, a heap overrun)
drop_stale_caches()

RHO = 2.13e-4
L = 500.0
T0 = 1.5


def stability_bound_imag(A, b):
    """Largest beta with |R(i y)| <= 1 + 1e-12 on (0, beta], R(z) = 1 + z b^T (I - z A)^-1 1."""
    s = len(b)
    one = np.ones(s)
    ys = np.linspace(1e-3, 8.0, 16001)
    for y in ys:
        z = 1j * y
        R = 1.0 + z * b @ np.linalg.solve(np.eye(s) - z * A, one)
        if abs(R) > 1.0 + 1e-12:
            return y
    return ys[-1]


def omega_max(n, EA, last_fraction=1.0):
    """Highest angular frequency of the fixed-fixed chain's longitudinal modes: n masses rho l_s, n + 1
    springs EA / l_i with l_i = l_s and the deployer one last_fraction l_s."""
    l_s = L / (n + 1)
    k = np.full(n + 1, EA / l_s)
    k[-1] = EA / (last_fraction * l_s)
    K = np.diag(k[:-1] + k[1:]) - np.diag(k[1:-1], 1) - np.diag(k[1:-1], -1)
    return math.sqrt(np.linalg.eigvalsh(K / (RHO * l_s)).max())


def problem(n, EA, longitudinal_m, damping_Ns=0.0):
    """The taut chain with 0.5 m in its first transverse mode and longitudinal_m in its first longitudinal
    one, Kelvin-Voigt damping c_d = damping_Ns."""
    y0, p, m = straight_chain(n, L, EA, RHO, tension_N=T0, damping_Ns=damping_Ns)
    N = n + 1
    for j in range(n):
        s = math.sin(math.pi * (j + 1) / N)
        y0[O_SLOTS + NODE_STRIDE * j + 1] += 0.5 * s
        y0[O_SLOTS + NODE_STRIDE * j] += longitudinal_m * s
    return y0, p, m


def fly(n, EA, t_s, tol, high, repeat, longitudinal_m, damping_Ns=0.0):
    """Best of `repeat` runs at rtol = 1e-7 tol and the case's absolute tolerances times tol."""
    y0, p, m = problem(n, EA, longitudinal_m, damping_Ns)
    atol = np.tile(np.array([1e-6, 1e-6, 1e-6, 1e-8, 1e-8, 1e-8]) * tol, y0.size // 6)
    best = None
    for _ in range(repeat):
        c0 = time.thread_time()
        s = solve(MODEL_TETHER_CHAIN, y0, t_s, modes=m.copy(), params=p, rtol=1e-7 * tol, atol=atol, high_order=high)
        cpu = time.thread_time() - c0
        if best is None or cpu < best[0]:
            best = (cpu, s)
    return best


def massless_nominal(repeat):
    import mc.model.simulate as sim
    from mc.model.case import load_case

    case = load_case("nominal")
    prog = sim.nominal_program_for(case)
    real = sim.integrate
    cpu = {}

    def timed(*a):
        c0 = time.thread_time()
        out = real(*a)
        cpu["s"] = time.thread_time() - c0
        return out

    sim.integrate = timed
    best = None
    try:
        for _ in range(repeat + 1):  # the first one loads the cache
            s = dict(sim.run_case(case, prog, history=False).summary)
            if best is None or cpu["s"] < best[0]:
                best = (cpu["s"], s)
    finally:
        sim.integrate = real
    return best, case.t_end_s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[4, 8, 16], help="interior nodes (default 4 8 16)")
    ap.add_argument("--t", type=float, default=20.0, help="simulated seconds per run (default 20)")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per configuration, best taken")
    ap.add_argument("--no-massless", action="store_true", help="skip the massless nominal run")
    a = ap.parse_args(argv)
    EA = Case().C_s_N
    betas = {
        "DOPRI5": stability_bound_imag(tb5.A[:6, :6], tb5.B[:6]),
        "DOP853": stability_bound_imag(tb8.A[: tb8.N_STAGES, : tb8.N_STAGES], tb8.B),
    }
    c = math.sqrt(EA / RHO)
    print(f"tether_nodes_cost: L = {L} m, EA = {EA:.1f} N, rho = {RHO} kg/m, T = {T0} N, c = {c:.1f} m/s")
    print("imaginary-axis stability bounds: " + ", ".join(f"{k} beta = {v:.3f}" for k, v in betas.items()))
    print(
        "with c_d the fast modes are overdamped: lambda ~ -(c_d / EA) omega^2, "
        + ", ".join(f"n = {n}: {-343.0 / EA * omega_max(n, EA) ** 2:.0f} 1/s" for n in a.n)
    )
    fly(a.n[0], EA, 0.5, 1.0, False, 1, 0.0)  # JIT / cache load
    fly(a.n[0], EA, 0.5, 1.0, True, 1, 0.0)
    for n in a.n:
        N = n + 1
        l_s = L / N
        w1 = 2 * math.sqrt(EA / (RHO * l_s * l_s)) * math.sin(math.pi / (2 * N))
        wt = 2 * math.sqrt(T0 / (RHO * l_s * l_s)) * math.sin(math.pi / (2 * N))
        wmax = omega_max(n, EA)
        wmax_short = omega_max(n, EA, 0.5)
        print(
            f"\nn = {n}: segments {N} of {l_s:.2f} m, node {RHO * l_s * 1e3:.2f} g; longitudinal T1 = "
            f"{2 * math.pi / w1:.4f} s, transverse T1 = {2 * math.pi / wt:.2f} s; omega_max = {wmax:.1f} rad/s "
            f"({wmax_short:.1f} with a 0.5 l_s deployer segment)"
        )
        print(
            f"{'excited':<13}{'method':<8}{'tol x':>6}{'steps':>8}{'rej':>6}{'RHS':>9}{'h mean s':>10}"
            f"{'h wmax/beta':>12}{'steps/s':>9}{'CPU s/sim s':>12}"
        )
        for label, lon, cd in (("transverse", 0.0, 0.0), ("+1 mm long.", 1e-3, 0.0), ("+c_d 343 Ns", 1e-3, 343.0)):
            for method, high in (("DOPRI5", False), ("DOP853", True)):
                for tol in (100.0, 1.0, 0.01):
                    cpu, s = fly(n, EA, a.t, tol, high, a.repeat, lon, cd)
                    h = a.t / s.n_accepted
                    print(
                        f"{label:<13}{method:<8}{tol:>6g}{s.n_accepted:>8d}{s.n_rejected:>6d}{s.n_rhs:>9d}{h:>10.5f}"
                        f"{h * wmax / betas[method]:>12.2f}{s.n_accepted / a.t:>9.1f}{cpu / a.t:>12.2e}"
                        + ("" if s.success else f"  status {s.status}"),
                        flush=True,
                    )
    if not a.no_massless:
        (cpu, s), t_end = massless_nominal(a.repeat)
        print(
            f"\nmassless model, nominal ({t_end:.0f} s, 3 tethers + 3 satellites, case default DOP853 rtol 1e-7): "
            f"{s['steps']:.0f} steps ({s['steps'] / t_end:.1f}/s), {s['rhs_evals']:.0f} RHS, "
            f"CPU {cpu:.4f} s = {cpu / t_end:.2e} s/sim s"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
