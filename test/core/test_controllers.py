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

"""Every registered controller through the same checks."""

import math

from debc_ros.core.controllers import DEFAULT_PRESET, make_controller, REGISTRY
from debc_ros.core.params import ParameterError
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.simulator import simulate
import numpy as np
import pytest

NAMES = sorted(REGISTRY)
REF = SinusoidReference()


def on_reference(t):
    s = REF(t)
    return (s.q[0], s.q_dot[0], s.q[1], s.q_dot[1]), s


def test_registry_has_the_four_laws():
    assert set(REGISTRY) == {'debc', 'adaptive', 'smc', 'computed_torque'}
    assert set(DEFAULT_PRESET) == set(REGISTRY)


@pytest.mark.parametrize('name', NAMES)
def test_interface_contract(name):
    ctl = make_controller(name, 1e-3)
    x, ref = on_reference(0.2)
    ctl.reset(0.2, x, ref)
    u = ctl.update(0.2, x, ref)
    assert len(u) == 2 and all(math.isfinite(v) for v in u)
    assert len(ctl.diagnostics) == len(ctl.diagnostic_labels) > 0
    assert len(set(ctl.diagnostic_labels)) == len(ctl.diagnostic_labels)
    for loop in ctl.loop_model(x, ref):
        assert loop.D.shape == (1, 2)
        assert loop.A.shape[0] == loop.B.shape[0] == loop.C.shape[1]
        assert 0 < loop.gain_range[0] <= loop.gain_range[1]
    for spec in type(ctl).PARAMETERS:
        assert spec.description
    for preset in type(ctl).PRESETS:
        make_controller(name, 1e-3, preset=preset)


@pytest.mark.parametrize('name', NAMES)
def test_invalid_gains_are_refused_with_a_reason(name):
    ctl = make_controller(name, 1e-3)
    spec = next(s for s in type(ctl).PARAMETERS if isinstance(s.default, float))
    before = dict(ctl.gains)
    with pytest.raises(ParameterError, match=spec.name):
        ctl.set_gains(**{spec.name: -1.0e12})
    with pytest.raises(ParameterError, match='unknown parameter'):
        ctl.set_gains(no_such_gain=1.0)
    with pytest.raises(ParameterError, match='finite'):
        ctl.set_gains(**{spec.name: math.nan})
    assert ctl.gains == before
    with pytest.raises(ValueError, match='unknown controller'):
        make_controller('pid', 1e-3)


@pytest.mark.parametrize('name', [n for n in NAMES if n != 'computed_torque'])
def test_nominal_case_tracks(name):
    r = simulate(name, 'nominal', duration=3.0)
    assert r.failure is None
    assert max(r.metrics.rms_error_steady) < 0.05
    assert np.all(np.isfinite(r.diagnostics))


def test_computed_torque_with_the_wrong_model_does_not_track():
    # The paper's starting point: without the true parameters eq. (12) leaves a large error.
    r = simulate('computed_torque', 'nominal', duration=3.0)
    assert r.failure is not None or max(r.metrics.rms_error_steady) > 0.1


def test_debc_switch_is_bumpless():
    ctl = make_controller('debc', 1e-3)
    x, ref = on_reference(0.3)
    x = (x[0] + 0.01, x[1] - 0.05, x[2], x[3])
    u_prev = (37.5, -12.25)
    ctl.reset(0.3, x, ref, u_prev=u_prev)
    assert ctl.update(0.3, x, ref) == pytest.approx(u_prev, abs=1e-9)


def test_debc_uses_only_tracking_error():
    # Same state and reference give the same input whatever the plant: no true acceleration.
    a, b = make_controller('debc', 1e-3), make_controller('debc', 1e-3)
    x, ref = on_reference(0.1)
    for k in range(50):
        assert a.update(k * 1e-3, x, ref) == b.update(k * 1e-3, x, ref)


def test_adaptive_estimates_stay_in_bounds():
    r = simulate('adaptive', 'disturbed', duration=3.0)
    labels = r.diagnostic_labels
    lo = r.diagnostics[:, labels.index('alpha_m_hat')].min()
    assert lo >= 0.3 - 1e-12


def test_adaptive_regressor_keeps_the_length_factor():
    # With 1/(M ell^2) in the regressor the estimate moves toward the truth in the nominal case.
    r = simulate('adaptive', 'nominal', duration=5.0)
    labels = r.diagnostic_labels
    final = r.diagnostics[-1]
    assert final[labels.index('alpha_m_hat')] < 1.0
