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

"""The parameter schema every controller and node reads: coercion, ranges and the reasons."""

import math
import re

from debc_ros.core.params import ParameterError, ParamSpec, validate_all
import numpy as np
import pytest

GAIN = ParamSpec('k1', 16.0, 'rate gain', 0.0, 100.0)
COUNT = ParamSpec('substeps', 1, 'RK4 steps per sample', 1, 10)
MODE = ParamSpec('mode', 'lockstep', 'timing', choices=('lockstep', 'realtime'))
FLAG = ParamSpec('verbose', False, 'log more')
GAINS = ParamSpec('k_o', [], 'explicit K_o', -5.0, 5.0)


def refused(spec, value):
    with pytest.raises(ParameterError) as error:
        spec.validate(value)
    return str(error.value)


def test_values_of_the_right_type_pass_and_ints_become_floats():
    assert GAIN.validate(16.5) == 16.5
    value = GAIN.validate(3)
    assert value == 3.0 and type(value) is float
    assert COUNT.validate(4) == 4 and type(COUNT.validate(4)) is int
    assert MODE.validate('realtime') == 'realtime'
    assert FLAG.validate(True) is True
    assert GAINS.validate((1, -2.5)) == [1.0, -2.5]
    assert ParamSpec('name', 'x', 'free text').validate('anything') == 'anything'


def test_range_ends_are_inclusive():
    assert GAIN.validate(0.0) == 0.0 and GAIN.validate(100.0) == 100.0
    assert COUNT.validate(1) == 1 and COUNT.validate(10) == 10
    assert ParamSpec('free', 1.0, 'no range').validate(-1e300) == -1e300


def test_refusals_say_which_and_why():
    assert refused(GAIN, -0.5) == 'k1=-0.5 is below its minimum 0.0'
    assert refused(GAIN, 100.5) == 'k1=100.5 is above its maximum 100.0'
    assert refused(GAIN, math.inf) == 'k1 must be finite, got inf'
    assert refused(GAIN, True) == 'k1 must be float, got bool True'
    assert refused(GAIN, '16') == "k1 must be float, got str '16'"
    assert refused(COUNT, 2.0) == 'substeps must be int, got float 2.0'
    assert refused(COUNT, 0) == 'substeps=0 is below its minimum 1'
    assert refused(FLAG, 1) == 'verbose must be bool, got int 1'
    assert refused(MODE, 'fast') == "mode must be one of lockstep, realtime; got 'fast'"
    assert refused(GAINS, 1.0) == 'k_o must be a list of numbers, got 1.0'
    assert refused(GAINS, [1.0, 6.0]) == 'k_o=6.0 is above its maximum 5.0'
    assert refused(GAINS, [math.nan]) == 'k_o must be finite, got nan'


def test_validate_all_overlays_defaults_and_refuses_unknown_names():
    specs = (GAIN, COUNT, MODE)
    assert validate_all(specs, {}) == {'k1': 16.0, 'substeps': 1, 'mode': 'lockstep'}
    assert validate_all(specs, {'k1': 2}) == {'k1': 2.0, 'substeps': 1, 'mode': 'lockstep'}
    with pytest.raises(ParameterError) as error:
        validate_all(specs, {'k9': 1.0, 'a': 2.0, 'k1': 1.0})
    assert str(error.value) == 'unknown parameter(s) a, k9; known: k1, mode, substeps'
    with pytest.raises(ParameterError, match='substeps=11 is above its maximum 10'):
        validate_all(specs, {'substeps': 11})


def test_a_per_run_array_is_refused_unless_a_row_of_real_numbers():
    spec = ParamSpec('k1', 1.0, 'a gain', 0.0, 10.0)
    for bad, shown in ((np.array([[1.0, 2.0]]), 'shape (1, 2) of float64'),
                       (np.array(['a', 'b']), 'shape (2,) of <U1'),
                       (np.array([1.0 + 2.0j]), 'shape (1,) of complex128')):
        with pytest.raises(ParameterError, match=r'^k1 per run must be a 1-D array of real '
                                                 r'numbers, got ' + re.escape(shown) + '$'):
            spec.validate(bad)
    got = spec.validate(np.array([1, 2]))
    assert got.dtype == np.float64 and got.tolist() == [1.0, 2.0]
    with pytest.raises(ParameterError, match=r'^k1 must be finite, got nan$'):
        spec.validate(np.array([1.0, np.nan]))
    with pytest.raises(ParameterError, match=r'^k1=11\.0 is above its maximum 10\.0$'):
        spec.validate(np.array([1.0, 11.0]))
