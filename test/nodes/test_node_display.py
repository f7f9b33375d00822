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

"""
The arm a viewer sees: robot_description, ~/markers and ~/tracking of a namespaced lockstep run.

The geometry is checked against the states and the reference with the test's own arithmetic
(tip = (0, ell sin phi, -ell cos phi), docs/interfaces.md), live and in the recorded bag.
"""

import math
from pathlib import Path
import signal
import xml.etree.ElementTree as ElementTree

from debc_ros import contract
from debc_ros.core.reference import SinusoidReference
import node_harness as harness
import numpy as np
import pytest

nodes, probe = harness.nodes, harness.probe

pytestmark = pytest.mark.ros

DURATION = 1.0
NS = '/a'
PLANT = {'ell_limits': [0.55, 1.45], 'effort_limits': [400.0, 500.0], 'arm.mass': 2.5}
# 30 Hz of plant time at 1 kHz: every 33rd sample.
DISPLAY_EVERY_NS = 33 * harness.PERIOD_NS


def rotate(q, v):
    """Rotate vector v by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=float)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def tip(phi, ell):
    return np.array([0.0, ell * math.sin(phi), -ell * math.cos(phi)])


def check_arm(markers, phi, ell, phi_d, ell_d, where):
    by_id = {(m.ns, m.id): m for m in markers}
    assert sorted(by_id) == [('arm', 0), ('arm', 1), ('arm', 2), ('arm', 3), ('reference', 0),
                             ('reference', 1)], where
    assert {m.header.frame_id for m in markers} == {'base_link'}, where

    def position(m):
        return np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])

    def axis(m):
        o = m.pose.orientation
        return rotate((o.x, o.y, o.z, o.w), (0.0, 0.0, 1.0))

    for ns, (p, length) in (('arm', (phi, ell)), ('reference', (phi_d, ell_d))):
        first = 0 if ns == 'reference' else 1    # the arm's 0 is the fixed sleeve
        rod, ball = by_id[(ns, first)], by_id[(ns, first + 1)]
        np.testing.assert_allclose(position(ball), tip(p, length), atol=1e-12, err_msg=where)
        np.testing.assert_allclose(position(rod), tip(p, length) / 2.0, atol=1e-12,
                                   err_msg=where)
        np.testing.assert_allclose(axis(rod), tip(p, 1.0), atol=1e-12, err_msg=where)
        assert rod.scale.z == pytest.approx(length, abs=1e-12), where
    np.testing.assert_allclose(position(by_id[('arm', 3)]), 0.0, atol=0.0, err_msg=where)


def test_description_markers_and_tracking_follow_the_arm(nodes, probe, tmp_path: Path):
    from debc_ros.nodes.conversions import LATCHED
    from std_msgs.msg import Float64MultiArray, String
    from visualization_msgs.msg import MarkerArray
    markers = probe.subscribe(contract.in_namespace(contract.MARKERS, NS), MarkerArray)
    tracking = probe.subscribe(contract.in_namespace(contract.TRACKING, NS), Float64MultiArray)
    bag = tmp_path / 'bag'
    recorder = nodes('recorder', '-o', str(bag), '--namespace', NS)
    run = harness.LockstepRun(nodes, probe, 'debc', plant_params=PLANT, namespace=NS,
                              matched=(markers, tracking))
    # Transient local: a subscriber that joins after the plant still gets the description.
    description = probe.subscribe(contract.in_namespace(contract.ROBOT_DESCRIPTION, NS), String,
                                  LATCHED)
    run.wait_for_time(DURATION)
    harness.wait_until(lambda: len(description) == 1, harness.DISCOVERY_TIMEOUT,
                       'the latched robot_description')
    run.stop(signal.SIGINT)
    assert recorder.stop() == 0, 'recorder exit status'

    urdf = ElementTree.fromstring(description.last().data)
    joints = {j.get('name'): j for j in urdf.iter('joint')}
    assert (joints['phi'].get('type'), joints['phi'].find('axis').get('xyz')) == \
        ('continuous', '1 0 0')
    assert (joints['ell'].get('type'), joints['ell'].find('axis').get('xyz')) == \
        ('prismatic', '0 0 -1')
    limit = joints['ell'].find('limit')
    assert [float(limit.get(k)) for k in ('lower', 'upper', 'effort')] == [0.55, 1.45, 500.0]
    assert float(joints['phi'].find('limit').get('effort')) == 400.0
    payload = next(link for link in urdf.iter('link') if link.get('name') == 'payload')
    assert float(payload.find('inertial/mass').get('value')) == 2.5

    states = {stamp: m for stamp, m, _ in run.samples(DURATION)}
    commands = run.command_values(len(states))
    reference = SinusoidReference()
    shown = [harness.stamp_ns(m.markers[0]) for m in markers.messages()]
    last = max(states)
    assert shown[:len(range(0, last + 1, DISPLAY_EVERY_NS))] == \
        list(range(0, last + 1, DISPLAY_EVERY_NS)), 'markers at 30 Hz of plant time from t = 0'
    for stamp, msg in zip(shown, markers.messages()):
        if stamp > last:
            break
        state = states[stamp]
        (phi_d, ell_d) = reference(stamp / 1e9).q
        check_arm(msg.markers, state.position[0], state.position[1], phi_d, ell_d,
                  f'markers at t = {stamp / 1e9} s')
    rows = [m.data for m in tracking.messages()]
    assert [round(r[0] * 1e9) for r in rows][:len(shown)] == shown
    for row in rows:
        stamp = round(row[0] * 1e9)
        if stamp > last:
            break
        state, u = states[stamp], commands[stamp // harness.PERIOD_NS]
        (phi_d, ell_d) = reference(stamp / 1e9).q
        # e to the rounding of the reference's time (the generator's k / rate, not stamp / 1e9).
        assert list(row[1:3]) == pytest.approx([state.position[0] - phi_d,
                                                state.position[1] - ell_d], abs=1e-12)
        assert tuple(row[3:]) == u

    # The recorder of /a holds the description and the markers, decoded by rosbags.
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        topics = {c.topic: c for c in reader.connections}
        (_, _, raw), = reader.messages([topics['/a/robot_description']])
        assert reader.deserialize(raw, 'std_msgs/msg/String').data == description.last().data
        recorded = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                    reader.messages([topics['/a/controller/markers']])]
        decoded = (reader.deserialize(raw, c.msgtype) for c, _, raw in
                   reader.messages([topics['/a/joint_states']]))
        recorded_states = {harness.stamp_ns(m): m for m in decoded}
    # It may have joined after t = 0; from its first marker on it lost none.
    kept = [harness.stamp_ns(m.markers[0]) for m in recorded]
    assert kept and kept == shown[len(shown) - len(kept):], 'markers recorded'
    for msg in recorded:
        stamp = harness.stamp_ns(msg.markers[0])
        state = recorded_states[stamp]
        (phi_d, ell_d) = reference(stamp / 1e9).q
        check_arm(msg.markers, state.position[0], state.position[1], phi_d, ell_d,
                  f'recorded markers at t = {stamp / 1e9} s')
