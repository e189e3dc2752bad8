"""The lumped-mass tether on the geocentric model's satellites (mc/core/geo_chain.py, issue 27): with no
active node its loads are the massless tether's (4.2) with the torques of (4.7), elastic and damped; a
birth on a tumbling satellite keeps the momentum, the centre of mass and the angular momentum of the
satellites and the nodes to rounding."""

import numpy as np
import pytest

from mc.core import geocentric as g
from mc.core.geo_chain import chain_apply_loads, chain_boundary, satellite_birth
from mc.core.tether_nodes import (
    BC_RD,
    BC_VD,
    LD_TMAX,
    N_BC,
    N_LOADS,
    N_TP,
    NODE_STRIDE,
    TN_OK,
    TP_CD,
    TP_EA,
    TP_L_SEG,
    TP_M_NODE,
    TP_N_SLOTS,
    chain_loads,
)
from mc.model.case import load_case
from mc.model.geosetup import build_setup
from mc.model.simulate import nominal_program_for

RHO = 2.13e-4  # kg/m, docs/MODEL.md D20
L_D = 500.0
N = 4


def _tumbling(c_d=0.0):
    """The paper's case with unequal masses, offset attachments and tumbling bodies, its three tethers
    stretched by 1e-3 over 5 m and paying out at 0.3-0.5 m/s; params with one chain block per tether after
    the fixed ones (op = len(params) + N_TP k), state with the slots after the geocentric rows."""
    case = load_case("paper_table").replace(
        masses_kg=(8.0, 10.0, 12.0),
        omega0_radps=(0.1, -0.1, 0.1),
        dD_over_D=(0.1, 0.1, 0.1),
        cm_offset_dir=((0, 1, 0), (1, 1, 1), (0, 0, 1)),
        inertia_asym=(0.1, 0.1, 0.1),
        l0_m=5.0,
        tether_damping_Ns=c_d,
    )
    s = build_setup(case, nominal_program_for(case))
    y = s.y0.copy()
    work = np.zeros(g.N_WORK)
    g.tether_geometry(y, s.params, work)
    for k in range(3):
        y[g.OFF_REEL + 2 * k] = work[g.W_LEN + k] / (1.0 + 1e-3)
        y[g.OFF_REEL + 2 * k + 1] = 0.3 + 0.1 * k
    l_s = L_D / (N + 1)
    blocks = np.zeros(3 * N_TP)
    for k in range(3):
        b = blocks[N_TP * k : N_TP * (k + 1)]
        b[TP_EA], b[TP_CD], b[TP_M_NODE], b[TP_L_SEG], b[TP_N_SLOTS] = s.params[g.P_CS], c_d, RHO * l_s, l_s, N
    params = np.concatenate([s.params, blocks])
    y = np.concatenate([y, np.zeros(3 * NODE_STRIDE * N)])
    return case, s, y, params, len(s.params), g.N_STATE


@pytest.mark.parametrize("c_d", [0.0, 30.0])
def test_no_active_node_loads_are_the_massless_tethers(c_d):
    # the chain of one segment B - D (no node yet) against tether_load(k, tension_taut(k)): forces and
    # torques on the three satellites agree to 1e-12 of the tension (two formulas of (4.2), (4.7), D16)
    _, s, y, params, op0, _ = _tumbling(c_d)
    t = 3.0
    work = np.zeros(g.N_WORK)
    g.tether_geometry(y, params, work)
    g.clear_loads(work)
    T = np.array([g.tension_taut(k, y, params, work) for k in range(3)])
    for k in range(3):
        g.tether_load(k, T[k], work)
    massless = work[g.W_FORCE : g.W_TORQUE + 9].copy()
    g.clear_loads(work)
    bc = np.zeros(N_BC)
    loads = np.zeros(N_LOADS)
    for k in range(3):
        chain_boundary(k, t, y, params, work, bc)
        assert chain_loads(y, g.N_STATE, 0, params, op0 + N_TP * k, bc, loads) == TN_OK
        assert loads[LD_TMAX] == pytest.approx(T[k], rel=1e-12)
        chain_apply_loads(k, loads, work)
    chain = work[g.W_FORCE : g.W_TORQUE + 9]
    assert T.min() > 1.0  # taut, and with c_d the damping term is there (L' > 0)
    assert np.allclose(chain, massless, rtol=0, atol=1e-12 * T.max())


