# Copyright 2026 The debc_ros Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The design facts docs/derivation.md states, checked."""

from debc_ros.core.controllers import make_controller
from debc_ros.core.controllers.debc import B, correction_gain, correction_row, \
    equation_27_real_roots, lyapunov_p, lyapunov_row, PAPER_K_O, PAPER_P, tracking_matrix
import numpy as np
import pytest
import scipy.linalg


def test_printed_p_is_the_lyapunov_solution():
    p = lyapunov_p(16.0, 64.0, 60.0 * np.eye(2))
    np.testing.assert_allclose([p[0, 0], p[0, 1], p[1, 1]], PAPER_P, atol=1e-4)


def _closed_loop_poles(k_o, p, gamma):
    """Poles of (21), (25), (26) for constant w: the third-order loop of [E; w_hat_o]."""
    a_d = tracking_matrix(16.0, 64.0)
    closed = np.block([[a_d - B @ k_o, -B], [gamma * (B.T @ p), np.zeros((1, 1))]])
    return np.sort_complex(np.linalg.eigvals(closed))


def _residual_27(k_o, k_rate, k_pos, p, gamma):
    """Left-hand side of the paper's (27), K_o A_d + K_o B K_o + gamma B^T P."""
    return k_o @ tracking_matrix(k_rate, k_pos) + k_o @ B @ k_o + gamma * B.T @ p


PAPER_P_MATRIX = np.array([[PAPER_P[0], PAPER_P[1]], [PAPER_P[1], PAPER_P[2]]])


def test_printed_k_o_does_not_solve_equation_27():
    # docs/derivation.md 2.1: the residual of the printed K_o is [-15.08, -0.0006].
    p = lyapunov_p(16.0, 64.0, 60.0 * np.eye(2))
    residual = _residual_27(np.array([PAPER_K_O]), 16.0, 64.0, p, 1.0)
    assert round(residual[0, 0], 2) == -15.08 and round(residual[0, 1], 4) == -0.0006


def test_equation_27_has_one_real_root_that_solves_it():
    # The cubic's single real root, checked by its residual, then against the printed digits.
    p = lyapunov_p(16.0, 64.0, 60.0 * np.eye(2))
    roots = equation_27_real_roots(16.0, 64.0, p, 1.0)
    assert len(roots) == 1
    np.testing.assert_allclose(_residual_27(roots[0], 16.0, 64.0, p, 1.0), 0.0, atol=1e-12)
    assert np.round(roots[0], 4).tolist() == [[-1.7903, 0.0071]]
    assert round(roots[0][0, 1], 7) == 0.0071249


@pytest.mark.parametrize('gamma', [1.0, 10.0, 1.0e2, 1.0e4])
def test_every_real_root_of_equation_27_solves_it(gamma):
    p = lyapunov_p(16.0, 64.0, 60.0 * np.eye(2))
    roots = equation_27_real_roots(16.0, 64.0, p, gamma)
    assert roots
    for k_o in roots:
        scale = gamma * np.max(np.abs(B.T @ p))
        np.testing.assert_allclose(_residual_27(k_o, 16.0, 64.0, p, gamma), 0.0,
                                   atol=1e-9 * scale)
    # Every real root of the cubic gives one: none is lost to the real-root filter.
    p21, p22 = p[1, 0], p[1, 1]
    cubic = np.roots([1.0, -16.0, 64.0 + gamma * p22, -gamma * p21])
    assert len(roots) == int(np.sum(np.abs(cubic.imag) < 1e-9 * np.maximum(1.0, abs(cubic))))


def test_without_the_b_p_term_equation_27_has_the_double_root_near_the_printed_k_o():
    # docs/derivation.md 2.1: dropping B^T P leaves b^3 - k1 b^2 + k2 b = 0, whose double root
    # b = 8 gives K_o = [k1 b - b^2, b] = [64, 8].
    roots = np.roots([1.0, -16.0, 64.0, 0.0])
    double = sorted(roots, key=abs)[1:]
    np.testing.assert_allclose(double, [8.0, 8.0], atol=1e-6)
    b = 8.0
    k_o = np.array([[16.0 * b - b * b, b]])
    assert k_o.tolist() == [[64.0, 8.0]]
    np.testing.assert_allclose(_residual_27(k_o, 16.0, 64.0, np.zeros((2, 2)), 1.0), 0.0)


