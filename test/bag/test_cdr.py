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

"""The vectorised CDR decoder on hand-made messages: layouts, byte orders, corrupt input."""

from bag_messages import ARRAY, array, CLOCK, JOINT_STATE, joint_state, STORE, T
from debc_ros.bag import BagError
from debc_ros.bag._cdr import decode_messages
import numpy as np
import pytest


def decode(msgtype, messages):
    """Decode the messages of one topic; return the groups sorted by their first row."""
    buffer = b''.join(messages)
    ends = np.cumsum([len(m) for m in messages])
    groups = decode_messages(msgtype, buffer, ends - [len(m) for m in messages], ends, '/t')
    return sorted(groups, key=lambda g: g.rows[0])


def test_joint_states_in_both_byte_orders():
    for little_endian in (True, False):
        # A frame id of odd length puts the name sequence off 4-byte alignment.
        buf = joint_state(sec=-3, nanosec=4_000_000_000, frame='odX', position=(0.5, -1.0),
                          velocity=(2.0, 3.0), effort=(4.5,), little_endian=little_endian)
        ((group),) = decode(JOINT_STATE, [buf])
        assert group.layout.big_endian is not little_endian
        assert group.layout.info == {'frame_id': 'odX', 'names': ('phi', 'ell')}
        v = group.values
        assert v['sec'].tolist() == [[-3]] and v['nanosec'].tolist() == [[4_000_000_000]]
        assert v['position'].tolist() == [[0.5, -1.0]] and v['velocity'].tolist() == [[2.0, 3.0]]
        assert v['effort'].tolist() == [[4.5]]
        assert group.rows.tolist() == [0]


def test_arrays_and_clocks_decode():
    for little_endian in (True, False):
        buf = array([7.0, 1.0, 2.0], dims=(('a', 2, 2), ('b', 1, 1)), offset=3,
                    little_endian=little_endian)
        ((group),) = decode(ARRAY, [buf])
        assert group.layout.info == {'dims': (('a', 2, 2), ('b', 1, 1)), 'data_offset': 3}
        assert group.values['data'].tolist() == [[7.0, 1.0, 2.0]]
        clock = bytes(STORE.serialize_cdr(T[CLOCK](clock=T['builtin_interfaces/msg/Time'](
            sec=5, nanosec=6)), CLOCK, little_endian=little_endian))
        ((group),) = decode(CLOCK, [clock])
        assert group.values['sec'].tolist() == [[5]] and group.values['nanosec'].tolist() == [[6]]


def test_byte_order_is_part_of_the_layout():
    # A clock has no counts or strings: only the encapsulation byte tells the orders apart.
    clocks = [bytes(STORE.serialize_cdr(T[CLOCK](clock=T['builtin_interfaces/msg/Time'](
        sec=5 + k, nanosec=6)), CLOCK, little_endian=k == 0)) for k in range(2)]
    groups = decode(CLOCK, clocks)
    assert [g.layout.big_endian for g in groups] == [False, True]
    assert [g.values['sec'].tolist() for g in groups] == [[[5]], [[6]]]


def test_messages_sharing_a_layout_decode_as_one_group():
    messages = [joint_state(sec=k, nanosec=k * 7, frame='map', position=(k, -k))
                for k in range(50)]
    ((group),) = decode(JOINT_STATE, messages)
    assert group.rows.tolist() == list(range(50))
    assert group.values['sec'][:, 0].tolist() == list(range(50))
    np.testing.assert_array_equal(group.values['position'],
                                  np.column_stack([np.arange(50), -np.arange(50)]))


