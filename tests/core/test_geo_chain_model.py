"""MODEL_GEOCENTRIC_CHAIN (issue 27, docs/MODEL.md D20): the geocentric model with lumped-mass tethers.

* tether_nodes = 0 keeps the massless model (its set-up, its model id; benchmarks/fingerprint.py prints the
  same lines, checked by hand at each change: docs/MODEL.md D20);
* a nearly massless chain (rho = 1e-6 kg/m, n = 4) gives the massless model's final spin within 1e-4
  (relative): the default spec's first two runs in the quick suite (to t = 200 s, past every birth), its first 20
  runs to t_end in the slow one;
* with gravity and thrust off, momentum and angular momentum of satellites + nodes are kept through the
  pay-out and its births to the integrator's tolerance.
"""

from __future__ import annotations


import numpy as np
import pytest

import mc.model.simulate as sim
from mc.campaign import case_for_run, load_spec, sample
from mc.core import geo_chain_model as gc
from mc.core import geo_layout as gl
from mc.core import geocentric as g
from mc.core import models
from mc.core import tether_nodes as tn
from mc.core.rk import Record, controls, integrate
from mc.model.case import load_case
from mc.model.geosetup import build_setup

RHO_SMALL = 1e-6  # kg/m: 2e-4 of the shipped tether's; its effect on the spin ~2e-5 (D20)


@pytest.fixture(scope="module")
def spec_runs():
    spec = load_spec("dispersions/default.toml")
    return spec, sample(spec, 99, 20), sim.nominal_program_for(spec.base)


def test_the_chain_scratch_rows_are_the_kernels_sizes():
    assert gl.CHAIN_WORK.rows[0].size == tn.N_BC and gl.CHAIN_WORK.rows[1].size == tn.N_LOADS
    assert gl.OFF_NODES == g.N_STATE and gl.MODE_NODES == g.N_MODES and gl.W_CHAIN == g.N_WORK


def test_zero_nodes_is_the_massless_model_and_nodes_extend_its_setup():
    case = load_case("nominal")
    program = sim.nominal_program_for(case)
    s0 = build_setup(case, program)
    assert s0.model == models.MODEL_GEOCENTRIC and s0.y0.size == g.N_STATE and s0.modes0.size == g.N_MODES
    s4 = build_setup(case.replace(tether_nodes=4), program)
    assert s4.model == models.MODEL_GEOCENTRIC_CHAIN
    assert s4.y0.size == g.N_STATE + 3 * 4 * tn.NODE_STRIDE
    np.testing.assert_array_equal(s4.y0[: g.N_STATE], s0.y0)
    np.testing.assert_array_equal(s4.params[: s0.params.size], s0.params)
    op = gc.chain_param_offset(s4.params)
    l_s = case.L_d_m / 5
    assert s4.params[op + tn.TP_L_SEG] == l_s and s4.params[op + tn.TP_N_SLOTS] == 4
    assert s4.params[op + tn.TP_M_NODE] == pytest.approx(2.13e-4 * l_s, rel=1e-15)
    assert list(s4.modes0[gl.MODE_NODES :]) == [0, 0, 0, 0]  # l0 = 0.25 m < l_s: no slot passed yet


def _spin(case, program):
    r = sim.run_case(case, program, history=False)
    assert r.ok, r.fail_reason
    return r.summary.omega_final


def test_nearly_massless_chain_keeps_the_spin_quick(spec_runs):
    spec, df, program = spec_runs
    for i in (0, 1):
        case = case_for_run(spec, df.iloc[i]).replace(t_end_s=200.0)  # the four births of n = 4 by t ~ 190 s
        w0 = _spin(case, program)
        w4 = _spin(case.replace(tether_nodes=4, tether_density_kg_m=RHO_SMALL), program)
        assert abs(w4 / w0 - 1.0) < 1e-4


