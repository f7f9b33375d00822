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

"""The array layouts and run settings of debc_ros.contract, without ROS."""

from debc_ros.contract import (labelled_values, LayoutError, LOCKSTEP_COMMAND_TIMEOUT,
                               lockstep_plant_settings, parse_labels, parse_window, RECORDER_LAG,
                               window_dims)
import numpy as np
import pytest


def test_lockstep_settings():
    assert lockstep_plant_settings() == {'mode': 'lockstep',
                                         'command_timeout': LOCKSTEP_COMMAND_TIMEOUT}
    assert lockstep_plant_settings(subscribers=2, recorded=True) == {
        'mode': 'lockstep', 'command_timeout': LOCKSTEP_COMMAND_TIMEOUT,
        'wait_for_subscribers': 2, 'recorder_lag': RECORDER_LAG}


def test_labels():
    assert parse_labels('') == ()
    assert parse_labels('t, a,b') == ('t', 'a', 'b')
    for label in ('a,,b', 'a,b,a', ' '):
        with pytest.raises(LayoutError, match=rf'^label {label!r} does not list distinct '):
            parse_labels(label)


def test_labelled_values():
    assert labelled_values([('state,time', 2, 2)], 1, [9.5, 1.0, 2.5]) == {'state': 1.0,
                                                                           'time': 2.5}
    for dims, offset in (([('a', 1, 1), ('b', 1, 1)], 1), ([('a', 1, 1)], 0),
                         ([('a', 1, 1)], 2), ([], 1)):
        with pytest.raises(LayoutError, match=r'^not a stamped one-dimension array: dims '
                                              rf'\[.*\], data_offset {offset}$'):
            labelled_values(dims, offset, [0.0, 1.0])
    with pytest.raises(LayoutError, match=r'^stamped array has 2 values for 1 label\(s\)$'):
        labelled_values([('a', 1, 1)], 1, [0.0, 1.0, 2.0])
    with pytest.raises(LayoutError, match=r'^stamped array has 0 values for 1 label\(s\)$'):
        labelled_values([('a', 1, 1)], 1, [0.0])
    with pytest.raises(LayoutError, match=r'^label'):
        labelled_values([('a,a', 2, 2)], 1, [0.0, 1.0, 2.0])


def test_window_round_trip():
    dims = window_dims(('t', 'x'), 3)
    assert dims == (('sample', 3, 6), ('t,x', 2, 2))
    names, rows = parse_window(dims, 0, [0, 1, 2, 3, 4, 5])
    assert names == ('t', 'x') and rows.dtype == np.float64
    np.testing.assert_array_equal(rows, [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])


@pytest.mark.parametrize('dims, offset, message', [
    ((('sample', 1, 2), ('t,x', 2, 2)), 1, r'^not a window: dims \[.*\], data_offset 1 '
                                           r'\(expected \[\("sample", n, n\*m\)'),
    ((('rows', 1, 2), ('t,x', 2, 2)), 0, r'^not a window: '),
    ((('sample', 1, 2),), 0, r'^not a window: '),
    ((('sample', 1, 2), ('t,x', 3, 2)), 0, r'^window layout is inconsistent: \[.*\] for '
                                           r"columns \('t', 'x'\)$"),
    ((('sample', 1, 2), ('t,x', 2, 3)), 0, r'^window layout is inconsistent'),
    ((('sample', 1, 3), ('t,x', 2, 2)), 0, r'^window layout is inconsistent'),
    ((('sample', 1, 2), ('x,t', 2, 2)), 0, r'^window layout is inconsistent'),
])
def test_what_is_not_a_window(dims, offset, message):
    with pytest.raises(LayoutError, match=message):
        parse_window(dims, offset, [0.0, 1.0])


def test_a_window_must_carry_n_times_m_values():
    with pytest.raises(LayoutError, match=r'^window carries 3 values for 1 x 2$'):
        parse_window((('sample', 1, 2), ('t,x', 2, 2)), 0, [0.0, 1.0, 2.0])
