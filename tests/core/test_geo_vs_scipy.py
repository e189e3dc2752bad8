"""Independent checks of the geocentric kernel (mc/core/geocentric.py) and of our DOPRI5 driver.

a. the plain-NumPy re-implementation of eqs (4.1)-(4.8) (tests/oracles/reference_rhs.py) equals
   geo_rhs to ~1e-12 relative on random perturbed states, for every combination of the 7 modes;
b. the full model integrated by mc.core.rk.integrate (an event-free interval: nominal case,
   0-20 s, thrust on, all tethers taut, all reels paying out) agrees with
   scipy.integrate.solve_ivp(DOP853) at rtol 1e-12 on the same right-hand side;
c. Encke vs direct (absolute geocentric) coordinates: a taut, locked, spinning triangle with short
   tethers (L = 0.25 m) integrated 50 s with the same fixed steps in both coordinates; the direct
   form's tensions carry round-off noise of order C_s ulp(R0)/L ~ 2.6e-5 N, the Encke form's do not.

Quick (< 30 s): the numba kernels come from the on-disk cache; the NumPy RHS costs ~0.1-0.2 ms.
"""

import math
from itertools import product

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mc.model.case import load_case
from mc.core import geocentric as g
from mc.core import models
from mc.core.rk import Record, controls, integrate
from mc.model.geosetup import build_setup
from mc.model.simulate import nominal_program_for

from tests.oracles.reference_rhs import ReferenceModel  # noqa: E402

# blocks of the state for error reporting
_BLOCKS = {
    "drho": [18 * k + i for k in range(3) for i in range(0, 3)],
    "dv": [18 * k + i for k in range(3) for i in range(3, 6)],
    "dE": [18 * k + i for k in range(3) for i in range(6, 15)],
    "dw": [18 * k + i for k in range(3) for i in range(15, 18)],
    "dL": [54, 56, 58],
    "dLdot": [55, 57, 59],
}


def _setup(name, **over):
    case = load_case(name)
    if over:
        case = case.replace(**over)
    return case, build_setup(case, nominal_program_for(case))


def _random_rotation(rng, angle):
    """Rotation by a random axis and the given angle (Rodrigues)."""
    ax = rng.standard_normal(3)
    ax /= np.linalg.norm(ax)
    K = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _perturbed_state(rng, y0, params, L_scale):
    """A state near a deployment state: positions/velocities scaled randomly, DCMs rotated, body
    rates and reel lengths/rates perturbed (tethers both stretched and slack)."""
    y = y0.copy()
    scale = L_scale / max(np.linalg.norm(y0[0:3]), 1e-9)
    for k in range(3):
        o = 18 * k
        y[o : o + 3] = y0[o : o + 3] * scale * (
            1 + 0.05 * rng.standard_normal(3)
        ) + 0.01 * L_scale * rng.standard_normal(3)
        y[o + 3 : o + 6] = y0[o + 3 : o + 6] * (1 + 0.2 * rng.standard_normal(3)) + 0.05 * rng.standard_normal(3)
        E = y0[o + 6 : o + 15].reshape(3, 3)
        y[o + 6 : o + 15] = (_random_rotation(rng, rng.uniform(0, 0.5)) @ E).ravel()
        y[o + 15 : o + 18] = y0[o + 15 : o + 18] + 0.05 * rng.standard_normal(3)
    work = np.zeros(g.N_WORK)
    g.tether_geometry(y, params, work)
    for k in range(3):
        # strain 1e-3..1e-2, stretched or slack: T = C_s (|d| - L)/L is computed with a cancellation
        # that amplifies round-off by |d|/||d| - L| <= 1e3 (an implementation-independent floor)
        strain = rng.choice((-1.0, 1.0)) * rng.uniform(1e-3, 1e-2)
        y[g.OFF_REEL + 2 * k] = work[g.W_LEN + k] / (1.0 + strain)
        y[g.OFF_REEL + 2 * k + 1] = rng.normal(0.0, 0.3)
    return y


