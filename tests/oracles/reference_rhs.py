"""Plain-NumPy reference right-hand sides of the geocentric model (eqs 4.1-4.8): an independent,
readable re-implementation of ``mc.core.geocentric.geo_rhs`` for tests and benchmarks.

Written from the equations (module docstrings of mc/core/geocentric.py and geo_layout.py), not from the numba loops:
per-satellite quantities are (3, 3) arrays, rotations are matrix products, torques cross products
(row-wise, as np.cross).

    model = ReferenceModel(setup.params)
    dydt = model.rhs(t, y, modes)               # Encke form, same layout as geo_rhs
    Y = model.to_direct(t, y)                   # absolute geocentric R_k, V_k in place of rho_k, v_k
    dYdt = model.rhs_direct(t, Y, modes)        # direct form: gravity -mu R/|R|^3

State layout (N_STATE = 60), satellite k at offset 18 k: position (3), velocity (3), direction-cosine
matrix E_k row-major (9; columns = body axes in OXYZ), body rate w_k (3); reels at 54 + 2k: L_k, L_k'.
In the Encke form position/velocity are rho_k, v_k relative to the circular reference orbit; in the
direct form they are the absolute R_k, V_k (everything else identical).

Modes (int): [0] thrust on, [1 + k] tether k taut, [4 + k] reel k paying out (free).

Equations, satellite k, tether k from the front attachment of k to the back attachment of j = k+1:
    a_k = E_k r_front_k,  b_k = E_k r_back_k                      attachment points (inertial)
    d_k = (rho_j + b_j) - (rho_k + a_k)                           (4.3)
    T_k = C_s (|d_k| - L_k) / L_k   if taut, else 0              (4.2)
    f_k = T_k d_k / |d_k|: +f_k on k at a_k, -f_k on j at b_j     (4.1), (4.7)
    m_k rho_k'' = m_k (g(R_k) - g(R_ref)) + sum f + thrust E_k F_k   (4.1), Encke form
    J w' + w x J w = E^T M                                        (4.6)
    E' = E [w]x                                                  (4.8)
    L'' = (T_k - U_k) / m_e,  U_k = p_g (L - l) + w_g (L' - l')  (4.4), (4.5); 0 when the reel is locked
The differential gravity is evaluated as k3 (-rho + g(q) (R_ref + rho)) with
g = 1 - (1 + q)^(-3/2) = -expm1(-1.5 log1p(q)), q = rho.(rho + 2 R_ref) / R0^2  -- exact, and free of
the cancellation of -mu R/|R|^3 + mu R_ref/R0^3 (a different evaluation from the kernel's Battin f(q)).
"""

from __future__ import annotations

import math

import numpy as np

from mc.core import geocentric as g

__all__ = ["ReferenceModel", "cross", "skew"]


