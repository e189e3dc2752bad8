"""The lumped-mass tether (mc/core/tether_nodes.py) on its own, through the test model MODEL_TETHER_CHAIN
(mc/core/tether_chain_model.py) and the integrator: analytic wave speed and modes of a taut tether, the
Kelvin-Voigt decay, conservation laws, slack segments and the pay-out's births (issue 27).

Every test fixes the reels (or prescribes the pay-out) and has no gravity gradient unless it says so.
The tether is the shipped one: d = 0.6 mm, E = 25 GPa (mc/model/case.py) and the linear density of
docs/MODEL.md's tether-mass decision (0.213 g/m).
"""

import math

import numpy as np
import pytest

from mc.core.rk import solve
from mc.core.gravity import encke_gravity
from mc.core.tether_chain_model import (
    MD_ACTIVE,
    MD_BIRTHS,
    MD_STATUS,
    MODEL_TETHER_CHAIN,
    O_SLOTS,
    TC_N_WORK,
    TC_TP,
    _fill_bc,
    deployer_mass,
    straight_chain,
)
from mc.core.tether_nodes import (
    BC_L,
    BC_LDOT,
    BC_RD,
    BC_VD,
    LD_FB,
    LD_FD,
    LD_TMAX,
    N_BC,
    N_LOADS,
    NODE_STRIDE,
    TN_BAD_COUNT,
    TN_BAD_REST,
    TN_FULL,
    TN_OK,
    TN_OVERDUE,
    TP_CD,
    TP_M_NODE,
    REST_FLOOR_RATIO,
    activate_node,
    birth_recoil,
    chain_elastic_energy,
    initial_nodes,
    chain_loads,
    chain_rhs,
    encke_accel,
    segment_tension,
)
from mc.model.case import Case
from mc.status import NONFINITE_STATE

CASE = Case()
EA = CASE.C_s_N  # 7069 N
RHO = 2.13e-4  # kg/m (docs/MODEL.md, the tether-mass decision)
L = 500.0
T0 = 1.5


def _slot(j, c=0):
    return O_SLOTS + NODE_STRIDE * j + c


def _crossing_period(t, x):
    """Mean period of x(t) from its upward zero crossings (linear interpolation on the grid)."""
    i = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    tc = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    assert tc.size >= 3
    return (tc[-1] - tc[0]) / (tc.size - 1)


def _mode1(n, amplitude_m, component):
    """A straight taut chain (fixed ends) with its slots displaced along `component` in the first mode
    sin(pi i / N), i = 1..n (the exact first eigenvector of a fixed-fixed chain of N = n + 1 equal
    segments)."""
    y0, p, m = straight_chain(n, L, EA, RHO, tension_N=T0)
    N = n + 1
    for j in range(n):
        y0[_slot(j, component)] += amplitude_m * math.sin(math.pi * (j + 1) / N)
    return y0, p, m


def test_encke_accel_is_the_satellites_encke_form():
    # the nodes' gravity is the satellites' (gravity.encke_gravity, Battin's f(q)) on a point, to 2 ulp
    rng = np.random.default_rng(1)
    R0 = CASE.R0_m
    k3 = CASE.omega_orb_radps**2
    for _ in range(20):
        rho = rng.normal(size=3) * 300.0
        ang = rng.uniform(0, 2 * math.pi)
        rr = (R0 * math.cos(ang), R0 * math.sin(ang), 0.0)
        a = np.array(encke_accel(*rho, *rr, R0, k3))
        b = np.array(encke_gravity(0, rho.copy(), *rr, R0, k3))
        assert np.all(np.abs(a - b) <= 2 * np.spacing(np.abs(b)))
        # and it is the difference of the two point-mass gravities (to the difference's rounding)
        R = np.array(rr) + rho
        direct = -k3 * R0**3 * R / np.linalg.norm(R) ** 3 + k3 * np.array(rr)
        assert np.allclose(a, direct, rtol=1e-6, atol=1e-14)


