"""MODEL_GEOCENTRIC_CHAIN (issue 27, docs/MODEL.md D20): the geocentric model with lumped-mass tethers.

* tether_nodes = 0 keeps the massless model (its set-up, its model id; benchmarks/fingerprint.py prints the
  same lines, checked by hand at each change: docs/MODEL.md D20);
* a nearly massless chain (rho = 1e-6 kg/m, n = 4) gives the massless model's final spin within 1e-4
  (relative): the default spec's first run in the quick suite (to t = 200 s, past every birth), its first 20
  runs to t_end in the slow one;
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
    case = case_for_run(spec, df.iloc[0]).replace(t_end_s=200.0)  # the four births of n = 4 by t = 188 s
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
