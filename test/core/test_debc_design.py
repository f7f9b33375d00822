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
from debc_ros.core.controllers.debc import B, correction_gain, equation_27_real_roots, \
    lyapunov_p, PAPER_K_O, PAPER_P, tracking_matrix
import numpy as np
import pytest


def test_printed_p_is_the_lyapunov_solution():
    p = lyapunov_p(16.0, 64.0, 60.0 * np.eye(2))
    np.testing.assert_allclose([p[0, 0], p[0, 1], p[1, 1]], PAPER_P, atol=1e-4)


def test_printed_k_o_does_not_solve_equation_27():
    p = lyapunov_p(16.0, 64.0, 60.0 * np.eye(2))
    a_d = tracking_matrix(16.0, 64.0)
    k_o = np.array([PAPER_K_O])
    residual = k_o @ a_d + k_o @ B @ k_o + B.T @ p
    np.testing.assert_allclose(residual, [[-15.08, 0.0]], atol=0.02)
    roots = equation_27_real_roots(16.0, 64.0, p, 1.0)
    assert len(roots) == 1
    np.testing.assert_allclose(roots[0], [[-1.7903, 0.0071249]], atol=1e-4)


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
