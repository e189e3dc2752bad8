"""Geocentric model (eqs 4.1-4.10, 5.1-5.4): invariants, separation, symmetry, orthonormality."""

import math

import numpy as np
import pytest

from mc.model.case import MU_EARTH_M3PS2, load_case
from mc.core import geocentric as g
from mc.core import models
from mc.core.reuse import REUSE_NONE, REUSE_PEAKS
from mc.core.rk import Record, controls, integrate
from mc.model.geosetup import body_frames, build_setup, inertia_diag, separation
from mc.model.simulate import nominal_program_for, run_case


@pytest.fixture(scope="module")
def base():
    return load_case("paper_table")


@pytest.fixture(scope="module")
def program(base):
    return nominal_program_for(base)


def _absolute(y, t, params):
    R = np.zeros(3)
    V = np.zeros(3)
    g.reference_orbit(t, params, R, V)
    out = []
    for k in range(3):
        o = g.SAT_STRIDE * k
        out.append((R + y[o : o + 3], V + y[o + 3 : o + 6], y[o + 6 : o + 15].reshape(3, 3), y[o + 15 : o + 18]))
    return out


def angular_momentum_earth(y, t, params):
    """Total angular momentum about Earth's centre: orbital parts + spins E J w (kg m^2/s)."""
    H = np.zeros(3)
    for k, (R, V, E, w) in enumerate(_absolute(y, t, params)):
        m = params[g.P_MASS + k]
        J = params[g.P_J + 3 * k : g.P_J + 3 * k + 3]
        H += m * np.cross(R, V) + E @ (J * w)
    return H


def energy(y, t, params, modes):
    """Kinetic + gravitational + elastic energy (J), reels locked."""
    work = np.zeros(64)
    g.tether_geometry(y, params, work)
    e = 0.0
    for k, (R, V, _E, w) in enumerate(_absolute(y, t, params)):
        m = params[g.P_MASS + k]
        J = params[g.P_J + 3 * k : g.P_J + 3 * k + 3]
        e += 0.5 * m * V @ V - MU_EARTH_M3PS2 * m / np.linalg.norm(R) + 0.5 * w @ (J * w)
        L = y[g.OFF_REEL + 2 * k]
        s = work[g.W_LEN + k] - L
        if modes[g.MODE_TAUT + k] == 1 and s > 0:
            e += 0.5 * params[g.P_CS] * s * s / L
    return e


def run(setup, t_end, modes=None, rtol=1e-10, n_out=3, t_stops=None):
    modes = setup.modes0.copy() if modes is None else modes
    stats = np.zeros(g.N_STATS)
    g.init_stats(stats)
    t_out = np.linspace(0.0, t_end, n_out)
    y_out = np.empty((n_out, g.N_STATE))
    ts = np.array([]) if t_stops is None else np.asarray(t_stops, float)
    res = integrate(
        models.MODEL_GEOCENTRIC,
        setup.y0,
        modes,
        setup.params,
        0.0,
        t_end,
        controls(rtol, setup.atol, max_rhs=10_000_000, max_events=1_000_000),
        Record(ts, t_out, y_out, stats),
    )
    return res, y_out, modes, stats


def _fly(setup, t_e_s, t_end, t_out, ctl, params=None):
    """One run of the geocentric model from its set-up, thrust cut off at t_e_s: (integrate's result
    tuple, stats, y_out on t_out)."""
    stats = np.zeros(g.N_STATS)
    g.init_stats(stats)
    y_out = np.empty((len(t_out), g.N_STATE))
    p = setup.params if params is None else params
    res = integrate(
        models.MODEL_GEOCENTRIC,
        setup.y0,
        setup.modes0.copy(),
        p,
        0.0,
        t_end,
        ctl,
        Record(np.array([t_e_s]), np.asarray(t_out, float), y_out, stats),
    )
    return res, stats, y_out


def _spun_up(base, program, **kw):
    """A perturbed 3-D state for invariant tests: 5 m tethers pre-stretched by 1e-4 and locked, thrust
    off, unequal masses, offsets and inertial asymmetry, satellites tumbling (omega0 = (0.1,-0.1,0.1))."""
    case = base.replace(
        masses_kg=(8.0, 10.0, 12.0),
        omega0_radps=(0.1, -0.1, 0.1),
        dD_over_D=(0.1, 0.1, 0.1),
        cm_offset_dir=((0, 1, 0), (1, 1, 1), (0, 0, 1)),
        inertia_asym=(0.1, 0.1, 0.1),
        l0_m=5.0,
        **kw,
    )
    s = build_setup(case, program)
    y0 = s.y0.copy()
    y0[g.OFF_REEL :: 2] *= 1.0 - 1e-4
    y0[g.OFF_REEL + 1 :: 2] = 0.0
    modes = s.modes0.copy()
    modes[g.MODE_THRUST] = 0
    modes[g.MODE_REEL_FREE : g.MODE_REEL_FREE + 3] = 0
    return case, type(s)(s.params, y0, modes, s.atol, s.n_hat_orbit, s.t_settle_s)


def test_separation_keeps_spins_without_offsets(base, program):
    # (5.4): impulses through the centres of mass leave the spins at omega0
    case = base.replace(omega0_radps=(0.02, -0.03, 0.1))
    J = inertia_diag(case)
    centres, E = body_frames(case)
    rho, v, w, af, ab = separation(case, centres, E, J)
    w0_in = E[0] @ np.array(case.omega0_radps)
    for k in range(3):
        assert np.allclose(E[k] @ w[k], w0_in, atol=1e-15)