@pytest.mark.parametrize(
    "name, over",
    [
        ("nominal", {}),
        ("paper_perturbed", {}),  # unequal masses, CM offsets, J asymmetry
        ("nominal", {"inclination_deg": 51.6, "U_min_N": 0.0}),  # inclined orbit, a pure brake U >= 0
        ("nominal", {"U_min_N": -0.05, "U_max_N": 0.3}),  # both reel force limits active
        ("nominal", {"tether_damping_Ns": 400.0, "U_min_N": 0.0, "U_max_N": 10.0}),  # Kelvin-Voigt (D16), rated brake
    ],
)
def test_numpy_rhs_equals_geo_rhs(name, over):
    case, s = _setup(name, **over)
    ref = ReferenceModel(s.params)
    rng = np.random.default_rng(12345)
    work = np.zeros(g.N_WORK)
    d = np.empty(g.N_STATE)
    t_tab_end = s.params[g.P_TAB_T0] + s.params[g.P_TAB_DT] * (s.params[g.P_TAB_N] - 1)
    worst = {b: 0.0 for b in _BLOCKS}
    n_cmp = 0
    for trial in range(8):
        # tether scales from the initial 0.25 m to the final 500 m; times before, inside, after the table
        y = _perturbed_state(rng, s.y0, s.params, L_scale=[0.3, 3.0, 30.0, 300.0][trial % 4])
        t = [0.0, rng.uniform(0, 150), rng.uniform(150, t_tab_end), t_tab_end + 10.0][trial // 2 % 4]
        for bits in product((0, 1), repeat=g.N_MODES):
            modes = np.array(bits, dtype=np.int64)
            g.geo_rhs(t, y, modes, s.params, d, work)
            r = ref.rhs(t, y, modes)
            # scale of L'' = (T - U)/m_e: the size of its terms (T ~ U makes a cancellation)
            S = y[:54].reshape(3, 18)
            TU = (
                np.abs(ref.tensions(S[:, 0:3], S[:, 6:15].reshape(3, 3, 3), y[54::2], modes))
                + np.abs(ref.control_force(t, y[54::2], y[55::2]))
            ) / s.params[g.P_ME]
            for b, idx in _BLOCKS.items():
                scale = np.max(np.abs(d[idx]))
                if b == "dLdot" and modes[g.MODE_REEL_FREE :].any():
                    scale = max(scale, TU[modes[g.MODE_REEL_FREE :] == 1].max())
                if scale > 0.0:
                    worst[b] = max(worst[b], np.max(np.abs(r[idx] - d[idx])) / scale)
                else:
                    assert np.all(r[idx] == 0.0), (b, modes, r[idx])
            n_cmp += 1
    msg = (
        f"{name} {over}: {n_cmp} comparisons, worst block-relative differences (L'' relative to |T|+|U|) "
        + ", ".join(f"{b} {v:.1e}" for b, v in worst.items())
    )
    print(msg)
    assert max(worst.values()) < 1e-12, msg


def test_direct_rhs_consistent_with_encke():
    """The direct form is the same ODE: dV/dt = dv/dt + g_ref(t) exactly, the rest equal up to the
    round-off of absolute coordinates (|R| ~ 6.9e6 m, ulp ~ 9e-10 m)."""
    case, s = _setup("paper_perturbed")
    ref = ReferenceModel(s.params)
    rng = np.random.default_rng(7)
    modes = np.ones(g.N_MODES, dtype=np.int64)
    k3 = s.params[g.P_MU] / s.params[g.P_R0] ** 3
    for L_scale in (0.3, 300.0):
        y = _perturbed_state(rng, s.y0, s.params, L_scale)
        t = rng.uniform(0, 2000)
        Rref, _ = ref.reference_orbit(t)
        fe = ref.rhs(t, y, modes)
        fd = ref.rhs_direct(t, ref.to_direct(t, y), modes)
        acc_e = fe[:54].reshape(3, 18)[:, 3:6] - k3 * Rref  # add the reference orbit's gravity
        acc_d = fd[:54].reshape(3, 18)[:, 3:6]
        g0 = k3 * s.params[g.P_R0]
        # absolute positions hold the tether geometry to ~ulp(R0) = 9e-10 m: the tension error is
        # C_s ulp(R0)/L per tether (the round-off floor the Encke form removes)
        L = y[54::2]
        dT = 4 * s.params[g.P_CS] * np.spacing(s.params[g.P_R0]) / L
        tol_acc = 1e-13 * g0 + 2 * dT.max() / s.params[g.P_MASS : g.P_MASS + 3].min()
        err_acc = np.max(np.abs(acc_d - acc_e))
        assert err_acc < tol_acc, (L_scale, err_acc, tol_acc)
        # the torques and reel accelerations scale with the tensions: relative error <= dT/T
        Tmax = np.max(
            np.abs(
                ref.tensions(y[:54].reshape(3, 18)[:, 0:3], y[:54].reshape(3, 18)[:, 6:15].reshape(3, 3, 3), L, modes)
            )
        )
        for idx in (_BLOCKS["dw"], _BLOCKS["dLdot"]):
            sc = np.max(np.abs(fe[idx]))
            assert np.max(np.abs(fd[idx] - fe[idx])) <= 2 * dT.max() / Tmax * sc, (L_scale, idx)
        _, Vref = ref.reference_orbit(t)
        V = fd[_BLOCKS["drho"]].reshape(3, 3)
        np.testing.assert_allclose(
            V - Vref, fe[_BLOCKS["drho"]].reshape(3, 3), rtol=0, atol=2 * np.spacing(np.abs(Vref).max())
        )
        for idx in (_BLOCKS["dE"], _BLOCKS["dL"]):  # no positions in these
            np.testing.assert_array_equal(fd[idx], fe[idx])


# ---- b. integrate() vs solve_ivp(DOP853) ----------------------------------------------------------


def _ours(s, t1, rtol, atol_scale, t_stops):
    modes = s.modes0.copy()
    stats = np.zeros(g.N_STATS)
    g.init_stats(stats)
    y_out = np.empty((2, g.N_STATE))
    st, tr, na, nr, nf, ne = integrate(
        models.MODEL_GEOCENTRIC,
        s.y0,
        modes,
        s.params,
        0.0,
        t1,
        controls(rtol, s.atol * atol_scale),
        Record(np.asarray(t_stops, float), np.array([0.0, t1]), y_out, stats),
    )
    return dict(status=st, steps=na, rejected=nr, nfev=nf, events=ne, modes=modes.copy(), y=y_out[-1].copy())


def _errors(y, yr, s):
    """Scaled errors of a final state against the reference."""
    sides = lambda v: np.stack(
        [v[18 * ((k + 1) % 3) : 18 * ((k + 1) % 3) + 3] - v[18 * k : 18 * k + 3] for k in range(3)]
    )
    Sy, Sr = sides(y), sides(yr)
    e_side = np.max(np.linalg.norm(Sy - Sr, axis=1) / np.linalg.norm(Sr, axis=1))
    e_rho = max(np.max(np.abs(y[o : o + 3] - yr[o : o + 3])) for o in (0, 18, 36))
    e_E = max(np.max(np.abs(y[o + 6 : o + 15] - yr[o + 6 : o + 15])) for o in (0, 18, 36))
    e_w = max(
        np.max(np.abs(y[o + 15 : o + 18] - yr[o + 15 : o + 18])) / np.max(np.abs(yr[o + 15 : o + 18]))
        for o in (0, 18, 36)
    )
    e_L = np.max(np.abs(y[54::2] - yr[54::2]) / yr[54::2])
    return dict(side_rel=e_side, rho_abs_m=e_rho, E_abs=e_E, w_rel=e_w, L_rel=e_L)


def test_integrate_matches_solve_ivp_dop853():
    case, s = _setup("nominal")
    t1 = 20.0  # thrust on, all taut, reels paying out; no event before ~400 s
    assert t1 < case.t_e_s
    work = np.zeros(g.N_WORK)
    modes0 = s.modes0.copy()

    def f(t, y):
        d = np.empty(g.N_STATE)
        g.geo_rhs(t, y, modes0, s.params, d, work)
        return d

    ref = solve_ivp(f, (0.0, t1), s.y0, method="DOP853", rtol=1e-12, atol=s.atol * 1e-6)
    assert ref.success
    ref2 = solve_ivp(f, (0.0, t1), s.y0, method="DOP853", rtol=1e-13, atol=s.atol * 1e-7)
    yr, yr2 = ref.y[:, -1], ref2.y[:, -1]
    e_ref = _errors(yr, yr2, s)
    lines = [
        f"scipy DOP853 rtol 1e-12: {ref.nfev} rhs evals; vs rtol 1e-13: "
        + ", ".join(f"{k} {v:.1e}" for k, v in e_ref.items())
    ]
    results = {}
    # the case's default tolerances, then tighter ones (atol scaled like rtol, and not)
    for rtol, atol_pos in ((case.rtol, case.atol_pos_m), (1e-8, 1e-7), (1e-10, 1e-9), (1e-10, case.atol_pos_m)):
        atol_scale = atol_pos / case.atol_pos_m
        r = _ours(s, t1, rtol, atol_scale, [case.t_e_s])
        assert r["status"] == 0 and r["events"] == 0 and np.array_equal(r["modes"], modes0), r
        e = _errors(r["y"], yr, s)
        results[(rtol, atol_pos)] = e
        lines.append(
            f"ours rtol {rtol:g} atol_pos {atol_pos:g} m: {r['steps']} steps, {r['rejected']} rejected, "
            f"{r['nfev']} rhs evals; " + ", ".join(f"{k} {v:.1e}" for k, v in e.items())
        )
    msg = "\n".join(lines)
    print(msg)
    # the reference is far better than what is tested
    assert e_ref["side_rel"] < 1e-10 and e_ref["L_rel"] < 1e-11, msg
    # global error within a small multiple of the requested tolerance (relative side vectors, reels,
    # DCM entries; atol_pos on sides >= l0 = 0.25 m is a relative atol_pos/l0)
    for (rtol, atol_pos), e in results.items():
        tol = max(rtol, atol_pos / case.l0_m)
        assert e["side_rel"] < 10 * tol and e["L_rel"] < 10 * tol and e["E_abs"] < 10 * tol, msg
        assert e["w_rel"] < 100 * tol, msg


# ---- c. Encke vs direct coordinates ---------------------------------------------------------------


def _spinning_locked_state(case, s):
    """The rigid triangle of the nominal case spinning at omega0 about the orbit normal, no separation
    velocity, reels locked with the stretch that carries the centripetal load (taut, thrust off)."""
    y = s.y0.copy()
    E0 = y[6:15].reshape(3, 3)
    w_in = E0 @ np.asarray(case.omega0_radps)
    for k in range(3):
        o = 18 * k
        y[o + 3 : o + 6] = np.cross(w_in, y[o : o + 3])
    work = np.zeros(g.N_WORK)
    g.tether_geometry(y, s.params, work)
    rc = np.linalg.norm(y[0:3])
    T_eq = case.masses_kg[0] * (w_in @ w_in) * rc / math.sqrt(3.0)
    for k in range(3):
        y[g.OFF_REEL + 2 * k] = work[g.W_LEN + k] / (1.0 + T_eq / s.params[g.P_CS])
        y[g.OFF_REEL + 2 * k + 1] = 0.0
    modes = np.array([0, 1, 1, 1, 0, 0, 0], dtype=np.int64)
    return y, modes, T_eq


def _rk4(f, y, h, n, tension, every=1, kick=None):
    """Classical RK4 with fixed step; returns the tensions at every ``every``-th step end."""
    T = [tension(y)]
    for i in range(n):
        t = i * h
        k1 = f(t, y)
        k2 = f(t + h / 2, y + (h / 2) * k1)
        k3 = f(t + h / 2, y + (h / 2) * k2)
        k4 = f(t + h, y + h * k3)
        y = y + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        if kick is not None:
            y = kick(y)
        if (i + 1) % every == 0:
            T.append(tension(y))
    return np.array(T)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def _jitter(T):
    """White-noise level of a sampled signal from its 4th differences (var(D^4 e) = 70 var(e)):
    insensitive to the smooth part while (omega h)^4 << 1."""
    return float(np.sqrt(np.mean(np.square(np.diff(T, 4, axis=0))) / 70.0))


def test_encke_vs_direct_tension_noise():
    case, s = _setup("nominal")
    ref = ReferenceModel(s.params)
    y0, modes, T_eq = _spinning_locked_state(case, s)
    L = y0[54]
    Cs = s.params[g.P_CS]
    predicted = Cs * np.spacing(s.params[g.P_R0]) / L  # C_s ulp(R0) / L
    work = np.zeros(g.N_WORK)

    def f_encke(t, y):
        d = np.empty(g.N_STATE)
        g.geo_rhs(t, y, modes, s.params, d, work)
        return d

    def f_direct(t, Y):
        return ref.rhs_direct(t, Y, modes)

    def tension(y):  # from whatever positions the state holds (relative or absolute)
        S = y[:54].reshape(3, 18)
        return ref.tensions(S[:, 0:3], S[:, 6:15].reshape(3, 3, 3), y[54::2], modes)

    rng = np.random.default_rng(3)

    def ulp_kick(y):  # model of Encke's own round-off: +-1/2 ulp of every component per step
        return y + np.spacing(y) * rng.uniform(-0.5, 0.5, y.size)

    dur, h = 50.0, 5e-3  # max |lambda| of the locked triangle ~92 1/s: omega h <= 0.46
    n = int(round(dur / h))
    T_enc = _rk4(f_encke, y0, h, n, tension)
    T_dir = _rk4(f_direct, ref.to_direct(0.0, y0), h, n, tension)
    T_kick = _rk4(f_encke, y0, h, n, tension, kick=ulp_kick)
    T_ref = _rk4(f_encke, y0, h / 4, 4 * n, tension, every=4)  # tight reference (RK4 error / 256)

    jit_enc, jit_dir = _jitter(T_enc), _jitter(T_dir)
    dev_dir, dev_enc = _rms(T_dir - T_enc), _rms(T_kick - T_enc)  # same steps: truncation cancels
    err_dir, err_enc = _rms(T_dir - T_ref), _rms(T_enc - T_ref)
    last = slice(n // 2, None)
    msg = (
        f"taut locked triangle, L = {L:.3f} m, T = {T_eq:.4f} N, 50 s of RK4 at h = {h} s; "
        f"C_s ulp(R0)/L = {predicted:.2e} N\n"
        f"  high-frequency jitter of T: direct {jit_dir:.2e} N, Encke {jit_enc:.2e} N "
        f"(ratio {jit_dir / jit_enc:.0f})\n"
        f"  same steps: |T_direct - T_encke| rms {dev_dir:.2e} N (second half {_rms((T_dir - T_enc)[last]):.2e}); "
        f"Encke with 1/2-ulp kicks per step vs Encke {dev_enc:.2e} N (ratio {dev_dir / max(dev_enc, 1e-300):.1e})\n"
        f"  vs reference (RK4, h/4): direct {err_dir:.2e} N, Encke {err_enc:.2e} N (ratio {err_dir / err_enc:.0f}; "
        f"Encke's is RK4 truncation at h, not noise)"
    )
    print(msg)
    assert 0.1 * predicted < jit_dir < 10 * predicted, msg  # direct noise is C_s ulp(R0)/L
    assert jit_dir > 100 * jit_enc, msg
    assert dev_dir > 1e4 * dev_enc, msg
    # against the tight reference the Encke error is the RK4 truncation error of the stiff tether
    # oscillation (~5e-6 N amplitude, excited by the gravity gradient): the ratio is ~50-80, not 100
    assert err_dir > 20 * err_enc, msg
