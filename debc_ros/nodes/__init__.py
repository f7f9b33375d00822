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
ROS 2 wrappers of the core: one module per executable, plus message and parameter helpers.

The nodes only convert messages and call :mod:`debc_ros.core`; every topic, unit and layout is
specified in docs/interfaces.md and every node parameter in docs/nodes.md.
"""

__all__ = ['controller', 'conversions', 'plant_simulator', 'runtime', 'schema',
           'trajectory_generator']