def test_separation_conserves_momenta_with_offsets(base):
    m = np.array([8.0, 10.0, 12.0])
    case = base.replace(
        masses_kg=tuple(m),
        omega0_radps=(0.1, -0.1, 0.1),
        dD_over_D=(0.1, 0.05, 0.1),
        cm_offset_dir=((0, 1, 0), (1, 1, 1), (0.3, -1, 0.2)),
        inertia_asym=(0.1, 0.0, 0.1),
    )
    J = inertia_diag(case)
    centres, E = body_frames(case)
    rho, v, w, af, ab = separation(case, centres, E, J)
    # linear momentum relative to the formation's centre of mass stays zero (5.1)
    assert np.allclose((m[:, None] * v).sum(0), 0.0, atol=1e-15)
    # the separation impulses act along the line of the attachment points (internal, collinear):
    # total angular momentum about the CM is that of the rigid triangle spinning at omega0
    w0 = E[0] @ np.array(case.omega0_radps)
    H0 = sum(m[k] * np.cross(rho[k], np.cross(w0, rho[k])) + E[k] @ (J[k] * (E[k].T @ w0)) for k in range(3))
    H1 = sum(m[k] * np.cross(rho[k], v[k]) + E[k] @ (J[k] * w[k]) for k in range(3))
    assert np.allclose(H0, H1, rtol=0, atol=1e-14)
    # and the offsets do change the spins (the point of the static asymmetry)
    assert max(np.linalg.norm(E[k] @ w[k] - w0) for k in range(3)) > 1e-3


def test_angular_momentum_about_earth_conserved_thrust_off(base, program):
    case, setup = _spun_up(base, program)
    modes = setup.modes0.copy()
    H0 = angular_momentum_earth(setup.y0, 0.0, setup.params)
    # at the default tolerance (rtol 1e-6); the bound asked of the geocentric model: relative drift < 1e-8
    (status, t_r, *_), y_out, modes, _ = run(setup, 5.0, modes=modes, rtol=case.rtol)
    assert status == 0
    H1 = angular_momentum_earth(y_out[-1], 5.0, setup.params)
    drift = np.linalg.norm(H1 - H0) / np.linalg.norm(H0)
    assert drift < 1e-12  # measured 3e-16 (round-off of |H| ~ 1e12 kg m^2/s)


def test_linear_momentum_conserved_without_gravity(base, program):
    case, setup = _spun_up(base, program)
    params = setup.params.copy()
    params[g.P_MU] = 0.0  # free space: only internal forces, thrust off
    modes = setup.modes0.copy()
    m = params[g.P_MASS : g.P_MASS + 3]
    P0 = sum(m[k] * setup.y0[18 * k + 3 : 18 * k + 6] for k in range(3))
    s2 = type(setup)(params, setup.y0, setup.modes0, setup.atol, setup.n_hat_orbit, setup.t_settle_s)
    (status, *_), y_out, _, _ = run(s2, 5.0, modes=modes, rtol=1e-9)
    P1 = sum(m[k] * y_out[-1, 18 * k + 3 : 18 * k + 6] for k in range(3))
    assert status == 0 and np.allclose(P1, P0, atol=1e-12)


def test_energy_conserved_reels_locked(base, program):
    case, setup = _spun_up(base, program)
    params = setup.params.copy()
    params[g.P_ME] = 1e30  # reels that never move again: the system is conservative
    s2 = type(setup)(params, setup.y0, setup.modes0, setup.atol, setup.n_hat_orbit, setup.t_settle_s)
    modes = setup.modes0.copy()
    E0 = energy(setup.y0, 0.0, setup.params, modes)
    (status, *_), y_out, modes_end, stats = run(s2, 5.0, modes=modes.copy(), rtol=1e-10)
    assert status == 0 and stats[g.S_SLACK_ALL] > 0  # the tethers did go slack and taut again
    E1 = energy(y_out[-1], 5.0, params, modes_end)
    # |E| ~ 1e9 J is gravitational; the relative motion holds ~1e-1 J: conserved to 1e-6 J
    assert abs(E1 - E0) < 1e-6


def test_orthonormality_after_correction(base, program):
    case, setup = _spun_up(base, program)
    (status, *_), y_out, _, _ = run(setup, 5.0, rtol=1e-7, n_out=11)
    assert status == 0
    for y in y_out:
        for k in range(3):
            E = y[18 * k + 6 : 18 * k + 15].reshape(3, 3)
            # dense output between steps is not projected: check at step ends below
    y_end = y_out[-1]
    for k in range(3):
        E = y_end[18 * k + 6 : 18 * k + 15].reshape(3, 3)
        assert np.max(np.abs(E.T @ E - np.eye(3))) < 1e-12


def test_orthonormalize_is_the_nearest_rotation():
    rng = np.random.default_rng(3)
    for _ in range(20):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        A = Q + 1e-6 * rng.normal(size=(3, 3))
        y = A.ravel().copy()
        g.orthonormalize(y, 0)
        U, s, Vt = np.linalg.svd(A)
        assert np.allclose(y.reshape(3, 3), U @ Vt, atol=1e-14)
        B = y.reshape(3, 3)
        assert np.max(np.abs(B.T @ B - np.eye(3))) < 1e-14


def test_planar_symmetric_stays_planar_and_symmetric(base, program):
    setup = build_setup(base, program)
    (status, *_), y_out, _, _ = run(setup, 300.0, rtol=1e-8, n_out=31, t_stops=[base.t_e_s])
    assert status == 0
    # planar: every z component of position and velocity stays 0, body rates about z only
    for k in range(3):
        o = 18 * k
        assert np.max(np.abs(y_out[:, o + 2])) < 1e-9 and np.max(np.abs(y_out[:, o + 5])) < 1e-9
        assert np.max(np.abs(y_out[:, o + 15 : o + 17])) < 1e-9
    # three-fold symmetric: the three reels and sides agree (gravity gradient breaks it at ~1e-4 relative)
    L = y_out[:, 54::2]
    assert np.max(np.abs(L - L.mean(1, keepdims=True))) < 1e-3 * np.max(L)