_I1 = [1, 2, 0]
_I2 = [2, 0, 1]
NEXT = _I1
"""Satellite index k + 1 (mod 3) for each k: x[NEXT][k] = x[k+1]."""
PREV = _I2
"""Satellite index k - 1 (mod 3)."""


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (k, 3) arrays (np.cross, without its ~20 us of Python overhead)."""
    return a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]


def skew(w: np.ndarray) -> np.ndarray:
    """[w]x for each row of w (k, 3) -> (k, 3, 3), [w]x v = w x v."""
    S = np.zeros((len(w), 3, 3))
    S[:, 0, 1], S[:, 0, 2] = -w[:, 2], w[:, 1]
    S[:, 1, 0], S[:, 1, 2] = w[:, 2], -w[:, 0]
    S[:, 2, 0], S[:, 2, 1] = -w[:, 1], w[:, 0]
    return S


def norm_rows(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ki,ki->k", a, a))


class ReferenceModel:
    """The geocentric model on a parameter vector of mc.model.geosetup.build_setup (same layout as geo_rhs)."""

    def __init__(self, params: np.ndarray):
        p = np.asarray(params, dtype=float)
        self.params = p
        self.mu = p[g.P_MU]
        self.R0 = p[g.P_R0]
        self.n = p[g.P_NORB]
        self.cosi, self.sini = p[g.P_COSI], p[g.P_SINI]
        self.m = p[g.P_MASS : g.P_MASS + 3].copy()
        self.J = p[g.P_J : g.P_J + 9].reshape(3, 3).copy()
        self.r_front = p[g.P_AFRONT : g.P_AFRONT + 9].reshape(3, 3).copy()
        self.r_back = p[g.P_ABACK : g.P_ABACK + 9].reshape(3, 3).copy()
        self.F_body = p[g.P_FDIR : g.P_FDIR + 9].reshape(3, 3).copy()
        self.Cs = p[g.P_CS]
        self.cd = p[g.P_CD]  # Kelvin-Voigt damping c_d, N s (docs/MODEL.md D16)
        self.me = p[g.P_ME]
        self.pg, self.wg = p[g.P_PG], p[g.P_WG]
        self.U_min, self.U_max = p[g.P_UMIN], p[g.P_UMAX]
        n_tab = int(p[g.P_TAB_N])
        t_tab = p[g.P_TAB_T0] + p[g.P_TAB_DT] * np.arange(n_tab)
        tab = p[g.P_TAB : g.P_TAB + 6 * n_tab].reshape(n_tab, 6)
        self._t_tab = t_tab
        self._l_tab = tab[:, 0:3].copy()
        self._ld_tab = tab[:, 3:6].copy()

    # ---- pieces -----------------------------------------------------------------------------
    def reference_orbit(self, t: float):
        """Circular reference orbit R_ref(t), V_ref(t) (OXY the equator, inclination i)."""
        c, s = math.cos(self.n * t), math.sin(self.n * t)
        u = np.array([c, s * self.cosi, s * self.sini])
        du = np.array([-s, c * self.cosi, c * self.sini])
        return self.R0 * u, self.R0 * self.n * du

    def program(self, t: float):
        """Nominal l(t), l'(t) of the three reels (m, m/s): l is the C1 cubic Hermite interpolant of
        the tabulated (l, l'), l' the piecewise-linear one; end values are held outside the table."""
        tt = self._t_tab
        if t <= tt[0]:
            return self._l_tab[0], self._ld_tab[0]
        if t >= tt[-1]:
            return self._l_tab[-1], self._ld_tab[-1]
        i = min(int(np.searchsorted(tt, t, side="right")) - 1, len(tt) - 2)
        h = tt[i + 1] - tt[i]
        u = (t - tt[i]) / h
        h00, h10 = (1 + 2 * u) * (1 - u) ** 2, u * (1 - u) ** 2
        h01, h11 = u * u * (3 - 2 * u), u * u * (u - 1)
        l0, l1, d0, d1 = self._l_tab[i], self._l_tab[i + 1], self._ld_tab[i], self._ld_tab[i + 1]
        return h00 * l0 + h10 * h * d0 + h01 * l1 + h11 * h * d1, (1 - u) * d0 + u * d1

    def control_force(self, t: float, L: np.ndarray, Ld: np.ndarray) -> np.ndarray:
        """Reel force U_k of (4.5), saturated to U_min <= U_k <= U_max (docs/MODEL.md D12)."""
        l, ld = self.program(t)
        U = self.pg * (L - l) + self.wg * (Ld - ld)
        return np.clip(U, self.U_min, self.U_max)

    @staticmethod
    def split(y: np.ndarray):
        """Views: positions (3, 3), velocities (3, 3), DCMs (3, 3, 3), body rates (3, 3), reels (3, 2)."""
        S = y[:54].reshape(3, 18)
        return S[:, 0:3], S[:, 3:6], S[:, 6:15].reshape(3, 3, 3), S[:, 15:18], y[54:60].reshape(3, 2)

    def tethers(self, pos: np.ndarray, E: np.ndarray):
        """Attachment points a_k (front), b_k (back) in inertial axes and tether vectors d_k (4.3).
        ``pos`` may be relative (Encke) or absolute (direct) positions."""
        a = np.einsum("kij,kj->ki", E, self.r_front)
        b = np.einsum("kij,kj->ki", E, self.r_back)
        d = (pos + b)[NEXT] - (pos + a)  # d_k = (pos_{k+1} + b_{k+1}) - (pos_k + a_k)
        return a, b, d

    def tensions(self, pos, E, L, modes):
        _, _, d = self.tethers(pos, E)
        taut = np.asarray(modes[g.MODE_TAUT : g.MODE_TAUT + 3]) == 1
        return np.where(taut, self.Cs * (norm_rows(d) - L) / L, 0.0)

    def _forces(self, t, pos, vel, E, w, reel, modes):
        """Non-gravitational force on each CM (inertial), derivatives of everything but the
        translational state: returns F (3, 3), dE (3, 3, 3), dw (3, 3), dreel (3, 2)."""
        a, b, d = self.tethers(pos, E)
        dist = norm_rows(d)
        L, Ld = reel[:, 0], reel[:, 1]
        taut = np.asarray(modes[g.MODE_TAUT : g.MODE_TAUT + 3]) == 1
        T = self.Cs * (dist - L) / L
        if self.cd != 0.0:
            # T = C_s eps + c_d eps', eps = (|d| - L)/L, attachment velocities v + (E w) x a (4.3)
            w_in = np.einsum("kij,kj->ki", E, w)
            va = vel + cross(w_in, a)
            vb = vel + cross(w_in, b)
            sdot = np.einsum("ki,ki->k", d, vb[NEXT] - va) / dist
            T = np.maximum(T + self.cd * (sdot * L - dist * Ld) / L**2, 0.0)
        T = np.where(taut, T, 0.0)
        f = (T / dist)[:, None] * d  # tether k pulls k towards k+1 ...
        f_prev = f[PREV]  # ... and k+1 back: k feels -f_{k-1}
        F = f - f_prev
        M = cross(a, f) - cross(b, f_prev)  # torques about each CM, inertial (4.7)
        if modes[g.MODE_THRUST] == 1:
            F = F + np.einsum("kij,kj->ki", E, self.F_body)
        Mb = np.einsum("kji,kj->ki", E, M)  # E^T M
        Jw = self.J * w
        dw = (Mb - cross(w, Jw)) / self.J  # Euler (4.6)
        dE = E @ skew(w)  # Poisson (4.8)
        free = np.asarray(modes[g.MODE_REEL_FREE : g.MODE_REEL_FREE + 3]) == 1
        U = self.control_force(t, L, Ld)
        dreel = np.where(free[:, None], np.stack([Ld, (T - U) / self.me], -1), 0.0)
        return F, dE, dw, dreel

    def _assemble(self, dpos, dvel, dE, dw, dreel):
        out = np.empty(g.N_STATE)
        S = out[:54].reshape(3, 18)
        S[:, 0:3] = dpos
        S[:, 3:6] = dvel
        S[:, 6:15] = dE.reshape(3, 9)
        S[:, 15:18] = dw
        out[54:60] = dreel.ravel()
        return out

    # ---- right-hand sides ----------------------------------------------------------------------
    def rhs(self, t: float, y: np.ndarray, modes) -> np.ndarray:
        """dy/dt in Encke form (the layout and semantics of geo_rhs)."""
        rho, v, E, w, reel = self.split(np.asarray(y, dtype=float))
        F, dE, dw, dreel = self._forces(t, rho, v, E, w, reel, modes)
        Rref, _ = self.reference_orbit(t)
        q = np.einsum("ki,ki->k", rho, rho + 2.0 * Rref) / self.R0**2
        gq = -np.expm1(-1.5 * np.log1p(q))  # 1 - (R0/|R_k|)^3
        k3 = self.mu / self.R0**3
        acc = k3 * (-rho + gq[:, None] * (Rref + rho)) + F / self.m[:, None]
        return self._assemble(v, acc, dE, dw, dreel)

    def rhs_direct(self, t: float, Y: np.ndarray, modes) -> np.ndarray:
        """dY/dt in absolute geocentric coordinates R_k, V_k (no reference orbit)."""
        R, V, E, w, reel = self.split(np.asarray(Y, dtype=float))
        F, dE, dw, dreel = self._forces(t, R, V, E, w, reel, modes)
        r = norm_rows(R)
        acc = -self.mu * R / (r**3)[:, None] + F / self.m[:, None]
        return self._assemble(V, acc, dE, dw, dreel)

    # ---- coordinate changes --------------------------------------------------------------------
    def to_direct(self, t: float, y: np.ndarray) -> np.ndarray:
        Rref, Vref = self.reference_orbit(t)
        Y = np.array(y, dtype=float)
        S = Y[:54].reshape(3, 18)
        S[:, 0:3] += Rref
        S[:, 3:6] += Vref
        return Y

    def from_direct(self, t: float, Y: np.ndarray) -> np.ndarray:
        Rref, Vref = self.reference_orbit(t)
        y = np.array(Y, dtype=float)
        S = y[:54].reshape(3, 18)
        S[:, 0:3] -= Rref
        S[:, 3:6] -= Vref
        return y
