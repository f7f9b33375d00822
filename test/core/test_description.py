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

"""The URDF, the marker geometry and the Foxglove layout describe one arm, the model's."""

import json
import math
from pathlib import Path
import xml.etree.ElementTree as ElementTree

from debc_ros import contract
from debc_ros.core.description import along_arm, arm_urdf, segment, tip
from debc_ros.core.model import ArmParameters, PlantLimits
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
STATES = [(0.0, 1.0), (math.pi, 0.8), (math.pi / 2, 1.2), (-0.7, 0.5), (4.2, 1.5)]


def _rotation(axis, angle):
    """Rodrigues' rotation matrix about a unit axis."""
    k = np.asarray(axis, dtype=float)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * cross @ cross


def _urdf_tip(urdf: str, phi: float, ell: float) -> np.ndarray:
    """Place the payload by the URDF's own joints (zero origins), in base_link."""
    joints = {j.get('name'): j for j in ElementTree.fromstring(urdf).iter('joint')}
    for joint in joints.values():
        origin = joint.find('origin')
        assert (origin.get('xyz'), origin.get('rpy')) == ('0 0 0', '0 0 0')
    turn = [float(v) for v in joints['phi'].find('axis').get('xyz').split()]
    slide = [float(v) for v in joints['ell'].find('axis').get('xyz').split()]
    return _rotation(turn, phi) @ (ell * np.asarray(slide))


def test_the_model_hangs_at_phi_zero_and_the_urdf_agrees():
    # Gravity's terms in the model: phi_ddot has -g/ell sin(phi), so phi = 0 is the stable
    # equilibrium, hanging down; ell_ddot has +g cos(phi): gravity pulls the payload outwards.
    assert tip(0.0, 1.0) == pytest.approx((0.0, 0.0, -1.0))
    for phi, ell in STATES:
        np.testing.assert_allclose(_urdf_tip(arm_urdf(), phi, ell), tip(phi, ell), atol=1e-12)


def test_segments_lie_along_the_arm():
    for phi, ell in STATES:
        direction = np.asarray(tip(phi, 1.0))
        x, y, z, w = along_arm(phi)
        np.testing.assert_allclose(_rotation(np.array([x, y, z]) / max(math.hypot(x, y, z),
                                                                       1e-300),
                                             2 * math.atan2(math.hypot(x, y, z), w))
                                   @ [0, 0, 1], direction, atol=1e-12)
        centre, _ = segment(phi, 0.2, ell)
        np.testing.assert_allclose(centre, direction * (0.2 + ell) / 2, atol=1e-12)


def test_urdf_carries_the_plants_mass_stops_and_current_limits():
    urdf = ElementTree.fromstring(arm_urdf(ArmParameters(mass=3.0),
                                           PlantLimits((0.6, 1.4), (300.0, 200.0))))
    joints = {j.get('name'): j for j in urdf.iter('joint')}
    assert joints['phi'].get('type') == 'continuous'
    limit = joints['ell'].find('limit')
    assert [float(limit.get(k)) for k in ('lower', 'upper', 'effort')] == [0.6, 1.4, 200.0]
    assert float(joints['phi'].find('limit').get('effort')) == 300.0
    assert float(urdf.find("link[@name='payload']/inertial/mass").get('value')) == 3.0


def test_the_installed_urdf_is_the_generated_one():
    """urdf/telescopic_arm.urdf is `python -m debc_ros.core.description` (regenerate it)."""
    assert (ROOT / 'urdf' / 'telescopic_arm.urdf').read_text() == arm_urdf()


def test_foxglove_layout_plots_tracking_by_label_and_draws_the_markers():
    layout = json.loads((ROOT / 'foxglove' / 'debc_ros.json').read_text())
    panels = layout['configById']
    three_d = next(c for k, c in panels.items() if k.startswith('3D!'))
    assert set(three_d['topics']) == {contract.MARKERS}
    plotted = [path for k, c in panels.items() if k.startswith('Plot!') for path in c['paths']]
    assert {p['label'].split()[0] for p in plotted} == set(contract.TRACKING_LABELS)
    for path in plotted:
        topic, index = path['value'].split('.data[')
        # A viewer subscribes only the display-rate topic, never a 1 kHz one.
        assert topic == contract.TRACKING
        # data[0] is the stamp (conversions.stamped_array_msg), then the labels in order.
        assert contract.TRACKING_LABELS[int(index.rstrip(']')) - 1] == path['label'].split()[0]

    def panel_ids(node):
        if isinstance(node, str):
            return {node}
        return panel_ids(node['first']) | panel_ids(node['second'])

    assert panel_ids(layout['layout']) == set(panels)