@pytest.mark.parametrize("U_min, U_max", [(-math.inf, math.inf), (0.0, math.inf), (-1.0, 0.5), (0.2, 0.2)])
def test_reel_force_saturates_at_the_case_limits(base, program, U_min, U_max):
    """U_k of (4.5) is clipped to [U_min_N, U_max_N] and otherwise equals p_g (L - l) + w_g (L' - l')."""
    s = build_setup(base.replace(U_min_N=U_min, U_max_N=U_max), program)
    rng = np.random.default_rng(7)
    seen = {"low": 0, "mid": 0, "high": 0}
    for t in np.linspace(0.0, 600.0, 61):
        l, ld = g.nominal_program(t, s.params, 0)
        y = s.y0.copy()
        y[g.OFF_REEL] = l + rng.normal(0.0, 0.3)
        y[g.OFF_REEL + 1] = ld + rng.normal(0.0, 0.3)
        raw = base.p_g_kgps2 * (y[g.OFF_REEL] - l) + base.w_g_kgps * (y[g.OFF_REEL + 1] - ld)
        U = g.control_force(0, t, y, s.params)
        assert U == min(max(raw, U_min), U_max)
        seen["low" if raw < U_min else "high" if raw > U_max else "mid"] += 1
    assert sum(v > 0 for v in seen.values()) >= (1 if U_min == -math.inf else 2)


def _stick_slip_window(base, setup, switch_dense=True, micro=True, two_events=False):
    """paper_table's first 20 s (~1e4 reel stick-slip cycles): (integrate's result tuple, stats, y(20 s)).
    two_events: the reference path, slack and taut again as two located events per cycle."""
    params = setup.params.copy()
    if two_events:
        params[g.P_STOPSLACK] = g.STOPSLACK_TWO_EVENTS
    ctl = controls(base.rtol, setup.atol, switch_dense=switch_dense, micro=micro)
    res, stats, y_out = _fly(setup, base.t_e_s, 20.0, [20.0], ctl, params)
    return res, stats, y_out[0].copy()


def _assert_same_switches(ra, sa, rb, sb, same_events=True):
    """Two runs of _stick_slip_window: both succeeded, with the same slack switches (1 %), snap load (1e-3)
    and reel stops (1 %), and (same_events) as many located events (1 %)."""
    assert ra[0] == rb[0] == 0
    assert sa[g.S_SLACK_ALL] > 5_000 and sa[g.S_SLACK_ALL] == pytest.approx(sb[g.S_SLACK_ALL], rel=0.01)
    if same_events:
        assert abs(ra[5] - rb[5]) <= 0.01 * rb[5]  # located switches
    assert sa[g.S_TMAX] == pytest.approx(sb[g.S_TMAX], rel=1e-3)  # the snap load
    assert sa[g.S_LOCKS] == pytest.approx(sb[g.S_LOCKS], rel=0.01)


def test_stick_slip_switch_states_dense_vs_retaken(base, program):
    """paper_table's first 20 s hold ~2e4 reel stick-slip switches.  Taking the state at a switch from
    the dense output where its error bound allows (default) and re-taking every switch step (the
    reference path) give the same switches and snap load, the former at a fraction of the cost.
    (The state itself is not compared: 2e4 switches amplify any difference far beyond the tolerance,
    and do so the same way for a tolerance change; docs/MODEL.md "Numerical soundness".)"""
    setup = build_setup(base, program)
    (ra, sa, _), (rb, sb, _) = (_stick_slip_window(base, setup, switch_dense=dense) for dense in (True, False))
    _assert_same_switches(ra, sa, rb, sb)
    assert ra[4] < 0.7 * rb[4]  # rhs evaluations


def test_stick_slip_micro_steps_keep_the_switches(base, program):
    """The same window on the two-event reference path, with and without micro-steps
    (mc.core.rk.steps._micro_step: the ~1e-9 s step from a tether's slack switch, where its reel stops, to
    its taut switch as one Heun-Euler step): the same switches and snap load, fewer rhs evaluations
    (docs/MODEL.md "Numerical soundness")."""
    setup = build_setup(base, program)
    (ra, sa, ya), (rb, sb, yb) = (
        _stick_slip_window(base, setup, micro=micro, two_events=True) for micro in (True, False)
    )
    _assert_same_switches(ra, sa, rb, sb)
    assert sa[g.S_SLACK_ALL] == pytest.approx(sb[g.S_SLACK_ALL], rel=0.01)
    # after 2e4 switches the states differ by a fraction of the error weights (measured 0.26: the same
    # 21030 switches either way); a wrong micro-step would put the two on different switch sequences
    scaled = np.abs(ya - yb) / (setup.atol + base.rtol * np.abs(yb))
    assert scaled.max() < 10.0
    assert ra[4] < 0.85 * rb[4]  # rhs evaluations


def test_one_event_per_stick_slip_cycle_keeps_the_switches_and_the_snap_load(base, program):
    """Slack -> reel stop -> taut again as one located event (geo_on_event, docs/MODEL.md D18) against the
    two-event reference path over paper_table's first 20 s: the same slack switches and reel stops (1 %)
    and snap load (1e-3) with half the located events and fewer rhs evaluations.  The regression this
    guards: a combined event that leaves the slack event unarmed (g <= 0 after the handler) misses the
    next slack, the tether then pushes while "taut", and the snap load jumps to ~500 N."""
    setup = build_setup(base, program)
    (ra, sa, _), (rb, sb, _) = (_stick_slip_window(base, setup, two_events=two) for two in (False, True))
    _assert_same_switches(ra, sa, rb, sb, same_events=False)
    assert ra[5] < 0.55 * rb[5]  # located events
    assert ra[2] < 0.8 * rb[2] and ra[4] < 0.95 * rb[4]  # steps, rhs evaluations
    assert sa[g.S_TMAX] < 20.0  # N (paper_table: 17.7 N)