def test_segment_is_one_sided_and_kelvin_voigt_clipped():
    # slack (s <= l): no force; taut: EA (s - l)/l; damping adds c_d eps' but never makes it push
    f = 1e-6  # the floor l_f, below every rest length here but the short segment's
    assert segment_tension((0.9, 0.0, 0.0), (5.0, 0.0, 0.0), 1.0, 0.0, EA, 0.0, f)[0] == 0.0
    assert segment_tension((1.0, 0.0, 0.0), (5.0, 0.0, 0.0), 1.0, 0.0, EA, 100.0, f)[0] == 0.0
    T, s = segment_tension((0.0, 1.001, 0.0), (0.0, 0.0, 0.0), 1.0, 0.0, EA, 0.0, f)
    assert s == pytest.approx(1.001, rel=1e-15) and T == pytest.approx(EA * 1e-3, rel=1e-12)
    T, _ = segment_tension((1.001, 0.0, 0.0), (0.01, 0.0, 0.0), 1.0, 0.0, EA, 100.0, f)
    assert T == pytest.approx(EA * 1e-3 + 100.0 * 0.01, rel=1e-12)
    # paying out (l' > 0) relaxes the strain rate: eps' = (s' l - s l') / l^2
    T, _ = segment_tension((1.001, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, 0.5, EA, 1.0, f)
    assert T == pytest.approx(EA * 1e-3 - 1.001 * 0.5, rel=1e-12)
    T, _ = segment_tension((1.001, 0.0, 0.0), (-1.0, 0.0, 0.0), 1.0, 0.0, EA, 100.0, f)
    assert T == 0.0
    # a deployer segment shorter than the floor (just after a birth): strain (s - l) / l_f, rate (s' - l') / l_f
    T, _ = segment_tension((3e-7, 0.0, 0.0), (1.2, 0.0, 0.0), 1e-7, 1.0, EA, 0.0, f)
    assert T == pytest.approx(EA * 2e-7 / f, rel=1e-9)
    T, _ = segment_tension((3e-7, 0.0, 0.0), (1.2, 0.0, 0.0), 1e-7, 1.0, EA, 1e-3, f)
    assert T == pytest.approx(EA * 2e-7 / f + 1e-3 * 0.2 / f, rel=1e-9)
    # zero length (a node born at D): no direction, no force, even below a rest length of a rounding below 0
    assert segment_tension((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), -1e-12, 1.0, EA, 0.0, f) == (0.0, 0.0)


def _bc_of(t, y, p):
    w = np.zeros(TC_N_WORK)
    _fill_bc(t, y, p, w)
    return w[:N_BC].copy()


def test_static_taut_chain_is_in_equilibrium_and_pulls_its_ends_together():
    y0, p, m = straight_chain(7, L, EA, RHO, tension_N=T0)
    bc = _bc_of(0.0, y0, p)
    f = np.zeros_like(y0)
    loads = np.zeros(N_LOADS)
    assert chain_rhs(y0, O_SLOTS, 7, p, TC_TP, bc, f, loads) == TN_OK
    acc = f[O_SLOTS : O_SLOTS + NODE_STRIDE * 7].reshape(7, 6)[:, 3:]
    # the slots' accelerations cancel to the rounding of T0 / m_node ~ 1.5 / 0.0133
    assert np.max(np.abs(acc)) < 1e-9 * T0 / p[TC_TP + TP_M_NODE]
    assert np.allclose(loads[LD_FB : LD_FB + 3], [T0, 0, 0], rtol=1e-9, atol=1e-12)
    assert np.allclose(loads[LD_FD : LD_FD + 3], [-T0, 0, 0], rtol=1e-9, atol=1e-12)
    assert loads[LD_TMAX] == pytest.approx(T0, rel=1e-9)
    # bunched up (every segment shorter than its rest length): slack, no force anywhere
    y1 = y0.copy()
    y1[O_SLOTS : O_SLOTS + NODE_STRIDE * 7 : NODE_STRIDE] *= 0.5
    y1[_slot(7)] *= 0.5
    bc = _bc_of(0.0, y1, p)
    assert chain_rhs(y1, O_SLOTS, 7, p, TC_TP, bc, f, loads) == TN_OK
    assert not np.any(loads) and not np.any(f[O_SLOTS : O_SLOTS + NODE_STRIDE * 7].reshape(7, 6)[:, 3:])


def test_kernels_return_status_codes():
    y0, p, m = straight_chain(3, L, EA, RHO, tension_N=T0)
    bc = _bc_of(0.0, y0, p)
    f = np.zeros_like(y0)
    loads = np.zeros(N_LOADS)
    assert chain_rhs(y0, O_SLOTS, 4, p, TC_TP, bc, f, loads) == TN_BAD_COUNT
    assert chain_rhs(y0, O_SLOTS, -1, p, TC_TP, bc, f, loads) == TN_BAD_COUNT
    bc[BC_L] = 3 * L / 4 - 1e-3  # three slots active need 3 l_s paid out (to the floor l_f = 1.25e-4 m)
    assert chain_rhs(y0, O_SLOTS, 3, p, TC_TP, bc, f, loads) == TN_BAD_REST
    assert activate_node(y0, O_SLOTS, 3, p, TC_TP, bc) == TN_FULL
    assert math.isnan(chain_elastic_energy(y0, O_SLOTS, 5, p, TC_TP, bc))
    # through the integrator: the model keeps the kernel's code and stops the run (NaN derivative)
    m[MD_ACTIVE] = 4
    sol = solve(MODEL_TETHER_CHAIN, y0, 1.0, modes=m, params=p)
    assert sol.status == NONFINITE_STATE and sol.modes[MD_STATUS] == TN_BAD_COUNT


def test_longitudinal_wave_speed_is_sqrt_EA_over_rho():
    # fixed ends, locked reel, no gravity: the first longitudinal standing wave of the taut tether has the
    # period 2 L / c; the lumped chain of N = 16 segments has the exact discrete frequency
    # 2 sqrt(k/m) sin(pi / 2N) (k = EA / l_s, m = rho l_s), 0.16 % below pi c / L
    n = 15
    N = n + 1
    y0, p, m = _mode1(n, 1e-3, 0)
    l_s = L / N
    omega_d = 2.0 * math.sqrt(EA / (RHO * l_s * l_s)) * math.sin(math.pi / (2 * N))
    period = 2 * math.pi / omega_d
    t_out = np.linspace(0.0, 10 * period, 2001)
    sol = solve(MODEL_TETHER_CHAIN, y0, t_out[-1], modes=m, params=p, rtol=1e-9, atol=1e-12, t_out=t_out)
    assert sol.success
    mid = sol.y_out[:, _slot(n // 2)] - y0[_slot(n // 2)] + 1e-3  # displacement of the middle slot
    T_meas = _crossing_period(t_out, mid)
    assert T_meas == pytest.approx(period, rel=1e-7)  # the implementation: the discrete chain's frequency
    c_meas = 2 * L / T_meas
    assert c_meas == pytest.approx(math.sqrt(EA / RHO), rel=0.01)  # the physics: c = sqrt(EA / rho)


def test_first_transverse_mode_is_the_taut_strings():
    # f = (1 / 2L) sqrt(T / rho) within 2 %; the chain's discrete string frequency 2 sqrt(T/(m d)) sin(pi/2N)
    # (d the stretched segment length) to the amplitude's geometric effect (4e-5 measured)
    n = 15
    N = n + 1
    y0, p, m = _mode1(n, 0.05, 1)
    span = y0[_slot(n)]  # D's x: the stretched length
    f_string = math.sqrt(T0 / RHO) / (2 * span)
    d = span / N
    omega_d = 2.0 * math.sqrt(T0 / (RHO * (L / N) * d)) * math.sin(math.pi / (2 * N))
    t_out = np.linspace(0.0, 3.2 / f_string, 961)
    sol = solve(
        MODEL_TETHER_CHAIN, y0, t_out[-1], modes=m, params=p, rtol=1e-8, atol=1e-10, t_out=t_out, high_order=True
    )
    assert sol.success
    T_meas = _crossing_period(t_out, sol.y_out[:, _slot(n // 2, 1)])
    assert 2 * math.pi / T_meas == pytest.approx(omega_d, rel=3e-4)
    assert 1.0 / T_meas == pytest.approx(f_string, rel=0.02)


def _energy_parts(t, y, p, a):
    bc = _bc_of(t, y, p)
    mn = p[TC_TP + TP_M_NODE]
    v = np.array([y[_slot(j, 3) : _slot(j, 6)] for j in range(a)])
    ke = 0.5 * mn * np.sum(v * v) if a else 0.0
    return ke, chain_elastic_energy(y, O_SLOTS, a, p, TC_TP, bc)


def test_kelvin_voigt_damps_the_first_mode_at_its_modal_ratio():
    # c_d makes the damping matrix (c_d / EA) K: mode 1 stays a mode, with zeta = c_d omega / (2 EA); over
    # k damped periods its energy (kinetic + elastic above the static) falls by exp(-2 zeta omega k T_d)
    n = 15
    N = n + 1
    cd = 20.0
    y0, p, m = _mode1(n, 1e-3, 0)
    p[TC_TP + TP_CD] = cd
    l_s = L / N
    omega = 2.0 * math.sqrt(EA / (RHO * l_s * l_s)) * math.sin(math.pi / (2 * N))
    zeta = cd * omega / (2 * EA)
    Td = 2 * math.pi / (omega * math.sqrt(1 - zeta * zeta))
    t_out = np.array([0.0, Td, 2 * Td, 3 * Td])
    sol = solve(MODEL_TETHER_CHAIN, y0, t_out[-1], modes=m, params=p, rtol=1e-10, atol=1e-13, t_out=t_out)
    assert sol.success
    y_static, _, _ = straight_chain(n, L, EA, RHO, tension_N=T0)
    e_static = _energy_parts(0.0, y_static, p, n)[1]
    e = np.array([sum(_energy_parts(t, y, p, n)) - e_static for t, y in zip(t_out, sol.y_out)])
    predicted = np.exp(-2 * zeta * omega * t_out)
    assert np.allclose(e / e[0], predicted, rtol=1e-6)  # 5e-9 measured
    assert e[-1] / e[0] < 0.5  # the test sees the damping (zeta = 0.051)


def _spinning_chain(n):
    """A free tether between two 10 kg end masses spinning about z at the rate that gives ~T0, with a
    transverse and a longitudinal disturbance: the chain oscillates in both directions."""
    y0, p, m = straight_chain(n, L, EA, RHO, tension_N=T0, free_ends=True)
    w = math.sqrt(T0 / (10.0 * L / 2))
    span = y0[_slot(n)]
    N = n + 1
    for j in range(-1, n + 1):
        o = _slot(j) if j >= 0 else 0
        y0[o] -= span / 2
        if 0 <= j < n:
            y0[o + 1] += 0.2 * math.sin(math.pi * (j + 1) / N)
            y0[o] += 2e-3 * math.sin(2 * math.pi * (j + 1) / N)
        x, yy = y0[o], y0[o + 1]
        y0[o + 3], y0[o + 4] = -w * yy, w * x
        if 0 <= j < n:
            y0[o + 5] = 0.05 * math.sin(2 * math.pi * (j + 1) / N)
    return y0, p, m


def _points(y, p, n):
    """(masses, positions, velocities) of the ends and slots."""
    mn = p[TC_TP + TP_M_NODE]
    offs = [0] + [_slot(j) for j in range(n)] + [_slot(n)]
    ms = np.array([10.0] + [mn] * n + [deployer_mass(n, p)])
    r = np.array([y[o : o + 3] for o in offs])
    v = np.array([y[o + 3 : o + 6] for o in offs])
    return ms, r, v


def test_free_tether_conserves_momentum_angular_momentum_and_energy():
    # no gravity, free ends, no damping: P exactly (an RK method keeps linear invariants: to rounding),
    # H and E to the integrator's tolerance (rtol 1e-10 over 20 s, 3 transverse and ~100 longitudinal periods
    # of the disturbance)
    n = 7
    y0, p, m = _spinning_chain(n)
    t_out = np.linspace(0.0, 20.0, 201)
    sol = solve(MODEL_TETHER_CHAIN, y0, 20.0, modes=m, params=p, rtol=1e-10, atol=1e-12, t_out=t_out, high_order=True)
    assert sol.success and sol.modes[MD_STATUS] == 0
    P, H, E, Eel = [], [], [], []
    for t, y in zip(t_out, sol.y_out):
        ms, r, v = _points(y, p, n)
        P.append((ms[:, None] * v).sum(0))
        H.append((ms[:, None] * np.cross(r, v)).sum(0))
        ke = 0.5 * np.sum(ms * np.sum(v * v, axis=1))
        eel = chain_elastic_energy(y, O_SLOTS, n, p, TC_TP, _bc_of(t, y, p))
        E.append(ke + eel)
        Eel.append(eel)
    P, H, E, Eel = map(np.array, (P, H, E, Eel))
    ms, r, v = _points(y0, p, n)
    p_scale = np.sum(ms * np.linalg.norm(v, axis=1))
    assert np.max(np.abs(P - P[0])) < 1e-13 * p_scale
    assert np.max(np.abs(H - H[0])) < 1e-12 * np.linalg.norm(H[0])
    # energy: against the elastic energy's own swing, so that a wrong force would show
    swing = Eel.max() - Eel.min()
    assert swing > 1e-3 * Eel.mean()
    assert np.max(np.abs(E - E[0])) < 1e-6 * swing


def test_birth_is_at_the_deployer_with_the_exit_velocity():
    # the new node appears at D, with D's velocity plus the pay-out along the deployer segment, L' (s_D/l_D) e
    n = 4
    l_s = L / (n + 1)
    y, p, m = straight_chain(n, L, EA, RHO)
    y[:] = 0.0
    rng = np.random.default_rng(3)
    y[0:6] = rng.normal(size=6)  # B
    y[_slot(0) : _slot(0) + 6] = [l_s, 1.0, 0.5, 0.1, -0.2, 0.3]  # slot 0, active
    bc = _bc_of(0.0, y, p)
    bc[BC_RD : BC_RD + 3] = [l_s + l_s * 1.01, 3.0, -1.0]  # D
    bc[BC_VD : BC_VD + 3] = [0.4, 0.0, -0.1]
    bc[BC_L] = 2.0 * l_s  # the deployer segment's rest length has reached l_s
    bc[BC_LDOT] = 0.7
    assert activate_node(y, O_SLOTS, 1, p, TC_TP, bc) == TN_OK
    rP = y[_slot(0) : _slot(0) + 3]
    rD, vD = bc[BC_RD : BC_RD + 3], bc[BC_VD : BC_VD + 3]
    e = (rP - rD) / np.linalg.norm(rP - rD)
    v_exit = vD + 0.7 * np.linalg.norm(rP - rD) / l_s * e
    assert np.array_equal(y[_slot(1) : _slot(1) + 3], rD)
    assert np.allclose(y[_slot(1) + 3 : _slot(1) + 6], v_exit, rtol=1e-14, atol=1e-15)
    # a deployer segment shorter than l_s (less its floor) cannot give birth
    bc[BC_L] = (2.0 - 2 * REST_FLOOR_RATIO) * l_s
    assert activate_node(y, O_SLOTS, 1, p, TC_TP, bc) == TN_BAD_REST


def _rigid_recoil_case(rng):
    m, M = 0.0213, 10.0
    J = np.array([0.9, 1.3, 1.7])
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    E = q * np.sign(np.linalg.det(q))  # a rotation
    return m, M, J, E, rng.normal(size=3) * 0.4, np.array([0.3, -0.1, 0.25]), rng.normal(size=3)


def test_birth_recoil_keeps_momentum_centre_of_mass_and_angular_momentum_of_a_rigid_deployer():
    # deployer (10 kg, its reel with the stored tether at its centre of mass, exit 0.4 m off it) + node:
    # P, the centre of mass and H (orbital about the origin + E J w) are the same after the birth to rounding,
    # and the node leaves the exit at u_e relative to the deployer's motion after the birth
    rng = np.random.default_rng(7)
    for _ in range(20):
        m, M, J, E, w, a_b, u_e = _rigid_recoil_case(rng)
        r_c, v_c = rng.normal(size=3) * 300.0, rng.normal(size=3) * 2.0
        a = E @ a_b
        r_n, v_n = r_c + a, v_c + E @ np.cross(w, a_b) + u_e  # activate_node's node: at D, v_D + u_e
        out = np.zeros(12)
        birth_recoil(m, M, J, E.ravel().copy(), w, a_b, u_e, out)
        r_c1, v_c1, w1 = r_c + out[0:3], v_c + out[3:6], w + out[6:9]
        r_n1, v_n1 = r_n + out[0:3], v_n + out[9:12]
        P0, P1 = M * v_c, (M - m) * v_c1 + m * v_n1
        C0, C1 = M * r_c, (M - m) * r_c1 + m * r_n1
        H0 = M * np.cross(r_c, v_c) + E @ (J * w)
        H1 = (M - m) * np.cross(r_c1, v_c1) + m * np.cross(r_n1, v_n1) + E @ (J * w1)
        assert np.allclose(P1, P0, rtol=0, atol=8 * np.spacing(M * np.abs(v_c).max()))
        assert np.allclose(C1, C0, rtol=0, atol=8 * np.spacing(M * np.abs(r_c).max()))
        assert np.allclose(H1, H0, rtol=0, atol=64 * np.spacing(M * np.abs(r_c).max() * np.abs(v_c).max()))
        assert np.allclose(r_n1, r_c1 + a, rtol=0, atol=1e-12)  # still at the exit
        v_exit1 = v_c1 + E @ np.cross(w1, a_b)
        assert np.allclose(v_n1 - v_exit1, u_e, rtol=0, atol=1e-14)
        assert np.linalg.norm(out[6:9]) > 1e-5  # the spin does take up the recoil
    # a point deployer: only its velocity changes, by -(m / M) u_e
    birth_recoil(m, M, J, E.ravel().copy(), w, np.zeros(3), u_e, out)
    assert not np.any(out[0:3]) and not np.any(out[6:9])
    assert np.allclose(out[3:6], -(m / M) * u_e, rtol=1e-15) and np.allclose(out[9:12], out[3:6], rtol=0)


def _paying_out(n, u, free):
    """D at the origin, B leaving along -x at the pay-out rate u from 1 m, no slot active yet."""
    y, p, m = straight_chain(n, L, EA, RHO, free_ends=free, pay_out_mps=u)
    y[:] = 0.0
    L0 = 1.0
    p[8] = L0  # TC_L0
    y[0] = -L0
    y[3] = -u
    m[MD_ACTIVE] = 0
    return y, p, m, L0


def test_pay_out_births_at_each_segment_and_the_paid_out_tether_moves_rigidly():
    # a tether paid out from a fixed deployer at the speed its far end recedes stays at its rest length:
    # each node is born at D where L = (a + 1) l_s, moving with B, and no segment is ever stretched
    n, u = 4, 10.0
    l_s = L / (n + 1)
    y0, p, m, L0 = _paying_out(n, u, False)
    births = [((a + 1) * l_s - L0) / u for a in range(n)]
    for k, t_b in enumerate(births):
        for t_end, expect in ((t_b - 0.01, k), (t_b + 0.01, k + 1)):
            s = solve(MODEL_TETHER_CHAIN, y0, t_end, modes=m.copy(), params=p, rtol=1e-9, atol=1e-9, stats=np.zeros(2))
            assert s.success and s.modes[MD_ACTIVE] == expect == s.modes[MD_BIRTHS] and s.modes[MD_STATUS] == 0
    yb = s.y_out[-1]
    xB = yb[0]
    for j in range(n):
        assert yb[_slot(j)] == pytest.approx(xB + (j + 1) * l_s, abs=1e-6)
        assert np.allclose(yb[_slot(j, 3) : _slot(j, 6)], [-u, 0, 0], atol=1e-9)
    # no tension beyond the integrator's tolerance: B's position error ~ rtol |x_B| over a segment of l_s
    assert s.stats[0] < EA * 10 * 1e-9 * L / l_s


def test_a_start_past_l_s_places_the_passed_slots_and_pays_out_on():
    # L0 = 2.3 l_s at the start: initial_nodes puts floor(2.3) = 2 slots where a pay-out from 0 would have
    # (rest distance (j + 1) l_s from B, with the paid-out material's velocity); the run then gives birth to
    # the third at L = 3 l_s and the tether still translates rigidly.  Without them the first birth is
    # overdue and the kernel stops the run (TN_OVERDUE) instead of flying the massless tether silently.
    n, u = 4, 10.0
    l_s = L / (n + 1)
    y0, p, m, _ = _paying_out(n, u, False)
    L0 = 2.3 * l_s
    p[8] = L0  # TC_L0
    y0[0] = -L0
    sol = solve(MODEL_TETHER_CHAIN, y0, 1.0, modes=m.copy(), params=p)
    assert sol.status == NONFINITE_STATE and sol.modes[MD_STATUS] == TN_OVERDUE
    a0 = initial_nodes(y0, O_SLOTS, p, TC_TP, _bc_of(0.0, y0, p))
    assert a0 == 2
    for j in range(2):
        assert y0[_slot(j)] == pytest.approx(-L0 + (j + 1) * l_s, rel=1e-15, abs=1e-12)
        assert np.allclose(y0[_slot(j, 3) : _slot(j, 6)], [-u, 0.0, 0.0], rtol=1e-15, atol=1e-15)
    m[MD_ACTIVE] = a0
    t_end = (3 * l_s - L0) / u + 0.5
    s = solve(MODEL_TETHER_CHAIN, y0, t_end, modes=m, params=p, rtol=1e-9, atol=1e-9, stats=np.zeros(2))
    assert s.success and s.modes[MD_ACTIVE] == 3 and s.modes[MD_BIRTHS] == 1
    yb = s.y_out[-1]
    for j in range(3):
        assert yb[_slot(j)] == pytest.approx(yb[0] + (j + 1) * l_s, abs=1e-6)
    assert s.stats[0] < EA * 10 * 1e-9 * L / l_s


def test_pay_out_keeps_the_total_momentum_across_births():
    # free ends separating faster than the pay-out: births, then a taut chain; the total momentum of the
    # ends (D less the paid-out nodes) and the nodes stays at its initial value to rounding
    n, u = 4, 10.0
    y0, p, m, L0 = _paying_out(n, u, True)
    y0[_slot(n) + 3] = 0.5  # D drifts away from B: the tether tightens
    t_out = np.linspace(0.0, 50.0, 101)
    s = solve(MODEL_TETHER_CHAIN, y0, 50.0, modes=m, params=p, rtol=1e-9, atol=1e-9, t_out=t_out, stats=np.zeros(2))
    assert s.success and s.modes[MD_BIRTHS] == n and s.stats[0] > 0.1
    P0 = 10.0 * y0[3:6] + deployer_mass(0, p) * y0[_slot(n) + 3 : _slot(n) + 6]
    ms, r, v = _points(s.y_out[-1], p, n)
    P1 = (ms[:, None] * v).sum(0)
    assert np.allclose(P1, P0, rtol=0, atol=1e-12 * 10.0 * u)


def test_a_jerked_end_feels_the_tethers_impedance_sqrt_EA_rho():
    # the snap load of a longitudinal wave: an end pulled away at v from a taut tether at rest feels the
    # tension T0 + sqrt(EA rho) v until the wave's reflection returns (2 L / c = 0.17 s); the lumped chain
    # gives it on average over its fast ringing (0.24 % measured at N = 16), with a peak 9 % above it at
    # every N (docs/MODEL.md D20)
    n, v, t0 = 15, 0.1, 0.5
    y0, p, m = straight_chain(n, L, EA, RHO, tension_N=t0)
    y0[3] = -v  # B, prescribed, leaves along -x
    t_out = np.linspace(0.0, 0.08, 801)
    sol = solve(MODEL_TETHER_CHAIN, y0, t_out[-1], modes=m, params=p, rtol=1e-9, atol=1e-12, t_out=t_out)
    assert sol.success
    lo = np.zeros(N_LOADS)
    fb = []
    for t, y in zip(t_out, sol.y_out):
        assert chain_loads(y, O_SLOTS, n, p, TC_TP, _bc_of(t, y, p), lo) == TN_OK
        fb.append(lo[LD_FB])
    fb = np.array(fb) - t0
    assert fb[t_out > 0.01].mean() == pytest.approx(math.sqrt(EA * RHO) * v, rel=0.01)


def _spin_payout(n, L0, u=1.0, T_start=20.0):
    """Two free 10 kg ends on the x axis about the origin, spinning about z at the rate that gives T_start
    at L0 on one segment, separating at u while D pays out at u (benchmarks/tether_nodes_payout.py)."""
    y, p, m = straight_chain(n, L, EA, RHO, free_ends=True, pay_out_mps=u)
    y[:] = 0.0
    p[8] = L0  # TC_L0
    w = math.sqrt(5 * L0**3 * T_start) / (5 * L0**2)  # T = H^2 / (5 L^3), H = 5 L^2 w for two 10 kg ends
    h = L0 * (1 + T_start / EA) / 2
    od = _slot(n)
    y[0], y[3], y[4] = -h, -u / 2, -w * h
    y[od], y[od + 3], y[od + 4] = h, u / 2, w * h
    m[MD_ACTIVE] = 0
    return y, p, m


def _P_H(y, p, a):
    n = int(p[TC_TP + 4])
    ms = np.array([10.0] + [p[TC_TP + TP_M_NODE]] * a + [deployer_mass(a, p)])
    offs = [0] + [_slot(j) for j in range(a)] + [_slot(n)]
    r = np.array([y[o : o + 3] for o in offs])
    v = np.array([y[o + 3 : o + 6] for o in offs])
    return (ms[:, None] * v).sum(0), (ms[:, None] * np.cross(r, v)).sum(0), (ms[:, None] * r).sum(0)


def test_a_birth_keeps_momentum_centre_of_mass_and_angular_momentum_to_rounding():
    # the handler (free ends, D swinging): the node is born at D, so P, the centre of mass and H of ends +
    # nodes are unchanged to rounding, and it leaves D at the exit velocity relative to D after the recoil
    from mc.core.tether_chain_model import chain_model_on_event

    n = 4
    l_s = L / (n + 1)
    y, p, m = _spin_payout(n, l_s * (1 + 1e-12))
    y[0:6] += [-3.0, 40.0, 2.0, -1.0, -0.3, 0.2]  # B off the axis and drifting: H about the origin is general
    od = _slot(n)
    P0, H0, C0 = _P_H(y, p, 0)
    bc = _bc_of(0.0, y, p)
    u_e = bc[BC_LDOT] / (bc[BC_L]) * (y[0:3] - y[od : od + 3])
    w = np.zeros(TC_N_WORK)
    chain_model_on_event(0, 0.0, y, m, p, w)
    assert m[MD_ACTIVE] == 1 and m[MD_STATUS] == 0
    P1, H1, C1 = _P_H(y, p, 1)
    assert np.array_equal(y[_slot(0) : _slot(0) + 3], y[od : od + 3])
    assert np.allclose(y[_slot(0, 3) : _slot(0, 6)] - y[od + 3 : od + 6], u_e, rtol=1e-14, atol=1e-15)
    # to 16 ulp of the sums' scales (sum m |v|, sum m |r|, sum m |r| |v|: 20 kg, ~10 m/s, ~100 m)
    ulp_p, ulp_c = np.spacing(20.0 * np.abs(y[0:6]).max()), np.spacing(20.0 * np.abs(y).max())
    assert np.allclose(P1, P0, rtol=0, atol=16 * ulp_p)
    assert np.allclose(C1, C0, rtol=0, atol=16 * ulp_c)
    assert np.allclose(H1, H0, rtol=0, atol=16 * np.spacing(20.0 * np.abs(y).max() ** 2))


def test_a_centrifugal_pay_out_keeps_angular_momentum():
    # the two ends spin apart while D pays out at 1 m/s from 0.95 l_s to 2.2 l_s (two births, taut
    # throughout): a continuum tether keeps H exactly; the chain keeps it to the integrator's tolerance
    # (-3.7e-14 measured; the earlier birth halfway along the deployer segment, at 1.5 l_s, lost 2.4e-4 of H
    # over the same pay-out with its one birth: docs/MODEL.md D20)
    n = 4
    l_s = L / (n + 1)
    y0, p, m = _spin_payout(n, 0.95 * l_s)
    t_end = 1.25 * l_s
    sol = solve(MODEL_TETHER_CHAIN, y0, t_end, modes=m, params=p, rtol=1e-10, atol=1e-10, high_order=True)
    assert sol.success and sol.modes[MD_BIRTHS] == 2 and sol.modes[MD_STATUS] == 0
    P0, H0, _ = _P_H(y0, p, 0)
    P1, H1, _ = _P_H(sol.y_out[-1], p, 2)
    assert np.allclose(P1, P0, rtol=0, atol=1e-12)
    assert abs(H1[2] - H0[2]) < 1e-8 * abs(H0[2])


def test_no_active_slot_is_the_massless_tether_of_4_2():
    # a = 0 (less than l_s paid out): the chain is one segment B - D of rest length L, the paper's
    # massless spring (4.2); two free 10 kg ends stretched by 1 mm and released contract harmonically at
    # omega = sqrt((EA / L) / mu), mu = 5 kg, reaching the rest length at a quarter period
    n, length = 8, 50.0  # 50 m < l_s = 55.6 m: no birth
    y0, p, m = straight_chain(n, L, EA, RHO, free_ends=True)
    y0[:] = 0.0
    p[8] = length  # TC_L0
    od = _slot(n)
    y0[od] = length + 1e-3
    m[MD_ACTIVE] = 0
    omega = math.sqrt(EA / length / 5.0)
    t_out = np.linspace(0.0, 0.5 * math.pi / omega * 1.02, 1021)
    sol = solve(MODEL_TETHER_CHAIN, y0, t_out[-1], modes=m, params=p, rtol=1e-11, atol=1e-13, t_out=t_out)
    assert sol.success and sol.modes[MD_BIRTHS] == 0
    gap = sol.y_out[:, od] - sol.y_out[:, 0] - length
    i = np.nonzero(gap <= 0.0)[0][0]
    t_c = t_out[i - 1] - gap[i - 1] * (t_out[i] - t_out[i - 1]) / (gap[i] - gap[i - 1])
    assert t_c == pytest.approx(0.5 * math.pi / omega, rel=1e-6)
    # and until then it is the cosine of the harmonic oscillator
    w = t_out < 0.5 * math.pi / omega
    assert np.allclose(gap[w], 1e-3 * np.cos(omega * t_out[w]), rtol=0, atol=1e-10)