@pytest.mark.slow
def test_nearly_massless_chain_keeps_the_spin_first_20_runs(spec_runs):
    spec, df, program = spec_runs
    worst = 0.0
    for i in range(20):
        case = case_for_run(spec, df.iloc[i])
        w0 = _spin(case, program)
        w4 = _spin(case.replace(tether_nodes=4, tether_density_kg_m=RHO_SMALL), program)
        worst = max(worst, abs(w4 / w0 - 1.0))
    assert worst < 1e-4, worst


def _momenta(y, a, params, n):
    """P and H (about the origin) of the satellites (their masses less the paid-out nodes', their spins E J w)
    and the active nodes, relative to the reference orbit."""
    op = gc.chain_param_offset(params)
    m_node = params[op + tn.TP_M_NODE]
    P = np.zeros(3)
    H = np.zeros(3)
    for k in range(3):
        o = g.SAT_STRIDE * k
        m = params[g.P_MASS + k] - a[k] * m_node
        r, v = y[o + g.OFF_RHO : o + g.OFF_RHO + 3], y[o + g.OFF_V : o + g.OFF_V + 3]
        E = y[o + g.OFF_E : o + g.OFF_E + 9].reshape(3, 3)
        J = params[g.P_J + 3 * k : g.P_J + 3 * k + 3]
        P += m * v
        H += m * np.cross(r, v) + E @ (J * y[o + g.OFF_W : o + g.OFF_W + 3])
        for j in range(a[k]):
            b = gc.node_offset(k, n) + tn.NODE_STRIDE * j
            P += m_node * y[b + 3 : b + 6]
            H += m_node * np.cross(y[b : b + 3], y[b + 3 : b + 6])
    return P, H


def test_free_space_chain_keeps_momentum_and_angular_momentum():
    """Gravity off (mu = 0: no differential gravity, Encke form) and no thrust: the pay-out with its births
    keeps P and H of satellites + nodes (the births' recoil, geo_chain.satellite_birth, included) to the
    integrator's tolerance.  The reels do not stop on slack here: without the thrust the nominal program's
    reels stick-slip for ~1e5 located events at this tolerance; a stop changes only L' (internal)."""
    n = 4
    case = load_case("nominal").replace(
        thrust_N=(0.0, 0.0, 0.0), tether_nodes=n, t_end_s=200.0, reel_stop_on_slack=False
    )
    program = sim.nominal_program_for(load_case("nominal"))
    s = build_setup(case, program)
    params = s.params.copy()
    params[g.P_MU] = 0.0
    t_out = np.linspace(0.0, case.t_end_s, 41)
    y_out = np.full((t_out.size, s.y0.size), np.nan)
    stats = np.zeros(g.ext_stats_size(s.t_out.size))
    g.init_stats(stats)
    modes = s.modes0.copy()
    ctl = controls(1e-9, s.atol * 1e-2, max_rhs=5_000_000, max_events=100_000)
    status, t_reached, *_ = integrate(
        s.model, s.y0.copy(), modes, params, 0.0, case.t_end_s, ctl, Record(np.array([case.t_e_s]), t_out, y_out, stats)
    )
    assert status == 0 and t_reached == case.t_end_s
    assert list(modes[gl.MODE_NODES : gl.MODE_NODES + 3]) == [n, n, n]  # every slot born by t = 200 s

    def active(y):
        return [
            sum(1 for j in range(n) if np.any(y[gc.node_offset(k, n) + tn.NODE_STRIDE * j :][:3] != 0.0))
            for k in range(3)
        ]

    P0, H0 = _momenta(y_out[0], active(y_out[0]), params, n)
    scale_P = sum(params[g.P_MASS + k] * np.linalg.norm(s.y0[g.SAT_STRIDE * k + 3 :][:3]) for k in range(3))
    for y in y_out[1:]:
        P, H = _momenta(y, active(y), params, n)
        assert np.linalg.norm(P - P0) < 1e-13 * scale_P  # measured 1.2e-16 kg m/s
        assert np.linalg.norm(H - H0) < 1e-11 * np.linalg.norm(H0)  # measured 2.7e-14 (rtol 1e-9)
