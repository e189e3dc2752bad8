"""Tests of the numba Runge-Kutta core (mc/core/rk/) on the analytic test models of
mc/core/testmodels.py. The first call compiles (numba, cached on disk); the rest is fast."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mc import status
from mc.core import dopri5, models
from mc.core.rk import Record, controls, integrate, integrate_fixed, solve
from mc.core.models import MODEL_BLOWUP, MODEL_BOUNCE, MODEL_HARMONIC, MODEL_KEPLER, MODEL_POISON

G = 9.81
E_REST = 0.8


def harmonic_exact(t, w, x0=1.0, v0=0.0):
    t = np.asarray(t)
    return np.stack(
        [x0 * np.cos(w * t) + v0 / w * np.sin(w * t), -x0 * w * np.sin(w * t) + v0 * np.cos(w * t)], axis=-1
    )


def impact_times(z0, g, e, t_max):
    """Impact times of a ball dropped from rest at height z0 (restitution e)."""
    t = math.sqrt(2 * z0 / g)
    u = math.sqrt(2 * g * z0)
    out = []
    while t <= t_max:
        out.append(t)
        u *= e
        t += 2 * u / g
    return np.array(out)


@pytest.fixture(scope="module", autouse=True)
def _compile():
    # compile (or load from the numba cache) once for the module
    solve(MODEL_HARMONIC, [1.0, 0.0], 0.1, params=[1.0])
    integrate_fixed(
        MODEL_HARMONIC, np.array([1.0, 0.0]), np.zeros(1, np.int64), np.array([1.0]), 0.0, 0.1, 1, np.empty(2)
    )


# ---------------------------------------------------------------- accuracy and order
@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-8, 1e-10])
def test_harmonic_global_error_consistent_with_tolerance(rtol):
    w, T = 2.0, 10.0
    s = solve(MODEL_HARMONIC, [1.0, 0.0], T, params=[w], rtol=rtol, atol=1e-2 * rtol)
    assert s.status == status.OK and s.t_reached == T
    err = np.abs(s.y_out[-1] - harmonic_exact(T, w)).max()
    assert err < 20 * rtol  # ~4 rtol measured over these ~3 periods
    assert err > 1e-3 * rtol  # and the tolerance is actually used


def test_fixed_step_convergence_order_is_five():
    w, T = 1.0, 2 * np.pi
    ns = np.array([10, 20, 40, 80, 160])
    errs = []
    for n in ns:
        y_end = np.empty(2)
        st, n_rhs = integrate_fixed(
            MODEL_HARMONIC, np.array([1.0, 0.0]), np.zeros(1, np.int64), np.array([w]), 0.0, T, int(n), y_end
        )
        assert st == status.OK and n_rhs == 1 + 6 * n
        errs.append(np.abs(y_end - harmonic_exact(T, w)).max())
    slopes = -np.diff(np.log(errs)) / np.diff(np.log(ns))
    assert np.all((slopes > 4.8) & (slopes < 5.3)), slopes


def test_dense_output_convergence_with_forced_fixed_steps():
    # rtol huge accepts every step; h0 = h_max fixes the step size
    w, T = 1.0, 2 * np.pi
    tt = np.linspace(0.0, T, 1001)
    ns = np.array([10, 20, 40, 80])
    errs = []
    for n in ns:
        s = solve(MODEL_HARMONIC, [1.0, 0.0], T, params=[w], rtol=1e300, atol=1.0, h0=T / n, h_max=T / n, t_out=tt)
        assert s.status == status.OK and s.n_rejected == 0 and n <= s.n_accepted <= n + 1
        errs.append(np.abs(s.y_out - harmonic_exact(tt, w)).max())
    slopes = -np.diff(np.log(errs)) / np.diff(np.log(ns))
    assert np.all(slopes > 4.5), slopes  # interpolant O(h^5) locally + global O(h^5)


def test_dense_output_on_grid_near_tolerance():
    w, T, rtol = 3.0, 7.0, 1e-8
    tt = np.linspace(0.0, T, 777)
    s = solve(MODEL_HARMONIC, [1.0, 0.5], T, params=[w], rtol=rtol, atol=1e-10, t_out=tt)
    assert s.status == status.OK
    exact = harmonic_exact(tt, w, 1.0, 0.5)
    assert not np.isnan(s.y_out).any()
    np.testing.assert_array_equal(s.y_out[0], [1.0, 0.5])  # exact at t0
    err_grid = np.abs(s.y_out - exact).max()
    err_end = np.abs(s.y_out[-1] - exact[-1]).max()
    assert err_grid < 30 * rtol * w and err_grid < 3 * err_end + 10 * rtol


def test_output_grid_does_not_change_the_steps():
    T = 5.0
    a = solve(MODEL_HARMONIC, [1.0, 0.0], T, params=[1.3], rtol=1e-7, atol=1e-9, t_out=[T])
    b = solve(MODEL_HARMONIC, [1.0, 0.0], T, params=[1.3], rtol=1e-7, atol=1e-9, t_out=np.linspace(0, T, 333))
    assert (a.n_accepted, a.n_rejected, a.n_rhs) == (b.n_accepted, b.n_rejected, b.n_rhs)
    np.testing.assert_array_equal(a.y_out[-1], b.y_out[-1])


def test_step_counts_match_scipy_rk45():
    w, T = 2.0, 10.0
    for rtol in (1e-4, 1e-7, 1e-10):
        s = solve(MODEL_HARMONIC, [1.0, 0.0], T, params=[w], rtol=rtol, atol=1e-2 * rtol)
        r = solve_ivp(
            lambda t, y: [y[1], -w * w * y[0]], (0, T), [1.0, 0.0], method="RK45", rtol=rtol, atol=1e-2 * rtol
        )
        n_sp = len(r.t) - 1
        assert abs(s.n_accepted - n_sp) <= 0.3 * n_sp
        assert abs(s.n_rhs - r.nfev) <= 0.3 * r.nfev


# ---------------------------------------------------------------- Kepler
def _kepler_setup(ecc=0.6, mu=1.0, a=1.0):
    rp = a * (1 - ecc)
    return np.array([rp, 0.0, 0.0, math.sqrt(mu * (1 + ecc) / rp)]), 2 * np.pi * math.sqrt(a**3 / mu)


def test_kepler_invariants_and_scipy_dop853():
    mu = 1.0
    y0, period = _kepler_setup(mu=mu)
    tt = np.linspace(0.0, 2 * period, 101)
    s = solve(MODEL_KEPLER, y0, 2 * period, params=[mu], rtol=1e-10, atol=1e-12, t_out=tt, stats=[0.0, np.inf])
    assert s.status == status.OK and s.t_reached == 2 * period
    y = s.y_out
    energy = 0.5 * (y[:, 2] ** 2 + y[:, 3] ** 2) - mu / np.hypot(y[:, 0], y[:, 1])
    ang = y[:, 0] * y[:, 3] - y[:, 1] * y[:, 2]
    assert np.abs(energy - energy[0]).max() < 1e-8
    assert np.abs(ang - ang[0]).max() < 1e-8
    assert np.abs(y[-1] - y0).max() < 1e-7  # periodic
    # observe() sees the step ends: max/min radius close to apo/peri-centre, never beyond
    assert 1.6 * (1 - 1e-4) < s.stats[0] < 1.6 + 1e-9
    assert 0.4 - 1e-9 < s.stats[1] < 0.4 * (1 + 1e-4)

    buf = np.empty(4)
    modes, params = np.zeros(1, np.int64), np.array([mu])
    work = np.empty(max(models.n_work(MODEL_KEPLER), 1))

    def f(t, yy):
        models.rhs(MODEL_KEPLER, t, np.ascontiguousarray(yy, dtype=np.float64), modes, params, buf, work)
        return buf.copy()

    ref = solve_ivp(f, (0.0, 2 * period), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=tt)
    assert np.abs(y - ref.y.T).max() < 1e-7


# ---------------------------------------------------------------- stops and landing
def test_exact_landing_on_stops_and_t_end_with_mode_change():
    z0, ts0, ts1, T = 1.0, 0.2, 0.3, 0.4  # gravity off on [0.2, 0.3), on again after
    tt = np.array([0.0, ts0, 0.25, ts1, T])
    s = solve(
        MODEL_BOUNCE,
        [z0, 0.0],
        T,
        modes=[1, 0, 0],
        params=[G, E_REST],
        t_stops=[ts0, ts1],
        t_out=tt,
        rtol=1e-6,
        atol=1e-9,
    )
    assert s.status == status.OK and s.n_events == 0
    assert s.t_reached == T  # bitwise
    z1, v1 = z0 - 0.5 * G * ts0**2, -G * ts0  # at the first stop
    z2 = z1 + v1 * (ts1 - ts0)  # free flight
    dt = T - ts1
    exact = np.array(
        [[z0, 0.0], [z1, v1], [z1 + v1 * 0.05, v1], [z2, v1], [z2 + v1 * dt - 0.5 * G * dt**2, v1 - G * dt]]
    )
    np.testing.assert_allclose(s.y_out, exact, rtol=0, atol=1e-13)  # ballistic: DP5 exact
    np.testing.assert_array_equal(s.modes, [1, 0, 0])  # toggled twice


def test_stops_outside_interval_are_ignored_and_t_end_on_stop():
    s = solve(MODEL_BOUNCE, [1.0, 0.0], 0.3, modes=[1, 0, 0], params=[G, E_REST], t_stops=[-1.0, 0.0, 0.3, 5.0])
    # -1 and 0 (<= t0) and 5 (> t_end) ignored; 0.3 == t_end: on_stop called there
    assert s.status == status.OK and s.t_reached == 0.3
    assert s.modes[0] == 0


# ---------------------------------------------------------------- events
@pytest.mark.parametrize("apex", [False, True])
def test_bounce_impact_times_state_and_counts(apex):
    z0, T = 1.0, 2.0
    params = [G, E_REST, 1.0] if apex else [G, E_REST]
    t_imp = impact_times(z0, G, E_REST, T)
    assert len(t_imp) == 3
    per_impact = 2 if apex else 1
    for k, tk in enumerate(t_imp):
        # stopping at event number k*per_impact + 1 gives its located time
        s = solve(
            MODEL_BOUNCE, [z0, 0.0], T, modes=[1, 0, 0], params=params, rtol=1e-9, atol=1e-12, max_events=k * per_impact
        )
        assert s.status == status.TOO_MANY_EVENTS
        assert s.t_reached == pytest.approx(tk, abs=1e-10)
        assert s.modes[1] == k  # handler not called
    s = solve(
        MODEL_BOUNCE,
        [z0, 0.0],
        T,
        modes=[1, 0, 0],
        params=params,
        rtol=1e-9,
        atol=1e-12,
        stats=[0.0, 1.0],
        t_out=[t_imp[0], t_imp[0] + 0.01, T],
    )
    assert s.status == status.OK
    assert s.n_events == per_impact * 3 and s.modes[1] == 3
    assert s.modes[2] == (3 if apex else 0)
    u1 = math.sqrt(2 * G * z0)
    np.testing.assert_allclose(s.y_out[1], [E_REST * u1 * 0.01 - 0.5 * G * 1e-4, E_REST * u1 - G * 0.01], atol=1e-9)
    assert s.stats[0] == pytest.approx(z0) and s.stats[1] > -1e-12  # no penetration


def test_smooth_event_location_harmonic_zero_crossings():
    # downward zero crossings of cos t at pi/2 + 2 pi k (modes[0] = 1 enables the event)
    for k in range(3):
        s = solve(MODEL_HARMONIC, [1.0, 0.0], 20.0, modes=[1, 0], params=[1.0], rtol=1e-12, atol=1e-14, max_events=k)
        assert s.status == status.TOO_MANY_EVENTS and s.n_events == k + 1
        assert s.t_reached == pytest.approx(np.pi / 2 + 2 * np.pi * k, abs=1e-10)
    s = solve(MODEL_HARMONIC, [1.0, 0.0], 20.0, modes=[1, 0], params=[1.0], rtol=1e-8, atol=1e-10)
    assert s.status == status.OK and s.n_events == 3 and s.modes[1] == 3
    # disabled event: no location, same step sequence as without events
    s0 = solve(MODEL_HARMONIC, [1.0, 0.0], 20.0, modes=[0, 0], params=[1.0], rtol=1e-8, atol=1e-10)
    assert s0.n_events == 0 and s0.modes[1] == 0


def test_event_output_left_limit_and_grid_after_event():
    z0 = 1.0
    t1 = impact_times(z0, G, E_REST, 1.0)[0]
    tt = np.linspace(0.0, 0.6, 61)
    s = solve(MODEL_BOUNCE, [z0, 0.0], 0.6, modes=[1, 0, 0], params=[G, E_REST], rtol=1e-9, atol=1e-12, t_out=tt)
    u1 = math.sqrt(2 * G * z0)
    exact = np.where(
        tt[:, None] < t1,
        np.c_[z0 - 0.5 * G * tt**2, -G * tt],
        np.c_[E_REST * u1 * (tt - t1) - 0.5 * G * (tt - t1) ** 2, E_REST * u1 - G * (tt - t1)],
    )
    np.testing.assert_allclose(s.y_out, exact, atol=1e-9)


def test_zeno_stops_with_too_many_events():
    z0, e = 1.0, 0.8
    u1 = math.sqrt(2 * G * z0)
    t_zeno = math.sqrt(2 * z0 / G) + 2 * e * u1 / (G * (1 - e))
    s = solve(
        MODEL_BOUNCE,
        [z0, 0.0],
        10.0,
        modes=[1, 0, 0],
        params=[G, e],
        rtol=1e-10,
        atol=1e-12,
        max_events=60,
        t_out=[0.0, 10.0],
    )
    assert s.status == status.TOO_MANY_EVENTS
    assert s.n_events == 61 and s.modes[1] == 60
    assert s.t_reached < t_zeno and t_zeno - s.t_reached < 1e-3
    assert np.isnan(s.y_out[1]).all()  # beyond t_reached: NaN


# ---------------------------------------------------------------- status codes
def test_max_rhs_evals():
    s = solve(MODEL_HARMONIC, [1.0, 0.0], 100.0, params=[1.0], max_rhs=100)
    assert s.status == status.MAX_RHS_EVALS and s.n_rhs <= 100 and s.t_reached < 100.0


def test_blowup_fails_cleanly():
    s = solve(MODEL_BLOWUP, [1.0], 2.0, params=[1.0], t_out=[0.5, 2.0])
    assert s.status in (status.STEP_UNDERFLOW, status.NONFINITE_STATE)
    assert 0.99 < s.t_reached < 1.01
    assert s.y_out[0, 0] == pytest.approx(2.0, rel=1e-5) and np.isnan(s.y_out[1, 0])


def test_nonfinite_rhs_mid_run():
    s = solve(MODEL_POISON, [0.0], 2.0, params=[0.5], t_out=[0.25, 1.0])
    assert s.status == status.NONFINITE_STATE
    assert s.t_reached == pytest.approx(0.5, abs=1e-12) and s.t_reached < 0.5
    assert s.y_out[0, 0] == pytest.approx(0.25) and np.isnan(s.y_out[1, 0])


def test_nonfinite_at_start():
    s = solve(MODEL_HARMONIC, [1.0, 0.0], 1.0, params=[np.nan])
    assert s.status == status.NONFINITE_STATE and s.t_reached == 0.0 and s.n_accepted == 0


def test_invalid_input_and_trivial_interval():
    n_out = 2
    args = dict(
        modes=np.zeros(1, np.int64),
        params=np.array([1.0]),
        t_stops=np.empty(0),
        t_out=np.array([0.0, 1.0]),
        stats=np.zeros(1),
    )

    def run(y0, t_end, atol, rtol=1e-6, y_out=None):
        y_out = np.empty((n_out, 2)) if y_out is None else y_out
        return integrate(
            MODEL_HARMONIC,
            y0,
            args["modes"],
            args["params"],
            0.0,
            t_end,
            controls(rtol, atol),
            Record(args["t_stops"], args["t_out"], y_out, args["stats"]),
        )[0]

    y0 = np.array([1.0, 0.0])
    assert run(y0, 1.0, np.full(2, 1e-9)) == status.OK
    assert run(y0, 1.0, np.full(3, 1e-9)) == status.INVALID_INPUT  # atol size
    assert run(y0, 1.0, np.array([1e-9, 0.0])) == status.INVALID_INPUT  # atol <= 0
    assert run(y0, -1.0, np.full(2, 1e-9)) == status.INVALID_INPUT  # t_end < t0
    assert run(y0, 1.0, np.full(2, 1e-9), rtol=np.nan) == status.INVALID_INPUT
    assert run(y0, 1.0, np.full(2, 1e-9), y_out=np.empty((3, 2))) == status.INVALID_INPUT
    s = solve(MODEL_HARMONIC, [1.0, 0.0], 0.0, params=[1.0], t_out=[-1.0, 0.0])
    assert s.status == status.OK and s.n_accepted == 0 and s.t_reached == 0.0
    assert np.isnan(s.y_out[0]).all() and (s.y_out[1] == [1.0, 0.0]).all()


def test_status_messages():
    codes = (
        status.OK,
        status.STEP_UNDERFLOW,
        status.MAX_RHS_EVALS,
        status.NONFINITE_STATE,
        status.TOO_MANY_EVENTS,
        status.INVALID_INPUT,
    )
    assert codes == (0, 1, 2, 3, 4, 5)
    campaign = (status.RUNNER_EXCEPTION, status.INVALID_CASE, status.WATCHDOG, status.BAD_OUTPUT)
    assert campaign == (100, 101, 102, 103)  # stored in datasets: the numbers never change
    assert set(status.STATUS_MESSAGES) == set(codes) | set(campaign)  # every code named, one table
    assert len({status.name(c) for c in status.STATUS_MESSAGES}) == len(status.STATUS_MESSAGES)
    assert status.describe(1).startswith("1 step_underflow:")
    assert status.name(4) == "too_many_events" and status.name(99) == "unknown"


# ---------------------------------------------------------------- interface details
def test_direct_call_inputs_not_modified_and_modes_in_place():
    y0 = np.array([1.0, 0.0])
    modes = np.array([1, 0], dtype=np.int64)
    t_out = np.linspace(0.0, 10.0, 11)
    y_out = np.empty((11, 2))
    stats = np.zeros(1)
    res = integrate(
        MODEL_HARMONIC,
        y0,
        modes,
        np.array([1.0]),
        0.0,
        10.0,
        controls(1e-8, np.full(2, 1e-10), h0=0.1, h_max=0.5, max_rhs=1_000_000, max_events=100),
        Record(np.empty(0), t_out, y_out, stats),
    )
    st, t_reached, n_acc, n_rej, n_rhs, n_ev = res
    assert st == status.OK and t_reached == 10.0 and n_ev == 2 and modes[1] == 2
    np.testing.assert_array_equal(y0, [1.0, 0.0])
    assert stats[0] == pytest.approx(1.0, abs=1e-8)  # observe: max |x|
    assert n_acc >= 20  # h_max = 0.5 respected
    np.testing.assert_allclose(y_out, harmonic_exact(t_out, 1.0), atol=1e-7)


def test_dispatch_sizes():
    assert [models.n_events(m) for m in (MODEL_HARMONIC, MODEL_KEPLER, MODEL_BOUNCE)] == [1, 0, 2]
    assert models.n_work(MODEL_HARMONIC) == 0


def test_module_constants():
    assert dopri5.MIN_STEP_ULPS == 10.0 and dopri5.STAGE_RHS == 6
    assert dopri5.ERROR_EXPONENT == pytest.approx(-0.2)


# ---------------------------------------------------------------- state at a located switch
@pytest.mark.parametrize("rtol", [1e-6, 1e-9])
def test_switch_state_from_dense_output_agrees_with_retaken_step(rtol):
    # harmonic zero crossings (smooth g, exact answer): the dense state at the switch and the
    # re-taken 5th-order step locate the same crossings, both within the tolerance of the exact one
    kw = dict(modes=[1, 0], params=[1.0], rtol=rtol, atol=rtol * 1e-2)
    for k in range(3):
        a = solve(MODEL_HARMONIC, [1.0, 0.0], 20.0, max_events=k, **kw)
        b = solve(MODEL_HARMONIC, [1.0, 0.0], 20.0, max_events=k, switch_dense=False, **kw)
        exact = np.pi / 2 + 2 * np.pi * k
        assert a.status == b.status == status.TOO_MANY_EVENTS
        assert abs(a.t_reached - exact) < 10 * rtol and abs(b.t_reached - exact) < 10 * rtol
    a = solve(MODEL_HARMONIC, [1.0, 0.0], 20.0, t_out=[20.0], **kw)
    b = solve(MODEL_HARMONIC, [1.0, 0.0], 20.0, t_out=[20.0], switch_dense=False, **kw)
    assert a.n_events == b.n_events == 3
    np.testing.assert_allclose(a.y_out[0], harmonic_exact(np.array([20.0]), 1.0)[0], atol=100 * rtol)
    assert a.n_rhs <= b.n_rhs


def test_bounce_with_retaken_switch_steps():
    # the reference path (every switch re-taken) keeps the exact impact times
    z0, T = 1.0, 2.0
    t_imp = impact_times(z0, G, E_REST, T)
    for k, tk in enumerate(t_imp):
        s = solve(
            MODEL_BOUNCE,
            [z0, 0.0],
            T,
            modes=[1, 0, 0],
            params=[G, E_REST],
            rtol=1e-9,
            atol=1e-12,
            max_events=k,
            switch_dense=False,
        )
        assert s.status == status.TOO_MANY_EVENTS
        assert s.t_reached == pytest.approx(tk, abs=1e-10)


# ---------------------------------------------------------------- event location (Brent) and anticipation
def _stages_for_quartic(coef, h):
    """Stage rows K (7 x 1) whose dense output is y0 + sum_k coef[k] x^(k+1) (k = 0..3): the weights
    b_i(x) of the continuous extension span x..x^4, so the stage values solve a small linear system."""
    from mc.core.rk import tableau_dopri5 as tableau

    P = np.asarray(tableau.P, dtype=float)  # b_i(x) = sum_k P[i, k] x^(k+1)
    k_rows, *_ = np.linalg.lstsq(P.T, np.asarray(coef, dtype=float) / h, rcond=None)
    np.testing.assert_allclose(P.T @ k_rows * h, coef, rtol=0, atol=1e-12 * np.max(np.abs(coef)))
    return k_rows.reshape(7, 1)


@pytest.mark.parametrize(
    "coef, g0, max_iter",
    [
        # a tether just re-armed: g = 1e-9 at x = 0, a hump, slack again at x ~ 0.84 (the pattern on which
        # Illinois, the previous root finder, crawled away from x = 0: 16 iterations; Brent 10)
        ([4.0e-3, 2.0e-3, -8.0e-3, 0.0], 1e-9, 10),
        ([-1.0, 0.0, 0.0, 0.0], 0.3, 2),  # linear: the secant point, then the closing step
        ([0.0, 0.0, 0.0, -1.0], 1e-3, 13),  # flat start: 1e-3 - x^4, root at 0.178 (Illinois 17)
        ([0.5, -2.0, 0.0, 0.0], 0.01, 9),  # a hump and a steep fall (Illinois 12)
    ],
)
def test_locate_brent_finds_the_root_of_the_dense_output_in_few_iterations(coef, g0, max_iter):
    h, t = 0.01, 100.0
    K = _stages_for_quartic(coef, h)
    y = np.array([g0])
    p = np.polynomial.Polynomial([g0] + list(coef))
    roots = [r.real for r in p.roots() if abs(r.imag) < 1e-12 and 0.0 < r.real <= 1.0]
    x_true = min(roots)
    gb = p(1.0)
    assert gb <= 0.0
    tol_x = dopri5.EVENT_TOL_U * dopri5.EPS * (abs(t) + h) / h
    S = dopri5._alloc_stages(MODEL_HARMONIC, 1)
    S.y[:] = y
    S.K[:] = K
    pb = dopri5.Problem(MODEL_HARMONIC, np.array([1, 0], np.int64), np.zeros(1), np.zeros(1), None)
    x, n_it = dopri5._locate(pb, 0, t, h, (0.0, g0), (1.0, gb), tol_x, S, np.ones(1))
    assert p(x) <= 0.0  # the returned end has crossed
    assert x_true <= x <= x_true + tol_x + 1e-15  # and lies within the tolerance past the root
    assert n_it <= max_iter


def test_anticipated_steps_keep_the_crossings_and_save_retakes():
    # harmonic zero crossings: the predicted crossings end steps just past them; the same 32 events,
    # the same accuracy against the exact solution, fewer rhs evaluations than without anticipation
    for rtol in (1e-6, 1e-9):
        kw = dict(modes=[1, 0], params=[1.0], rtol=rtol, atol=rtol * 1e-2, t_out=[200.0])
        a = solve(MODEL_HARMONIC, [1.0, 0.0], 200.0, **kw)
        b = solve(MODEL_HARMONIC, [1.0, 0.0], 200.0, anticipate=False, **kw)
        exact = harmonic_exact(np.array([200.0]), 1.0)[0]
        assert a.n_events == b.n_events == 32
        assert np.max(np.abs(a.y_out[0] - exact)) < 50 * rtol
        assert np.max(np.abs(a.y_out[0] - b.y_out[0])) < 5 * rtol
        assert a.n_rhs < b.n_rhs
    # and the impact times of the bouncing ball (a C1 kink at each impact) stay exact
    t_imp = impact_times(1.0, G, E_REST, 2.0)
    for k, tk in enumerate(t_imp):
        s = solve(
            MODEL_BOUNCE, [1.0, 0.0], 2.0, modes=[1, 0, 0], params=[G, E_REST], rtol=1e-9, atol=1e-12, max_events=k
        )
        assert s.status == status.TOO_MANY_EVENTS
        assert s.t_reached == pytest.approx(tk, abs=1e-10)


def _micro(y0, h, w=1.0, t=0.3, rtol=1e-8, atol=1e-10):
    y = np.array(y0, float)
    f = np.array([y[1], -w * w * y[0]])
    S = dopri5._alloc_stages(MODEL_HARMONIC, 2)
    S.y[:] = y
    S.f[:] = f
    ctl = controls(rtol, np.full(2, atol))
    pb = dopri5.Problem(MODEL_HARMONIC, np.array([0, 0], np.int64), np.array([w]), np.zeros(1), ctl)
    err = dopri5._micro_step(pb, t, h, t + h, S)
    return y, f, S.K.copy(), S.y_new.copy(), err


def test_micro_step_is_heun_and_its_dense_output_the_quadratic_interpolant():
    # the micro-step (a Heun-Euler step for steps tiny against the controller's) on x'' = -x: y_new is
    # Heun's y + h (f + k2)/2, the error estimate the scaled RMS of the Euler-Heun difference h (k2 - f)/2,
    # and the DOPRI5 continuous extension on the stage rows it fills reproduces the quadratic interpolant
    # y + h (x f + x^2 (k2 - f)/2) (exact for a linear f), y_new at x = 1
    h, rtol, atol = 1e-3, 1e-8, 1e-10
    y, f, K, y_new, err = _micro(([0.8, -0.6]), h, rtol=rtol, atol=atol)
    k2 = np.array([y[1] + h * f[1], -(y[0] + h * f[0])])
    np.testing.assert_allclose(y_new, y + 0.5 * h * (f + k2), rtol=0, atol=1e-16)
    sc = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
    assert err == pytest.approx(math.sqrt(np.mean((0.5 * h * (k2 - f) / sc) ** 2)), rel=1e-9)
    out = np.empty(2)
    for x in (0.0, 0.1, 0.5, 0.98, 1.0):
        dopri5._dense(y, K, h, x, out)
        np.testing.assert_allclose(out, y + h * (x * f + 0.5 * x * x * (k2 - f)), rtol=0, atol=1e-16)
    # second order: the local error against the exact solution falls 8x per halving of h
    errs = []
    for hh in (1e-2, 5e-3, 2.5e-3):
        y, f, K, y_new, _ = _micro([0.8, -0.6], hh)
        errs.append(np.max(np.abs(y_new - harmonic_exact(np.array([hh]), 1.0, x0=y[0], v0=y[1])[0])))
    assert 7.0 < errs[0] / errs[1] < 9.0 and 7.0 < errs[1] / errs[2] < 9.0


def test_recurrence_prediction_needs_two_agreeing_intervals_of_the_same_kind():
    # firings newest first: ..., 10.0 (long interval 5e-3 after 9.995), 10.0 + 1e-9 (short) -> the next
    # firing is predicted one long interval after the newest: 10.000000001 + 5e-3
    m = dopri5.ANTICIPATE_MARGIN
    t1 = 10.0 + 1e-9
    periodic = np.array([[t1, 10.0, 10.0 - 5e-3 + 1e-9, 10.0 - 5e-3, 10.0 - 10e-3 + 1e-9]])
    armed = np.array([True])
    t = 10.002
    h = dopri5._anticipate_recurrence(armed, periodic, t, -1.0)
    assert h == pytest.approx((t1 + (periodic[0, 1] - periodic[0, 2]) - t) * (1 + m), rel=1e-9)
    assert dopri5._anticipate_recurrence(armed, periodic, t, 1e-4) == 1e-4  # an earlier one stays
    assert dopri5._anticipate_recurrence(np.array([False]), periodic, t, -1.0) == -1.0
    drifting = periodic.copy()
    drifting[0, 4] -= 0.02 * 5e-3  # the long intervals differ by 2 % > RECUR_TOL
    assert dopri5._anticipate_recurrence(armed, drifting, t, -1.0) == -1.0
    young = periodic.copy()
    young[0, 4] = np.nan  # fewer than five firings
    assert dopri5._anticipate_recurrence(armed, young, t, -1.0) == -1.0
    assert dopri5._anticipate_recurrence(armed, periodic, 10.006, -1.0) == -1.0  # predicted time passed
    fire = np.array([True, False])
    tf = np.full((2, dopri5.N_RECUR), np.nan)
    for tk in (1.0, 2.0, 3.0):
        dopri5._record_firings(fire, tk, tf)
    assert list(tf[0, :3]) == [3.0, 2.0, 1.0] and np.isnan(tf[0, 3:]).all() and np.isnan(tf[1]).all()


def test_step_trace_records_every_accepted_step():
    # harmonic zero crossings with a trace: one row per accepted step (time increasing to t_end, the
    # steps summing to the interval), the 32 located events at the ends of their steps, the rhs count
    # increasing to the total, and the same solution as without a trace
    kw = dict(modes=[1, 0], params=[1.0], rtol=1e-8, atol=1e-10, t_out=[200.0])
    tr = np.full((5000, dopri5.N_TRACE), np.nan)
    a = solve(MODEL_HARMONIC, [1.0, 0.0], 200.0, trace=tr, **kw)
    b = solve(MODEL_HARMONIC, [1.0, 0.0], 200.0, **kw)
    assert np.array_equal(a.y_out, b.y_out) and a.n_accepted == b.n_accepted < 5000
    rows = tr[: a.n_accepted]
    assert np.isnan(tr[a.n_accepted :]).all()
    assert np.all(np.diff(rows[:, dopri5.TR_T]) > 0) and rows[-1, dopri5.TR_T] == 200.0
    assert rows[:, dopri5.TR_H].sum() == pytest.approx(200.0, rel=1e-12)
    ev = rows[:, dopri5.TR_EVENT]
    assert (ev == 0).sum() == a.n_events == 32 and set(np.unique(ev)) == {-1.0, 0.0}
    np.testing.assert_allclose(np.cos(rows[ev == 0, dopri5.TR_T]), 0.0, atol=1e-7)  # x = cos t crosses 0
    assert np.all(np.diff(rows[:, dopri5.TR_RHS]) > 0) and rows[-1, dopri5.TR_RHS] <= a.n_rhs
    assert rows[:, dopri5.TR_REJECTED].sum() == a.n_rejected
    assert ((rows[:, dopri5.TR_FLAGS].astype(int) & int(dopri5.TRF_ANTICIPATED)) != 0).sum() > 16


def test_core_kernels_are_compiled_without_reference_counting_or_zero_division_tests():
    # mc/core/jit.py: every kernel but the allocating drivers (and integrate's allocators of its arrays,
    # called once per run) is compiled with _nrt=False (a call between NRT kernels costs an atomic
    # incref/decref per array argument, ~50 ns); a new kernel decorated with plain @njit(cache=True)
    # would silently bring that cost back
    import importlib
    import pkgutil

    import mc.core
    from numba.core.registry import CPUDispatcher
    from mc.core import jit
    from mc.core.rk import driver

    assert jit.KERNEL["_nrt"] is False and "_nrt" not in jit.ALLOC
    allocating = {"integrate", "integrate_fixed", "_alloc_stages", "_alloc_events", "_alloc_peaks"}
    seen = set()
    # every module of mc/core (the geocentric model is split by role into several files)
    core_modules = [importlib.import_module(m.name) for m in pkgutil.walk_packages(mc.core.__path__, prefix="mc.core.")]
    assert {dopri5, models, driver} <= set(core_modules)
    for mod in core_modules:
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == mod.__name__:
                seen.add(name)
                assert obj.targetoptions.get("_nrt", True) is (name in allocating), (mod.__name__, name)
                # no per-division zero test (it blocks vectorisation; the core reports NaN/inf as
                # NONFINITE_STATE instead of raising)
                assert obj.targetoptions.get("error_model") == "numpy", (mod.__name__, name)
    assert allocating <= seen and {"geo_rhs", "geo_event_one", "_locate", "rhs", "harmonic_rhs"} <= seen


def test_dop853_matches_scipy_and_the_exact_solution_with_fewer_rhs():
    # DOP853 (controls(high_order=True), tableau in mc/core/rk/tableau_dop853.py) on x'' = -x: the grid values (its
    # 7th-order dense output) within the tolerance of the exact solution, the same 32 zero crossings
    # located, far fewer rhs evaluations than DOPRI5; and the same accepted steps and rhs count as
    # scipy's DOP853 on an event-free interval (same tableau, controller and initial step)
    t_out = np.linspace(0.0, 200.0, 401)
    for rtol in (1e-6, 1e-9, 1e-12):
        kw = dict(modes=[1, 0], params=[1.0], rtol=rtol, atol=rtol * 1e-2, t_out=t_out)
        a = solve(MODEL_HARMONIC, [1.0, 0.0], 200.0, high_order=True, **kw)
        b = solve(MODEL_HARMONIC, [1.0, 0.0], 200.0, **kw)
        assert a.success and a.n_events == b.n_events == 32
        assert np.max(np.abs(a.y_out[:, 0] - np.cos(t_out))) < 30 * rtol
        assert a.n_rhs < 0.6 * b.n_rhs
    f = lambda t, y: [y[1], -y[0]]  # noqa: E731
    ref = solve_ivp(f, (0.0, 20.0), [1.0, 0.0], method="DOP853", rtol=1e-9, atol=1e-11)
    c = solve(MODEL_HARMONIC, [1.0, 0.0], 20.0, modes=[0, 0], params=[1.0], rtol=1e-9, atol=1e-11, high_order=True)
    assert c.success and c.n_events == 0
    assert abs(c.n_accepted - (ref.t.size - 1)) <= 1
    np.testing.assert_allclose(c.y_out[-1], ref.y[:, -1], rtol=0, atol=1e-10)


def test_dop853_dense_output_is_the_step_and_seventh_order():
    # one DOP853 step of x'' = -x: the dense output reproduces y at x = 0 and y_new at x = 1, its
    # derivative f at both ends; its error against the exact solution at mid-step falls ~2^8 per
    # halving of h (7th-order interpolant, local error O(h^8))
    ctl = controls(1e-9, np.full(2, 1e-11))
    errs = []
    for h in (0.4, 0.2, 0.1):
        S = dopri5._alloc_stages(MODEL_HARMONIC, 2)
        S.y[:] = [1.0, 0.0]
        S.f[:] = [0.0, -1.0]
        modes, params = np.array([0, 0], np.int64), np.array([1.0])
        pb = dopri5.Problem(MODEL_HARMONIC, modes, params, np.zeros(1), ctl)
        dopri5._dp8_step(pb, 0.0, h, h, S)
        assert S.dk[0] == dopri5.DENSE_F_PENDING
        dopri5._ensure_dense(pb, 0.0, h, S)
        assert S.dk[0] == dopri5.DENSE_F and S.dk[1] == dopri5.DENSE8_RHS
        out = np.empty(2)
        dopri5._dense_any(S, h, 0.0, out)
        np.testing.assert_array_equal(out, S.y)
        dopri5._dense_any(S, h, 1.0, out)
        np.testing.assert_allclose(out, S.y_new, rtol=0, atol=1e-16)
        dopri5._dense_deriv_any(S, h, 0.0, out)
        np.testing.assert_allclose(out, S.f, rtol=0, atol=1e-14)
        dopri5._dense_deriv_any(S, h, 1.0, out)
        np.testing.assert_allclose(out, S.K8[12], rtol=0, atol=1e-14)
        dopri5._dense_any(S, h, 0.5, out)
        errs.append(abs(out[0] - math.cos(0.5 * h)))
    assert ctl.high_order is False
    assert 150 < errs[0] / errs[1] < 400 and 150 < errs[1] / errs[2] < 400