def test_equally_long_messages_of_other_layouts_get_their_own():
    # Same length, different counts, strings or byte order: each keeps its own layout.
    messages = [joint_state(position=(1.0, 2.0), effort=()),
                joint_state(position=(), effort=(1.0, 2.0)),
                joint_state(names=('ab', 'cd')),
                joint_state(names=('cd', 'ab')),
                joint_state(frame='x', names=('phi', 'ell'), little_endian=False),
                joint_state(position=(3.0, 4.0), effort=())]
    assert len({len(m) for m in messages[:4]}) == 1
    groups = decode(JOINT_STATE, messages)
    assert [g.rows.tolist() for g in groups] == [[0, 5], [1], [2], [3], [4]]
    assert groups[0].values['position'].tolist() == [[1.0, 2.0], [3.0, 4.0]]
    assert groups[1].values['position'].shape == (1, 0)
    assert groups[1].values['effort'].tolist() == [[1.0, 2.0]]
    assert groups[2].layout.info['names'] == ('ab', 'cd')
    assert groups[3].layout.info['names'] == ('cd', 'ab')
    assert groups[4].layout.big_endian and groups[4].values['position'].tolist() == [[0.5, -1.0]]


def test_strings_that_are_not_utf8_decode_with_replacement_characters():
    buf = bytearray(joint_state(frame='ab', names=('phi', 'ell')))
    buf[16] = 0xff      # the frame id starts at byte 16, after its length
    ((group),) = decode(JOINT_STATE, [bytes(buf)])
    assert group.layout.info['frame_id'] == '\ufffdb'
    assert group.layout.info['names'] == ('phi', 'ell')


def test_more_layouts_than_tried_at_once_still_decode_one_by_one():
    # 40 equally long messages with 40 different frame ids: more than _MAX_LAYOUTS layouts.
    messages = [joint_state(sec=k, frame=f'{k:02d}') for k in range(40)]
    groups = decode(JOINT_STATE, messages)
    assert [g.rows.tolist() for g in groups] == [[k] for k in range(40)]
    assert [g.layout.info['frame_id'] for g in groups] == [f'{k:02d}' for k in range(40)]
    assert [g.values['sec'][0, 0] for g in groups] == list(range(40))
    # A corrupt message among those decoded one by one names its topic too.
    bad = messages[:33] + [b'\x01' + messages[33][1:]]
    with pytest.raises(BagError, match='^corrupt message on /t: unsupported CDR encapsulation '
                                       '0x0101$'):
        decode(JOINT_STATE, bad)


@pytest.mark.parametrize('buf, message', [
    (b'\x00\x01\x00', 'shorter than the CDR encapsulation header'),
    (b'\x00\x01\x00\x00', 'message ends at byte 4, needs 8'),
    (b'\x02\x01\x00\x00' + bytes(8), 'unsupported CDR encapsulation 0x0201'),
    (b'\x00\x02\x00\x00' + bytes(8), 'unsupported CDR encapsulation 0x0002'),
    (b'\x01\x00\x00\x00' + bytes(8), 'unsupported CDR encapsulation 0x0100'),
])
def test_corrupt_clocks_are_one_bag_error(buf, message):
    with pytest.raises(BagError, match=f'^corrupt message on /t: {message}$'):
        decode(CLOCK, [buf])


def test_corrupt_counts_and_truncated_messages_are_one_bag_error():
    for little_endian in (True, False):
        buf = bytearray(array([1.0, 2.0], dims=(), little_endian=little_endian))
        # dims [] (4 bytes), data_offset (4), data count at byte 12: claim 2**32 - 1 doubles
        # (counts are unsigned). They would start at byte 20, 8-aligned counting from the end
        # of the 4-byte header.
        buf[12:16] = b'\xff\xff\xff\xff'
        with pytest.raises(BagError, match=r'^corrupt message on /t: message ends at byte 36, '
                                           rf'needs {20 + 8 * (2**32 - 1)}$'):
            decode(ARRAY, [bytes(buf)])
    # The frame id 'abcdefgh' (9 bytes with its NUL) starts at byte 16.
    with pytest.raises(BagError, match=r'^corrupt message on /t: message ends at byte 20, '
                                       r'needs 25$'):
        decode(JOINT_STATE, [joint_state(frame='abcdefgh')[:20]])
    # A second message of the same length with a bad header is not taken for the first's layout.
    good = joint_state()
    with pytest.raises(BagError, match='unsupported CDR encapsulation 0x0101'):
        decode(JOINT_STATE, [good, b'\x01' + good[1:]])
