"""Consistency of the Dormand-Prince 5(4) tableau in mc/core/rk/tableau_dopri5.py.

Order conditions: the rooted-tree conditions sum_i b_i Phi_i(tree) = 1/gamma(tree)
(Hairer, Norsett, Wanner, Solving ODEs I, Sec. II.2, Table 2.2 / Theorem 2.13).
"""

import numpy as np
import pytest

from mc.core.rk import tableau_dopri5 as tb

C, A, B, B_HAT, E, P = tb.C, tb.A, tb.B, tb.B_HAT, tb.E, tb.P

# All 17 trees up to order 5: (order, Phi as a function of (A, c), 1/gamma).
TREES = [
    (1, lambda A, c: np.ones_like(c), 1.0),
    (2, lambda A, c: c, 1 / 2),
    (3, lambda A, c: c**2, 1 / 3),
    (3, lambda A, c: A @ c, 1 / 6),
    (4, lambda A, c: c**3, 1 / 4),
    (4, lambda A, c: c * (A @ c), 1 / 8),
    (4, lambda A, c: A @ c**2, 1 / 12),
    (4, lambda A, c: A @ (A @ c), 1 / 24),
    (5, lambda A, c: c**4, 1 / 5),
    (5, lambda A, c: c**2 * (A @ c), 1 / 10),
    (5, lambda A, c: c * (A @ c**2), 1 / 15),
    (5, lambda A, c: c * (A @ (A @ c)), 1 / 30),
    (5, lambda A, c: (A @ c) ** 2, 1 / 20),
    (5, lambda A, c: A @ c**3, 1 / 20),
    (5, lambda A, c: A @ (c * (A @ c)), 1 / 40),
    (5, lambda A, c: A @ (A @ c**2), 1 / 60),
    (5, lambda A, c: A @ (A @ (A @ c)), 1 / 120),
]


def test_shapes_and_lower_triangular():
    assert C.shape == (7,) and A.shape == (7, 7) and B.shape == (7,)
    assert B_HAT.shape == (7,) and E.shape == (7,) and P.shape == (7, 4)
    assert np.all(np.triu(A) == 0.0)


def test_row_sums_equal_nodes():
    np.testing.assert_allclose(A.sum(axis=1), C, rtol=0, atol=4e-15)


def test_weights_sum_to_one_and_error_weights():
    assert B.sum() == pytest.approx(1.0, abs=1e-15)
    assert B_HAT.sum() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(E, B - B_HAT, rtol=0, atol=1e-16)
    assert E.sum() == pytest.approx(0.0, abs=1e-16)


def test_fsal():
    np.testing.assert_array_equal(A[6, :], B)
    assert C[6] == 1.0 and B[6] == 0.0


@pytest.mark.parametrize("order,phi,inv_gamma", TREES)
def test_order_conditions_b(order, phi, inv_gamma):
    assert B @ phi(A, C) == pytest.approx(inv_gamma, abs=2e-15)


@pytest.mark.parametrize("order,phi,inv_gamma", [t for t in TREES if t[0] <= 4])
def test_order_conditions_b_hat(order, phi, inv_gamma):
    assert B_HAT @ phi(A, C) == pytest.approx(inv_gamma, abs=2e-15)


def test_b_hat_is_exactly_fourth_order():
    defects = [abs(B_HAT @ phi(A, C) - g) for o, phi, g in TREES if o == 5]
    assert max(defects) > 1e-5


def test_stage_order_conditions_simplifying():
    # c_i^2/2 = sum_j a_ij c_j for i >= 2 (simplifying assumption C(2), HNW II.5 (5.7))
    np.testing.assert_allclose((A @ C)[2:], C[2:] ** 2 / 2, atol=4e-15)


def _dense_weights(theta):
    return P @ theta ** np.arange(1, 5)


def test_dense_output_reproduces_b_at_one_and_zero_at_zero():
    np.testing.assert_allclose(_dense_weights(1.0), B, rtol=0, atol=4e-15)
    np.testing.assert_array_equal(_dense_weights(0.0), np.zeros(7))


@pytest.mark.parametrize("theta", [0.1, 0.3, 0.5, 0.77, 1.0])
def test_dense_output_order_four(theta):
    b = _dense_weights(theta)
    for order, phi, inv_gamma in TREES:
        if order <= 4:
            assert b @ phi(A, C) == pytest.approx(inv_gamma * theta**order, abs=1e-14)


def test_agrees_with_scipy_rk45():
    from scipy.integrate._ivp.rk import RK45

    np.testing.assert_allclose(P, RK45.P, rtol=1e-15, atol=0)
    np.testing.assert_allclose(C[:6], RK45.C, rtol=1e-15)
    np.testing.assert_allclose(A[:6, :5], RK45.A, rtol=1e-15)
    np.testing.assert_allclose(B[:6], RK45.B, rtol=1e-15)
    np.testing.assert_allclose(E, -RK45.E, rtol=1e-15, atol=1e-18)  # sign convention
    assert tb.ORDER == RK45.order and tb.ERROR_ORDER == RK45.error_estimator_order


def test_step_control_constants():
    from scipy.integrate._ivp import rk

    assert (tb.SAFETY, tb.MIN_FACTOR, tb.MAX_FACTOR) == (rk.SAFETY, rk.MIN_FACTOR, rk.MAX_FACTOR)
    assert tb.ERROR_EXPONENT == pytest.approx(-0.2)


def test_dense_output_is_c1_hermite_at_both_ends():
    """The continuous extension reproduces y, f at x = 0 and the 5th-order y_new = y + h sum b_i k_i
    and f_new = k_7 (FSAL) at x = 1.  Its deviation from the step's own solution therefore vanishes
    quadratically at both ends, which the integrator's error bound of a dense state at a switch uses
    (mc.core.rk.switching._dense_switch_weight)."""
    k = np.arange(1, P.shape[1] + 1)
    np.testing.assert_allclose(P.sum(axis=1), B, atol=1e-15)  # b_i(1) = b_i
    np.testing.assert_allclose(P[:, 0], np.eye(7)[0], atol=1e-15)  # b_i'(0): f at x = 0
    np.testing.assert_allclose((P * k).sum(axis=1), np.eye(7)[6], atol=1e-14)  # b_i'(1): k_7
