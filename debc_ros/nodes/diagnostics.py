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
``/diagnostics`` (diagnostic_msgs/DiagnosticArray), the topic monitoring tools read.

rqt_robot_monitor, Foxglove and diagnostic_aggregator show it. Each node publishes one
DiagnosticStatus named ``<node>: <part>`` at 1 Hz (wall clock) and whenever its level or
message changes; counters travel as KeyValues.
"""

from __future__ import annotations

from typing import Any, Callable

from debc_ros.nodes.runtime import wall_clock
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

__all__ = ['DIAGNOSTICS', 'DIAGNOSTICS_PERIOD', 'DiagnosticsPublisher']

DIAGNOSTICS = '/diagnostics'
DIAGNOSTICS_PERIOD = 1.0   # s, wall clock

# (level: DiagnosticStatus.OK, WARN or ERROR, message, values)
Report = Callable[[], tuple[bytes, str, dict[str, Any]]]


def _text(value: Any) -> str:
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


class DiagnosticsPublisher:
    """One node's status on /diagnostics; report() gives (level, message, values)."""

    def __init__(self, node: Node, part: str, hardware_id: str, report: Report) -> None:
        self._node = node
        # diagnostic_aggregator groups by name: the namespace tells two arms apart
        # ('a/plant_simulator: arm'; 'plant_simulator: arm' at the root).
        self._name = f'{node.get_fully_qualified_name().lstrip("/")}: {part}'
        self._hardware_id = hardware_id
        self._report = report
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self._last: tuple[bytes, str] | None = None
        node.create_timer(DIAGNOSTICS_PERIOD, lambda: self.publish(), clock=wall_clock())

    def publish(self, report: tuple[bytes, str, dict[str, Any]] | None = None) -> None:
        """Publish the node's status now (report: one already taken)."""
        level, message, values = report or self._report()
        self._last = (level, message)
        status = DiagnosticStatus(level=level, name=self._name, message=message,
                                  hardware_id=self._hardware_id,
                                  values=[KeyValue(key=k, value=_text(v))
                                          for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(array)

    def changed(self) -> None:
        """Publish if level or message differ from the last published status."""
        report = self._report()
        if report[:2] != self._last:
            self.publish(report)