def _P_C_H(y, params, masses, n_nodes, o, m_node):
    """Momentum, mass moment and angular momentum (orbital about the origin plus E J w) of the satellites
    and the first n_nodes slots of tether 0."""
    P, C, H = np.zeros(3), np.zeros(3), np.zeros(3)
    for k in range(3):
        b = g.OFF_SAT + g.SAT_STRIDE * k
        r, v = y[b + g.OFF_RHO : b + g.OFF_RHO + 3], y[b + g.OFF_V : b + g.OFF_V + 3]
        E = y[b + g.OFF_E : b + g.OFF_E + 9].reshape(3, 3)
        J = params[g.P_J + 3 * k : g.P_J + 3 * k + 3]
        w = y[b + g.OFF_W : b + g.OFF_W + 3]
        P += masses[k] * v
        C += masses[k] * r
        H += masses[k] * np.cross(r, v) + E @ (J * w)
    for j in range(n_nodes):
        r, v = y[o + NODE_STRIDE * j : o + NODE_STRIDE * j + 3], y[o + NODE_STRIDE * j + 3 : o + NODE_STRIDE * j + 6]
        P += m_node * v
        C += m_node * r
        H += m_node * np.cross(r, v)
    return P, C, H


def test_a_birth_on_a_tumbling_satellite_keeps_momentum_centre_of_mass_and_angular_momentum():
    case, s, y, params, op0, o = _tumbling()
    l_s = L_D / (N + 1)
    y[g.OFF_REEL] = l_s  # tether 0's deployer segment has reached l_s: a birth is due
    work = np.zeros(g.N_WORK)
    g.tether_geometry(y, params, work)
    bc = np.zeros(N_BC)
    chain_boundary(0, 3.0, y, params, work, bc)
    masses = np.array(case.masses_kg, float)
    m_node = params[op0 + TP_M_NODE]
    P0, C0, H0 = _P_C_H(y, params, masses, 0, o, m_node)
    w_before = y[g.OFF_W : g.OFF_W + 3].copy()
    rec = np.zeros(15)
    assert satellite_birth(0, y, o, 0, params, op0, bc, masses[0], rec) == TN_OK
    masses[0] -= m_node
    P1, C1, H1 = _P_C_H(y, params, masses, 1, o, m_node)
    v_max = max(np.abs(y[g.SAT_STRIDE * k + g.OFF_V : g.SAT_STRIDE * k + g.OFF_V + 3]).max() for k in range(3))
    r_max = max(np.abs(y[g.SAT_STRIDE * k + g.OFF_RHO : g.SAT_STRIDE * k + g.OFF_RHO + 3]).max() for k in range(3))
    scale_p, scale_r = 30.0 * v_max, 30.0 * r_max  # sum m |v|, sum m |r| (30 kg)
    assert np.allclose(P1, P0, rtol=0, atol=16 * np.spacing(scale_p))
    assert np.allclose(C1, C0, rtol=0, atol=16 * np.spacing(scale_r))
    assert np.allclose(H1, H0, rtol=0, atol=64 * np.spacing(scale_r * v_max + np.abs(H0).max()))
    # the node is at the exit after the shift, and leaves it at the exit velocity relative to the satellite
    g.tether_geometry(y, params, work)
    bc1 = np.zeros(N_BC)
    chain_boundary(0, 3.0, y, params, work, bc1)
    assert np.allclose(y[o : o + 3], bc1[BC_RD : BC_RD + 3], rtol=0, atol=1e-12)
    assert np.allclose(y[o + 3 : o + 6] - bc1[BC_VD : BC_VD + 3], rec[0:3], rtol=0, atol=1e-13)
    # the spin takes up the recoil of the 0.02 kg node at the offset exit
    assert 0.0 < np.linalg.norm(y[g.OFF_W : g.OFF_W + 3] - w_before) < 1e-2