def test_one_event_per_cycle_regression_dispersed_run_keeps_its_snap_load():
    """Run 43 of dispersions/default.toml flown around the paper's reel (base nominal, seed 1): a combined
    event that leaves the tether at stretch -EV_EPS_STRETCH_M (its slack event's g = 0, so not re-armed)
    read a snap load of 485 N here (and 470 N, 377 N in runs 28 and 42 of the same 60; measured).  With
    the length moved to the taut switch's state the run keeps the two-event path's snap load (15.2 N) and
    its slack switches."""
    from mc.campaign import case_for_run, load_spec, sample

    spec = load_spec("dispersions/default.toml", base="nominal")
    case = case_for_run(spec, sample(spec, 1, 60).iloc[43])
    setup = build_setup(case, nominal_program_for(spec.base))
    out = []
    for two in (False, True):
        params = setup.params.copy()
        if two:
            params[g.P_STOPSLACK] = g.STOPSLACK_TWO_EVENTS
        res, stats, _ = _fly(setup, case.t_e_s, case.t_end_s, [case.t_end_s], controls(case.rtol, setup.atol), params)
        assert res[0] == 0
        out.append((res, stats))
    (ra, sa), (rb, sb) = out
    assert sb[g.S_TMAX] < 20.0  # N, measured 15.2
    assert sa[g.S_TMAX] == pytest.approx(sb[g.S_TMAX], rel=1e-3)
    assert sa[g.S_SLACK_ALL] == pytest.approx(sb[g.S_SLACK_ALL], rel=0.01)
    assert ra[5] < 0.6 * rb[5]


def test_one_event_handler_leaves_the_tether_taut_and_its_slack_event_armed(base, program):
    """The handler of a taut -> slack switch whose reel stops while the tether's ends still separate: the
    tether stays taut at stretch +EV_EPS_STRETCH_M (the state of the taut switch it replaces), L' = 0, the
    slack event's g = 2 EV_EPS_STRETCH_M > 0 (armed again); the stop and the slack are counted.  Where
    the ends do not separate fast enough (re-taut later than EV_ONE_CYCLE_MAX_S) the tether goes slack."""
    s = build_setup(base, program)
    work = np.zeros(g.N_WORK)
    gv = np.empty(g.N_EVENTS)
    for sep_mps, stays_taut in ((0.5, True), (1e-4, False)):
        y = s.y0.copy()
        g.tether_geometry(y, s.params, work)
        o = g.OFF_REEL
        y[o] = work[g.W_LEN] + g.EV_EPS_STRETCH_M  # at the slack switch: stretch = -eps
        rate = g.stretch_rate(0, y, work)
        j = g.SAT_STRIDE  # tether 1 joins satellites 1 and 2
        dr = work[g.W_DR : g.W_DR + 3] / work[g.W_LEN]
        y[j + g.OFF_V : j + g.OFF_V + 3] += (sep_mps - rate) * dr  # ends separating at sep_mps
        g.tether_geometry(y, s.params, work)
        assert g.stretch_rate(0, y, work) == pytest.approx(sep_mps, rel=1e-6)
        y[o + 1] = sep_mps + 1.0  # the reel pays out faster: going slack
        modes = s.modes0.copy()
        modes[g.MODE_THRUST] = 0
        modes[g.MODE_TAUT] = 1
        modes[g.MODE_REEL_FREE] = 1
        stats = np.zeros(g.N_STATS)
        g.init_stats(stats)
        g.geo_on_event(0, 100.0, y, modes, s.params, stats, work)
        assert y[o + 1] == 0.0 and stats[g.S_SLACK_K] == 1 and stats[g.S_STOPS_K] == 1
        assert stats[g.S_RESTARTS_K] == modes[g.MODE_REEL_FREE]  # restarted at once only if T - U > eps
        assert modes[g.MODE_TAUT] == (1 if stays_taut else 0)
        g.tether_geometry(y, s.params, work)
        g.geo_events(100.0, y, modes, s.params, gv, work)
        if stays_taut:
            assert work[g.W_LEN] - y[o] == pytest.approx(g.EV_EPS_STRETCH_M, rel=1e-4)
            assert gv[0] == pytest.approx(2.0 * g.EV_EPS_STRETCH_M, rel=1e-4)
        else:
            assert y[o] == work[g.W_LEN] + g.EV_EPS_STRETCH_M  # untouched
            assert gv[0] == pytest.approx(2.0 * g.EV_EPS_STRETCH_M, rel=1e-4)  # its taut event armed


def test_grid_channels_equal_the_per_state_kernels(base, program):
    """grid_channels (one kernel call for the whole output grid, as derived_channels uses it) gives bit for
    bit what the per-state kernels give row by row (tether_geometry + alpha_angles, the tether lengths,
    formation_spin: the same kernels, so the same bits), the tension law (4.2) to 2 ulp of its numpy
    transcription, and leaves rows that are not finite untouched."""
    setup = build_setup(base, program)
    t_out = np.linspace(0.0, 30.0, 31)
    _, _, y_out = _fly(setup, base.t_e_s, 30.0, t_out, controls(base.rtol, setup.atol))
    y_out[7, 3] = np.nan
    n = t_out.size
    ang, side, T = np.full((n, 9), -7.0), np.full((n, 3), -7.0), np.full((n, 3), -7.0)
    om, om_rel = np.full(n, -7.0), np.full(n, -7.0)
    g.grid_channels(y_out, setup.params, setup.n_hat_orbit, np.zeros(g.N_WORK), ang, side, T, om, om_rel)
    work = np.zeros(g.N_WORK)
    for i in range(n):
        if i == 7:
            assert (ang[i] == -7.0).all() and (side[i] == -7.0).all() and om[i] == -7.0
            continue
        y = y_out[i]
        g.tether_geometry(y, setup.params, work)
        angles = np.empty(9)
        g.alpha_angles(y, setup.params, work, angles, True)
        np.testing.assert_array_equal(ang[i], angles)
        np.testing.assert_array_equal(side[i], work[g.W_LEN : g.W_LEN + 3])
        L = y[g.OFF_REEL : g.OFF_REEL + 6 : 2]
        # (4.2) written again in numpy: a second implementation of the formula, so to 2 ulp, not by bit (a
        # target that fuses the multiply and the divide, or reorders them, moves the last bit; issue 29)
        np.testing.assert_array_max_ulp(T[i], setup.params[g.P_CS] * np.maximum(side[i] - L, 0.0) / L, maxulp=2)
        assert (om[i], om_rel[i]) == g.formation_spin(y, setup.params, setup.n_hat_orbit)


