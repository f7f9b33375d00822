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

"""Bags of runs: rosbag2/MCAP writing, fast reading into numpy, analysis; no ROS needed."""

from .errors import BagError
from .reader import (
    ArraySeries,
    Bag,
    ClockSeries,
    JointStateSeries,
    open_bag,
    RawMessage,
    read_run,
    RunData,
    TopicInfo,
)
from .writer import StoragePlugin, Writer

__all__ = [
    'ArraySeries',
    'Bag',
    'BagError',
    'ClockSeries',
    'JointStateSeries',
    'RawMessage',
    'RunData',
    'StoragePlugin',
    'TopicInfo',
    'Writer',
    'open_bag',
    'read_run',
]