def test_documented_poles_of_the_paper_estimator():
    # docs/derivation.md 2.1: poles with the real root of (27), with the printed numbers, and
    # the unstable loop at gamma = 1e4; 2.2: the design equation's gain next to (27)'s.
    p = lyapunov_p(16.0, 64.0, 60.0 * np.eye(2))
    root = equation_27_real_roots(16.0, 64.0, p, 1.0)[0]
    assert np.round(_closed_loop_poles(root, p, 1.0).real, 2).tolist() == [-8.04, -7.96, -0.01]
    assert round(_closed_loop_poles(root, p, 1.0)[2].real, 4) == -0.0073
    printed = _closed_loop_poles(np.array([PAPER_K_O]), PAPER_P_MATRIX, 1.0)
    assert np.round(printed.real, 1).tolist() == [-16.2, -7.9, -0.0]
    assert round(printed[2].real, 4) == -0.0037
    fast = _closed_loop_poles(equation_27_real_roots(16.0, 64.0, p, 1.0e4)[0], p, 1.0e4)
    assert np.round(fast.real, 1).tolist() == [-22.5, 3.1, 3.1]
    assert sorted(np.round(np.abs(fast.imag), 1).tolist()) == [0.0, 14.1, 14.1]
    designed = correction_gain(16.0, 64.0, p, 1.0)
    assert np.round(designed, 3).tolist() == [[-1.787, 0.007]]
    assert round(designed[0, 1], 5) == 0.00732
    assert np.round(root, 3).tolist() == [[-1.790, 0.007]] and round(root[0, 1], 5) == 0.00712


DESIGNS = [(16, 64, 60, 60, 1.0), (32, 256, 256, 3, 2e5), (10, 40, 5, 1, 300.0)]


@pytest.mark.parametrize('k1,k2,q11,q22,gamma', DESIGNS)
def test_design_equation_decouples_the_estimator(k1, k2, q11, q22, gamma):
    p = lyapunov_p(k1, k2, np.diag([q11, q22]))
    k_o = correction_gain(k1, k2, p, gamma)
    a_d = tracking_matrix(k1, k2)
    np.testing.assert_allclose(k_o @ a_d + gamma * B.T @ p, 0.0, atol=1e-6 * gamma)
    lam = float((k_o @ B)[0, 0])
    assert lam == pytest.approx(gamma * q11 / (2 * k2 ** 2))
    # Closed loop for constant w: [E; w_hat_o] is third order; poles = eig(A_d) and -lambda.
    gp = gamma * (B.T @ p)
    closed = np.block([[a_d - B @ k_o, -B], [gp, np.zeros((1, 1))]])
    got = np.sort_complex(np.linalg.eigvals(closed))
    want = np.sort_complex(np.concatenate([np.linalg.eigvals(a_d), [-lam]]))
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)


def test_tuned_preset_bandwidth_and_sparse_correction():
    design = make_controller('debc', 1e-3, preset='tuned').design
    for joint in design:
        assert joint['bandwidth'] == pytest.approx(400.0)
        assert abs(joint['K_o'][0]) < 1e-6
    paper = make_controller('debc', 1e-3, preset='paper').design
    assert paper[0]['K_o'] == PAPER_K_O


@pytest.mark.parametrize('k1,k2,q11,q22,gamma', DESIGNS)
def test_closed_form_design_is_the_lyapunov_solution(k1, k2, q11, q22, gamma):
    p = lyapunov_p(k1, k2, np.diag([q11, q22]))
    p11, p21, p22 = lyapunov_row(k1, k2, q11, q22)
    np.testing.assert_allclose([[p11, p21], [p21, p22]], p, rtol=1e-12)
    np.testing.assert_allclose([correction_row(k1, k2, p21, p22, gamma)],
                               correction_gain(k1, k2, p, gamma), rtol=1e-9, atol=1e-9 * gamma)


@pytest.mark.parametrize('gain', [0.5, 20.0, 300.0])
def test_adaptive_observer_p_is_the_lyapunov_solution(gain):
    a_k = np.array([[-gain, 1.0], [0.0, -gain]])
    p = scipy.linalg.solve_continuous_lyapunov(a_k.T, -np.eye(2))
    law = make_controller('adaptive', 1e-3, observer_gain=gain)
    np.testing.assert_allclose([law._p21, law._p22], [p[1, 0], p[1, 1]], rtol=1e-12)
