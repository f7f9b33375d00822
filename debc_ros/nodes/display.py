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
The arm as visualization_msgs/MarkerArray: what RViz2 and Foxglove's 3D panel draw.

No tf2_msgs wheel exists for the PyPI ROS, so nothing here broadcasts transforms: every marker
carries its pose in the one frame (``base_link`` unless renamed), computed by
debc_ros.core.description. Markers, by namespace and id:

- ``arm`` 0: the fixed outer sleeve, 1: the sliding inner tube, pivot to payload, 2: the payload,
  3: the pivot;
- ``reference`` 0: the inner tube and 1: the payload where the reference wants them, translucent.

One message is built once and its poses rewritten for every frame.
"""

from __future__ import annotations

from debc_ros.core.description import (ARM_RADIUS, PAYLOAD_RADIUS, PIVOT_SIZE, segment,
                                       SLEEVE_LENGTH, tip)
from debc_ros.nodes.conversions import ns_to_time
from visualization_msgs.msg import Marker, MarkerArray

__all__ = ['ArmMarkers', 'MARKER_IDS']

GREY = (0.6, 0.6, 0.65, 1.0)
STEEL = (0.8, 0.8, 0.85, 1.0)
ORANGE = (1.0, 0.5, 0.0, 1.0)
GHOST = (0.2, 0.6, 1.0, 0.35)

# (namespace, id) of every marker, in the message's order.
MARKER_IDS = (('arm', 0), ('arm', 1), ('arm', 2), ('arm', 3), ('reference', 0),
              ('reference', 1))


def _marker(frame: str, ns: str, marker_id: int, kind: int, rgba: tuple, scale: tuple) -> Marker:
    marker = Marker()
    marker.header.frame_id = frame
    marker.ns, marker.id, marker.type, marker.action = ns, marker_id, kind, Marker.ADD
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = rgba
    marker.scale.x, marker.scale.y, marker.scale.z = scale
    marker.pose.orientation.w = 1.0
    return marker


def _place(marker: Marker, position: tuple, orientation: tuple | None = None) -> None:
    p = marker.pose.position
    p.x, p.y, p.z = position
    if orientation is not None:
        o = marker.pose.orientation
        o.x, o.y, o.z, o.w = orientation


class ArmMarkers:
    """The arm at a state and its reference pose, as one MarkerArray."""

    def __init__(self, frame: str) -> None:
        tube, sleeve = 2.0 * ARM_RADIUS, 3.0 * ARM_RADIUS
        ball = 2.0 * PAYLOAD_RADIUS
        self.msg = MarkerArray()
        self.msg.markers = [
            _marker(frame, 'arm', 0, Marker.CYLINDER, GREY, (sleeve, sleeve, SLEEVE_LENGTH)),
            _marker(frame, 'arm', 1, Marker.CYLINDER, STEEL, (tube, tube, 1.0)),
            _marker(frame, 'arm', 2, Marker.SPHERE, ORANGE, (ball, ball, ball)),
            _marker(frame, 'arm', 3, Marker.CUBE, GREY, (PIVOT_SIZE,) * 3),
            _marker(frame, 'reference', 0, Marker.CYLINDER, GHOST, (tube, tube, 1.0)),
            _marker(frame, 'reference', 1, Marker.SPHERE, GHOST, (ball, ball, ball)),
        ]

    def update(self, stamp_ns: int, phi: float, ell: float, phi_d: float,
               ell_d: float) -> MarkerArray:
        """Return the message for the arm at (phi, ell) and the reference at (phi_d, ell_d)."""
        sleeve, inner, payload, _, ghost, ghost_payload = self.msg.markers
        stamp = ns_to_time(stamp_ns)
        for marker in self.msg.markers:
            marker.header.stamp = stamp
        _place(sleeve, *segment(phi, 0.0, SLEEVE_LENGTH))
        _place(inner, *segment(phi, 0.0, ell))
        inner.scale.z = ell
        _place(payload, tip(phi, ell))
        _place(ghost, *segment(phi_d, 0.0, ell_d))
        ghost.scale.z = ell_d
        _place(ghost_payload, tip(phi_d, ell_d))
        return self.msg
