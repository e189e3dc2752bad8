"""Angular momentum through the pay-out of the lumped-mass tether (issue 27, docs/MODEL.md D20): how well
the births at the deployer keep it, against n.

    .venv/bin/python benchmarks/tether_nodes_payout.py            # n = 2, 4, 8, 16, 32
    .venv/bin/python benchmarks/tether_nodes_payout.py --n 8 16
    .venv/bin/python benchmarks/tether_nodes_payout.py --n 4 --stopped   # and a reel stopped after a birth

Two free 10 kg end masses in free space (MODEL_TETHER_CHAIN, no gravity) spin about their centre of mass
while the tether (0.6 mm, EA of mc/model/case.py, rho = 0.213 g/m, L_d = 500 m) is paid out from D at a
constant 1 m/s from 20 m to 500 m: a centrifugal deployment, taut at the start (20 N; the two-body
T = H^2 / (5 L^3) falls to 1.3 mN at the end, where the deployer segment was found slack at t_end).  D's mass holds the tether still on its reel.  A continuum tether would
keep the total angular momentum H exactly (the reel's force on the tether is along it); the chain's
births at D keep it to rounding and the central segment forces to the integrator's tolerance (the
earlier births halfway along the deployer segment moved it by m_node (r_new - r_D) x v_new each: run
this script in a worktree of the commit before the births at D (docs/MODEL.md D20) for those figures).
Printed per n: the births, the relative change of H_z over the deployment, the largest |P| change over the ends' momentum scale, the
rate of the line B -> D averaged over the last 50 s (omega, the formation's spin) against omega_c = H /
I_c, the rate of the same H in a straight rigid continuum of the same separation at each output time (B,
the tether as a uniform rod of rho L_d, D less the tether's mass), averaged alike, their relative
difference (its convergence in n: the chain's discretisation plus the tether's own motion, which the
rigid estimate lacks), steps and CPU s (numba compilation included in the first row).  Nothing is asserted.

With --stopped, the price of a reel that stops just after a birth (the deployer segment then keeps its
short rest length l_D, and the node next to D sits on the stiff spring EA / max(l_D, l_f)): the same two
ends, the reel locked (L' = 0) with one node active and l_D = f l_s for f from 1 down to the floor
1e-6, spinning taut at ~20 N, flown for 10 s at the case's tolerances (rtol 1e-7, atol 1e-6); printed per
f: steps per simulated second, rejected steps, sqrt(EA / (max(l_D, l_f) m_node)) and CPU s.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from mc.core.rk import solve  # noqa: E402
from mc.core.tether_chain_model import (  # noqa: E402
    MD_ACTIVE,
    MD_BIRTHS,
    MODEL_TETHER_CHAIN,
    O_SLOTS,
    TC_L0,
    TC_TP,
    deployer_mass,
    straight_chain,
)
from mc.core.tether_nodes import (  # noqa: E402
    NODE_STRIDE,
    REST_FLOOR_RATIO,
    TP_M_NODE,
)
from mc.core.models import drop_stale_caches  # noqa: E402
from mc.model.case import Case  # noqa: E402

# solve() is called directly, not through mc.model.simulate (which does this): without it a kernel whose
# dependency changed is loaded from a stale numba cache (an n_work of the previous layout, a heap overrun)
drop_stale_caches()

RHO = 2.13e-4
L_D = 500.0
L0 = 20.0
T0 = 20.0
U = 1.0
M = 10.0


def start(n, EA):
    """Both ends on the x axis about the origin, spinning at the rate that gives T0 at L0; the floor(L0 / l_s)
    slots the pay-out has passed already active on the line at l_s from B and each other, moving with the
    paid-out material (B's radial velocity, the rotation's transverse one)."""
    y, p, m = straight_chain(n, L_D, EA, RHO, free_ends=True, end_masses_kg=(M, M), pay_out_mps=U)
    y[:] = 0.0
    p[TC_L0] = L0
    H = math.sqrt(5 * L0**3 * T0)  # T = H^2 / (5 L^3) for two masses M = 10 kg, H = 5 L^2 omega
    w = H / (5 * L0**2)
    od = O_SLOTS + NODE_STRIDE * n
    s = L0 * (1 + T0 / EA) / 2
    y[0], y[3], y[4] = -s, -U / 2, -w * s
    y[od], y[od + 3], y[od + 4] = s, U / 2, w * s
    a0 = min(int(L0 // (L_D / (n + 1))), n)
    for j in range(a0):
        o = O_SLOTS + NODE_STRIDE * j
        y[o] = -s + (j + 1) * (L_D / (n + 1)) * (1 + T0 / EA)
        y[o + 3], y[o + 4] = -U / 2, w * y[o]
    m[MD_ACTIVE] = a0
    return y, p, m


def h_z(y, p, n, a):
    od = O_SLOTS + NODE_STRIDE * n
    ms = [M] + [p[TC_TP + TP_M_NODE]] * a + [deployer_mass(a, p)]
    offs = [0] + [O_SLOTS + NODE_STRIDE * j for j in range(a)] + [od]
    return sum(mk * (y[o] * y[o + 4] - y[o + 1] * y[o + 3]) for mk, o in zip(ms, offs))


def p_xy(y, p, n, a):
    od = O_SLOTS + NODE_STRIDE * n
    ms = [M] + [p[TC_TP + TP_M_NODE]] * a + [deployer_mass(a, p)]
    offs = [0] + [O_SLOTS + NODE_STRIDE * j for j in range(a)] + [od]
    return sum(mk * y[o + 3 : o + 6] for mk, o in zip(ms, offs))


def rigid_inertia(length_m):
    """Moment of inertia about the centre of mass of the straight rigid continuum: B (M) at 0, the tether
    (rho L_d, uniform) on [0, length], D (M - rho L_d) at length, kg m^2."""
    mt = RHO * L_D
    m = [M, mt, M - mt]
    x = [0.0, length_m / 2, length_m]
    j = [0.0, mt * length_m**2 / 12, 0.0]
    mass = sum(m)
    xc = sum(mi * xi for mi, xi in zip(m, x)) / mass
    return sum(mi * (xi - xc) ** 2 + ji for mi, xi, ji in zip(m, x, j))


def stopped(n, EA, f):
    """Locked reel, one node active, deployer segment of rest length f l_s, spinning taut (T ~ T0)."""
    y, p, m = straight_chain(n, L_D, EA, RHO, free_ends=True, end_masses_kg=(M, M))
    y[:] = 0.0
    l_s = L_D / (n + 1)
    Lt = l_s * (1.0 + f)
    p[TC_L0] = Lt
    w = math.sqrt(T0 / (M * Lt / 2))  # centripetal M w^2 (L/2) = T0 on each end
    st = 1.0 + T0 / EA
    od = O_SLOTS + NODE_STRIDE * n
    xs = [(0, -Lt * st / 2), (O_SLOTS, -Lt * st / 2 + l_s * st), (od, Lt * st / 2)]
    for o, x in xs:
        y[o], y[o + 4] = x, w * x
    m[MD_ACTIVE] = 1
    return y, p, m


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[2, 4, 8, 16, 32])
    ap.add_argument("--stopped", action="store_true", help="also the reel stopped just after a birth")
    a = ap.parse_args(argv)
    EA = Case().C_s_N
    t_end = (L_D - L0) / U
    print(f"tether_nodes_payout: {L0:.0f} -> {L_D:.0f} m at {U} m/s, ends {M} kg, T0 = {T0} N, rho = {RHO} kg/m")
    print(
        f"{'n':>4}{'births':>8}{'dH/H':>12}{'dP/P':>11}{'omega':>14}{'omega_c':>14}{'rel':>10}{'steps':>9}{'CPU s':>8}"
    )
    for n in a.n:
        y0, p, m = start(n, EA)
        H0 = h_z(y0, p, n, int(m[MD_ACTIVE]))
        c0 = time.thread_time()
        t_out = np.concatenate([[0.0], np.linspace(t_end - 50.0, t_end, 201)])
        s = solve(MODEL_TETHER_CHAIN, y0, t_end, modes=m, params=p, rtol=1e-9, atol=1e-9, high_order=True, t_out=t_out)
        cpu = time.thread_time() - c0
        nb = int(s.modes[MD_BIRTHS])
        a_end = int(s.modes[MD_ACTIVE])
        y1 = s.y_out[-1]
        H1 = h_z(y1, p, n, a_end)
        dP = np.abs(p_xy(y1, p, n, a_end) - p_xy(y0, p, n, int(m[MD_ACTIVE]))).max() / (M * U)
        od = O_SLOTS + NODE_STRIDE * n
        d = s.y_out[1:, od : od + 2] - s.y_out[1:, 0:2]
        dv = s.y_out[1:, od + 3 : od + 5] - s.y_out[1:, 3:5]
        d2 = np.sum(d * d, axis=1)
        omega_t = (d[:, 0] * dv[:, 1] - d[:, 1] * dv[:, 0]) / d2
        i_c = np.array([rigid_inertia(math.sqrt(x)) for x in d2])
        omega = float(np.mean(omega_t))
        w_c = float(np.mean(H0 / i_c))
        print(
            f"{n:>4}{nb:>8}{(H1 - H0) / H0:>12.3e}{dP:>11.1e}{omega:>14.6e}{w_c:>14.6e}{omega / w_c - 1:>10.2e}"
            f"{s.n_accepted:>9}{cpu:>8.2f}" + ("" if s.success else f"  status {s.status}"),
            flush=True,
        )
    if a.stopped:
        n = a.n[0]
        l_s = L_D / (n + 1)
        mn = RHO * l_s
        print(f"reel stopped after a birth, n = {n}, 10 s, rtol 1e-7, atol 1e-6:")
        print(f"{'l_D/l_s':>9}{'steps/s':>10}{'rejected':>10}{'omega 1/s':>11}{'CPU s':>8}")
        for f in (1.0, 0.1, 1e-2, 1e-3, 1e-4, 1e-6):
            y0, p, m = stopped(n, EA, f)
            c0 = time.thread_time()
            s = solve(MODEL_TETHER_CHAIN, y0, 10.0, modes=m, params=p, rtol=1e-7, atol=1e-6, high_order=True)
            cpu = time.thread_time() - c0
            om = math.sqrt(EA / (max(f, REST_FLOOR_RATIO) * l_s * mn))
            print(
                f"{f:>9.0e}{s.n_accepted / 10.0:>10.0f}{s.n_rejected:>10}{om:>11.0f}{cpu:>8.2f}"
                + ("" if s.success else f"  status {s.status}"),
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