def test_half_angle_tangent_is_the_angle_and_orders_angles_like_it():
    """_half_tan (Kahan's form) / angle_of_half_tan against atan2(|a x b|, a . b) on random vector pairs,
    angles spread over [0, pi] and crowded near 0 and pi: the same angle to 4e-15 rad everywhere (where
    the shorter |a x b| / (|a||b| + a.b) is off by up to ~1e-8 near pi), 1e-6 relative down to 1e-9 rad,
    and the order of the half-angle tangents is the order of the angles (observe compares angles by them)
    wherever the angles differ by more than 1e-8."""
    rng = np.random.default_rng(7)
    n = 4000
    a = rng.normal(size=(n, 3)) * rng.uniform(0.1, 10.0, size=(n, 1))
    axis = np.cross(a, rng.normal(size=(n, 3)))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    theta = np.concatenate(
        [
            rng.uniform(0.0, math.pi, n // 2),
            10.0 ** rng.uniform(-9, -1, n // 4),
            math.pi - 10.0 ** rng.uniform(-7, -1, n - n // 2 - n // 4),
        ]
    )
    ah = a / np.linalg.norm(a, axis=1, keepdims=True)  # b = a rotated by theta about axis (Rodrigues)
    b = (ah * np.cos(theta)[:, None] + np.cross(axis, ah) * np.sin(theta)[:, None]) * rng.uniform(0.1, 10.0, (n, 1))
    u = np.array([g._half_tan(*a[i], *b[i]) for i in range(n)])
    got = g.angle_of_half_tan.py_func(u)
    ref = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    assert np.abs(got - ref).max() <= 4e-15  # both forms: a few ulps of pi, near pi too
    assert np.all(np.abs(got - ref) <= 1e-6 * np.maximum(np.abs(ref), 1e-9))  # relative near 0 (1e-9 rad)
    # the shorter |a x b| / (|a||b| + a.b), whose denominator cancels to second order near pi, would fail:
    short = np.linalg.norm(np.cross(a, b), axis=1) / (
        np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1) + np.einsum("ij,ij->i", a, b)
    )
    assert np.abs(2.0 * np.arctan(short) - ref).max() > 1e-10
    assert np.all(np.diff(got[np.argsort(u)]) >= 0.0)  # the conversion keeps the order
    far = np.abs(ref[:, None] - ref[None, :500]) > 1e-8  # angles apart by more than both forms' error
    assert np.array_equal((u[:, None] > u[None, :500])[far], (ref[:, None] > ref[None, :500])[far])
    assert [g.angle_of_half_tan(x) for x in (0.0, 1.0, g.HALF_TAN_PI)] == [0.0, math.pi / 2, math.pi]
    # opposite vectors, exactly and nearly: pi (HALF_TAN_PI), the angle to 1e-14 rad; parallel and zero vectors: 0
    v = np.array([0.3, -1.7, 2.9])
    w = np.array([1.0, 2.0, 0.5])
    for eps in (0.0, 1e-12, 1e-9, 3e-8):
        b_ = -v + eps * np.cross(v, w)
        u_ = g._half_tan(*v, *b_)
        off = eps * np.linalg.norm(np.cross(v, w)) / np.linalg.norm(v)  # pi - the angle, to first order
        assert 0.0 < u_ <= g.HALF_TAN_PI and abs(g.angle_of_half_tan(u_) - (math.pi - off)) <= 1e-14
    assert g._half_tan(*v, *v) == 0.0 and g._half_tan(0.0, 0.0, 0.0, *v) == 0.0
    assert math.isnan(g._half_tan(math.nan, 0.0, 0.0, *v))


# geo_observe's angles against alpha_angles': two formulas for one angle agree to a few ulp, not by bit.
ANGLE_MAX_ULP = 4


def _assert_ulp(a, b, maxulp=ANGLE_MAX_ULP):
    np.testing.assert_array_max_ulp(np.asarray(a, dtype=float), np.asarray(b, dtype=float), maxulp=maxulp)


def test_observe_angle_statistics_are_the_extremes_of_the_per_state_angles(base, program):
    """geo_observe keeps the angle statistics by their half-angle tangents (one atan only where an extreme
    moves).  Fed the states of a 40 s run at 0.1 s with t_settle at 20 s, its maxima of alpha (whole run and
    after t_settle), of |alpha_prev - pi/3|, of the wrap angle, and the per-interval minima and maxima of
    alpha and alpha_prev (ext_extremes), are the extremes of what alpha_angles gives state by state, to
    ANGLE_MAX_ULP units in the last place.  The two are different formulas for one angle (an atan of the
    half-angle tangent against alpha_angles' own), each rounded once or twice, so they agree to a few ulp
    and not by bit (issue 29: 1.4534159002951026 vs ...028 on an AVX-512 host)."""
    setup = build_setup(base, program, t_settle_s=20.0)
    ts = np.linspace(0.0, 40.0, 401)
    res, st, y_out = _fly(setup, base.t_e_s, 40.0, ts, controls(base.rtol, setup.atol))
    assert res[0] == 0
    og = g.out_grid_offset(setup.params)
    grid = setup.params[og + 1 : og + 1 + int(setup.params[og])]
    stats = np.zeros(g.ext_stats_size(grid.size))
    g.init_stats(stats)
    work = np.zeros(g.N_WORK)
    work[g.W_OUT_CURSOR] = -1.0
    modes = setup.modes0.copy()
    modes[g.MODE_THRUST] = 0
    ang = np.empty((ts.size, 9))
    for i, (t, y) in enumerate(zip(ts, y_out)):
        g.geo_observe(t, y, modes, setup.params, stats, work, False)
        g.tether_geometry(y, setup.params, work)
        g.alpha_angles(y, setup.params, work, ang[i], True)
    after = ts >= 20.0
    assert 0 < after.sum() < ts.size
    dev = np.abs(ang[:, 3:6] - math.pi / 3)
    _assert_ulp(stats[g.S_ALPHA_MAX_ALL], ang[:, 0:3].max())
    _assert_ulp(stats[g.S_ALPHA_MAX_AFTER], ang[after, 0:3].max())
    _assert_ulp(stats[g.S_APREV_DEV_MAX_ALL], dev.max())
    _assert_ulp(stats[g.S_APREV_DEV_MAX_AFTER], dev[after].max())
    _assert_ulp(stats[g.S_WRAP_MAX_AFTER], np.maximum(ang[after, 0:3], ang[after, 6:9]).max())
    ext = g.ext_extremes(stats, grid.size)
    interval = np.searchsorted(grid, ts, side="left")  # t_{i-1} < t <= t_i
    seen = np.unique(interval)
    assert seen.size > 20 and np.bincount(interval).max() > 1
    for i in seen:
        rows = ang[interval == i]
        for c, cols in ((g.EXT_ALPHA, slice(0, 3)), (g.EXT_APREV, slice(3, 6))):
            _assert_ulp(ext[i, c : c + 3, 0], rows[:, cols].min(axis=0))
            _assert_ulp(ext[i, c : c + 3, 1], rows[:, cols].max(axis=0))
    empty = np.setdiff1d(np.arange(grid.size), seen)
    assert np.all(ext[empty, g.EXT_ALPHA :, 0] == np.inf) and np.all(ext[empty, g.EXT_ALPHA :, 1] == -np.inf)


def test_stretch_rate_is_the_time_derivative_of_the_tether_length_along_the_flow():
    """stretch_rate (the Kelvin-Voigt damping's |Delta r_k|', docs/MODEL.md D16) against a central
    difference of |Delta r_k| along the right-hand side's flow, y +- h f(y): they agree to O(h^2)."""
    case = load_case("nominal").replace(dD_over_D=(0.02, 0.01, 0.015), omega0_radps=(0.01, -0.02, 0.1))
    setup = build_setup(case, nominal_program_for(case))
    rng = np.random.default_rng(3)
    y = setup.y0.copy()
    for k in range(3):
        y[g.SAT_STRIDE * k + g.OFF_V : g.SAT_STRIDE * k + g.OFF_V + 3] += 0.05 * rng.standard_normal(3)
        y[g.SAT_STRIDE * k + g.OFF_W : g.SAT_STRIDE * k + g.OFF_W + 3] += 0.2 * rng.standard_normal(3)
    work = np.zeros(g.N_WORK)
    f = np.empty(g.N_STATE)
    g.geo_rhs(1.0, y, setup.modes0, setup.params, f, work)
    g.tether_geometry(y, setup.params, work)
    rates = [g.stretch_rate(k, y, work) for k in range(3)]
    h = 1e-4
    lens = []
    for sgn in (1.0, -1.0):
        g.tether_geometry(y + sgn * h * f, setup.params, work)
        lens.append(work[g.W_LEN : g.W_LEN + 3].copy())
    fd = (lens[0] - lens[1]) / (2 * h)
    np.testing.assert_allclose(rates, fd, rtol=1e-6, atol=1e-9)
    assert np.max(np.abs(rates)) > 0.01  # the test state really moves the tethers


def test_kelvin_voigt_tension_is_elastic_plus_damping_and_never_pushes():
    """tension_taut with c_d > 0 is C_s eps + c_d eps' (D16), clipped at zero; c_d = 0 is (4.2) exactly."""
    case = load_case("nominal")
    setup = build_setup(case, nominal_program_for(case))
    y = setup.y0.copy()
    work = np.zeros(g.N_WORK)
    g.tether_geometry(y, setup.params, work)
    k = 0
    o = g.OFF_REEL + 2 * k
    y[o] = work[g.W_LEN + k] / (1.0 + 1e-4)  # strain 1e-4
    y[o + 1] = 0.02  # paying out at 2 cm/s
    params = setup.params.copy()
    elastic = params[g.P_CS] * (work[g.W_LEN + k] - y[o]) / y[o]
    assert g.tension_taut(k, y, params, work) == elastic
    params[g.P_CD] = 300.0
    sd = g.stretch_rate(k, y, work)
    eps_dot = (sd * y[o] - work[g.W_LEN + k] * y[o + 1]) / y[o] ** 2
    expect = max(elastic + 300.0 * eps_dot, 0.0)
    assert g.tension_taut(k, y, params, work) == pytest.approx(expect, rel=1e-14)
    y[o + 1] = 50.0  # reel running away: the damper would push -> 0
    assert g.tension_taut(k, y, params, work) == 0.0


def test_a_rated_brake_slips_through_the_stop_restart_rule(base, program):
    """U_max_N is a slipping brake (docs/MODEL.md D12, D17): a paying-out reel whose controller asks more
    than the rating brakes with exactly U_max (L'' = (T - U_max)/m_e); a stopped reel of a taut tether
    restarts (event 6 + k crosses zero) as soon as T exceeds U_max even where the controller would hold it;
    with U_min_N = 0 it never pushes.  On a whole run the reel demand statistics stay within the rating."""
    U_max = 0.3
    s = build_setup(base.replace(U_min_N=0.0, U_max_N=U_max), program)
    work = np.zeros(g.N_WORK)
    y = s.y0.copy()
    t = 0.0  # at separation: L = l(0) = l0
    l, ld = g.nominal_program(t, s.params, 0)
    g.tether_geometry(y, s.params, work)
    o = g.OFF_REEL
    y[o] = work[g.W_LEN] / (1.0 + 0.5 / s.params[g.P_CS])  # taut, T = 0.5 N (above the rating)
    y[o + 1] = ld + 1.0  # the reel runs ahead: the controller brakes hard
    modes = s.modes0.copy()
    modes[g.MODE_THRUST] = 0
    modes[g.MODE_TAUT] = 1
    modes[g.MODE_REEL_FREE] = 1
    assert base.p_g_kgps2 * (y[o] - l) + base.w_g_kgps * (y[o + 1] - ld) > U_max
    f = np.empty(g.N_STATE)
    g.geo_rhs(t, y, modes, s.params, f, work)
    T = g.tension(0, y, modes, s.params, work)
    assert T == pytest.approx(0.5, rel=1e-9)
    assert f[o + 1] == pytest.approx((T - U_max) / s.params[g.P_ME], rel=1e-12)
    # stopped, T = 0.5 N, and a program 1 m behind the reel with l' = 0: the controller asks to hold with
    # p_g * 1 m = 7.8 N > T.  Unlimited, the reel holds (restart event > 0); rated at 0.3 N it slips (< 0).
    modes[g.MODE_REEL_FREE] = 0
    y[o + 1] = 0.0
    gv = np.empty(g.N_EVENTS)
    for u_max, holds in ((math.inf, True), (U_max, False)):
        p = s.params.copy()
        p[g.P_UMAX] = u_max
        n_tab = int(p[g.P_TAB_N])
        p[g.P_TAB : g.P_TAB + 6 * n_tab : 6] = y[o] - 1.0  # l_1(t) = L - 1 m
        p[g.P_TAB + 3 : g.P_TAB + 6 * n_tab : 6] = 0.0  # l_1'(t) = 0
        g.geo_events(t, y, modes, p, gv, work)
        U = min(base.p_g_kgps2 * 1.0, u_max)
        assert gv[6] == pytest.approx(U - T + g.EV_EPS_FORCE_N, rel=1e-9)
        assert (gv[6] > 0) == holds
    # a whole (short) deployment on the rated brake: delivered forces within [0, U_max]
    res = run_case(base.replace(U_min_N=0.0, U_max_N=U_max, t_end_s=300.0), program, history=False)
    sm = res.summary
    assert res.ok
    assert max(sm[f"reel_push_max_{k}_N"] for k in (1, 2, 3)) == 0.0
    assert 0.0 < max(sm[f"reel_brake_max_{k}_N"] for k in (1, 2, 3)) <= U_max


def test_kelvin_voigt_damps_the_breathing_mode_at_the_predicted_rate():
    """Analytic check of the tether damping (D16).  The rigid triangle spinning at 0.1 1/s with its reels
    locked breathes (all three sides in phase) at omega^2 = 3 C_s / (m_k L) and, with c_d > 0, decays at
    sigma = 3 c_d / (2 m_k L) (each mass feels sqrt(3) T along its radius, T = C_s (s - L)/L + c_d s'/L).
    A symmetric stretch excites the mode alone; a damped-cosine fit of side 1 recovers both figures."""
    from scipy.optimize import curve_fit

    c_d = 15.0
    case = load_case("nominal").replace(tether_damping_Ns=c_d)
    s = build_setup(case, nominal_program_for(case))
    y = s.y0.copy()
    E0 = y[6:15].reshape(3, 3)
    w_in = E0 @ np.asarray(case.omega0_radps)
    for k in range(3):
        o = g.SAT_STRIDE * k
        y[o + 3 : o + 6] = np.cross(w_in, y[o : o + 3])
    work = np.zeros(g.N_WORK)
    g.tether_geometry(y, s.params, work)
    L = work[g.W_LEN] / (1.0 + 1e-6)  # locked reels, strain 1e-6 (T ~ 7e-3 N): stays taut
    for k in range(3):
        y[g.OFF_REEL + 2 * k] = L
        y[g.OFF_REEL + 2 * k + 1] = 0.0
    modes = np.array([0, 1, 1, 1, 0, 0, 0], dtype=np.int64)
    t_end = 0.3
    n_out = 1201
    stats = np.zeros(g.N_STATS)
    g.init_stats(stats)
    y_out = np.empty((n_out, g.N_STATE))
    t = np.linspace(0.0, t_end, n_out)
    res = integrate(
        models.MODEL_GEOCENTRIC,
        y,
        modes,
        s.params,
        0.0,
        t_end,
        controls(1e-10, s.atol, max_rhs=10_000_000, max_events=1_000_000),
        Record(np.array([]), t, y_out, stats),
    )
    assert res[0] == 0
    side = np.empty(n_out)
    for i in range(n_out):
        g.tether_geometry(y_out[i], s.params, work)
        side[i] = work[g.W_LEN]
    m = case.masses_kg[0]
    omega = math.sqrt(3 * s.params[g.P_CS] / (m * L))
    sigma = 3 * c_d / (2 * m * L)
    model = lambda tt, a, b, sg, wd, ph: a + b * np.exp(-sg * tt) * np.cos(wd * tt + ph)
    p0 = (side.mean(), side[0] - side.mean(), sigma, math.sqrt(omega**2 - sigma**2), 0.0)
    (a, b, sg, wd, ph), _ = curve_fit(model, t, side, p0=p0)
    assert sg == pytest.approx(sigma, rel=0.03)
    assert math.hypot(wd, sg) == pytest.approx(omega, rel=0.01)


def test_peak_rates_are_the_time_derivatives_of_the_peak_quantities(base, program):
    """geo_peak_rates' dq (the rates that _refine_peaks brackets an interior maximum with) equals the central
    difference of its q along f, q(y + e f) - q(y - e f) / 2e, on a tumbling, stretched state with every
    tether taut and every reel paying out (after t_settle: the wrap angles too)."""
    case, s = _spun_up(base, program)
    (st, *_), y_out, modes, _ = run(s, 3.0, modes=s.modes0.copy(), rtol=1e-8, n_out=2)
    assert st == 0
    modes[g.MODE_TAUT : g.MODE_TAUT + 3] = 1
    modes[g.MODE_REEL_FREE : g.MODE_REEL_FREE + 3] = 1
    y = y_out[-1].copy()
    y[g.OFF_REEL + 1 :: 2] = 0.03
    params = s.params.copy()
    params[g.P_TSETTLE] = 0.0
    work = np.zeros(g.N_WORK)
    f = np.empty(g.N_STATE)
    g.geo_rhs(1.0, y, modes, params, f, work)
    q, dq = np.empty(g.N_PEAKS), np.empty(g.N_PEAKS)
    g.geo_peak_rates(1.0, y, f, modes, params, work, q, dq, REUSE_NONE)
    e = 1e-5
    qp, qm, scratch = np.empty(g.N_PEAKS), np.empty(g.N_PEAKS), np.empty(g.N_PEAKS)
    g.geo_peak_rates(1.0 + e, y + e * f, f, modes, params, work, qp, scratch, REUSE_NONE)
    g.geo_peak_rates(1.0 - e, y - e * f, f, modes, params, work, qm, scratch, REUSE_NONE)
    fd = (qp - qm) / (2 * e)
    assert np.all(np.abs(dq) > 1e-8)  # every quantity moves
    np.testing.assert_allclose(dq, fd, rtol=1e-5, atol=1e-9 * np.abs(dq).max())
    # the handlers' part: tensions and body rates recomputed, the angles kept
    q2, dq2 = q.copy(), dq.copy()
    q2[g.PK_ALPHA : g.PK_W] = 7.0
    g.geo_peak_rates(1.0, y, f, modes, params, work, q2, dq2, REUSE_PEAKS)
    np.testing.assert_array_equal(q2[g.PK_T : g.PK_T + 3], q[g.PK_T : g.PK_T + 3])
    np.testing.assert_array_equal(dq2[g.PK_W :], dq[g.PK_W :])
    assert np.all(q2[g.PK_ALPHA : g.PK_W] == 7.0)
    # with Kelvin-Voigt damping (D16) the tension's rate needs the second derivative of the stretch
    params[g.P_CD] = 2.0
    g.tether_geometry(y, params, work)
    y[g.OFF_REEL :: 2] = work[g.W_LEN : g.W_LEN + 3] / (1.0 + 1e-4)  # stretched by 1e-4
    g.geo_rhs(1.0, y, modes, params, f, work)
    g.geo_peak_rates(1.0, y, f, modes, params, work, q, dq, REUSE_NONE)
    g.tether_geometry(y, params, work)
    np.testing.assert_allclose(
        q[g.PK_T : g.PK_T + 3], [g.tension_taut(k, y, params, work) for k in range(3)], rtol=1e-13
    )
    tp, tm = np.empty(3), np.empty(3)
    for sgn, out in ((1.0, tp), (-1.0, tm)):
        ys = y + sgn * e * f
        g.tether_geometry(ys, params, work)
        f2 = np.empty(g.N_STATE)
        g.geo_rhs(1.0 + sgn * e, ys, modes, params, f2, work)  # the rates at the shifted state
        g.tether_geometry(ys, params, work)
        out[:] = [g.tension_taut(k, ys, params, work) for k in range(3)]
    assert np.all(q[g.PK_T : g.PK_T + 3] > 0.0)
    np.testing.assert_allclose(dq[g.PK_T : g.PK_T + 3], (tp - tm) / (2 * e), rtol=1e-4)


def _peaks_window(base, setup, rtol, atol, peaks):
    res, stats, y_out = _fly(setup, base.t_e_s, 20.0, [20.0], controls(rtol, atol, peaks=peaks))
    assert res[0] == 0
    return stats, y_out[0].copy()


def test_located_peaks_leave_the_trajectory_and_approach_a_tight_run(base, program):
    """Peaks located on the dense output (mc.core.rk.peaks._refine_peaks) on paper_table's first 20 s (deployment and
    ~2e4 stick-slip switches): the trajectory is bit for bit the one without them (they only call observe on
    more states), every maximum is at least the step ends' one, and the peak tension, alpha and body rate
    are closer to a run at rtol 1e-10 than the step ends' values (docs/MODEL.md "Numerical soundness")."""
    setup = build_setup(base, program)
    s_on, y_on = _peaks_window(base, setup, base.rtol, setup.atol, True)
    s_off, y_off = _peaks_window(base, setup, base.rtol, setup.atol, False)
    s_ref, _ = _peaks_window(base, setup, 1e-10, setup.atol * 1e-3, True)
    np.testing.assert_array_equal(y_on, y_off)
    keys = (g.S_TMAX, g.S_ALPHA_MAX_ALL, g.S_APREV_DEV_MAX_ALL, g.S_WMAX)
    for i in keys:
        assert s_on[i] >= s_off[i]
    for i in (g.S_TMAX, g.S_ALPHA_MAX_ALL, g.S_WMAX):
        err_on = abs(s_on[i] - s_ref[i]) / s_ref[i]
        err_off = abs(s_off[i] - s_ref[i]) / s_ref[i]
        assert err_on <= err_off
        if i == g.S_TMAX:  # measured 1.0e-6 against 1.9e-3: the snap load falls inside steps
            assert err_on < 0.1 * err_off
