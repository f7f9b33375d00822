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

"""Session-wide test setup: a private ROS 2 domain so parallel runs never see each other."""

import fcntl
import json
import os
from pathlib import Path
import random

import pytest

_DOMAIN_LOCK = None


def _claim_domain_id() -> int:
    """Hold an exclusive lock on one domain id for the whole session; Fast DDS allows 0..232."""
    global _DOMAIN_LOCK
    start = random.Random(os.getpid()).randrange(1, 200)
    for offset in range(200):
        domain = 1 + (start + offset) % 200
        handle = open(f'/tmp/debc_ros_test_domain_{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _DOMAIN_LOCK = handle
        return domain
    raise RuntimeError('no free ROS_DOMAIN_ID in 1..200 for this test session')


def pytest_configure(config: pytest.Config) -> None:
    os.environ['ROS_DOMAIN_ID'] = str(_claim_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '1')
    # Under LOCALHOST rmw configures the transports itself (shared memory and UDP), so neither
    # FASTDDS_BUILTIN_TRANSPORTS nor the nodes' Fast DDS profile applies (docs/nodes.md); the
    # one test of the profile runs a node with discovery off.
    os.environ.pop('FASTDDS_BUILTIN_TRANSPORTS', None)
    os.environ.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)


def pytest_report_header(config: pytest.Config) -> str:
    return (f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']} "
            f"RMW_IMPLEMENTATION={os.environ.get('RMW_IMPLEMENTATION', 'default')}")


# Durations of whole tests (setup, call and teardown), measured while mutmut collects which
# tests cover which function, in the directory it runs the tests in.
_MUTATION_DURATIONS = Path('mutation-durations.json')
_durations: dict[str, float] = {}


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if os.environ.get('MUTANT_UNDER_TEST') == 'stats':
        _durations[report.nodeid] = _durations.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session: pytest.Session) -> None:
    if _durations:
        known = {}
        if _MUTATION_DURATIONS.is_file():
            known = json.loads(_MUTATION_DURATIONS.read_text())
        _MUTATION_DURATIONS.write_text(json.dumps({**known, **_durations}))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """
    Under mutation testing (`make mutation`), run the fastest test files first.

    mutmut stops a mutant's run at the first failing test (-x); running files by their measured
    duration (fixtures included, as a module's fixtures are shared by its tests), and each file's
    tests fastest first, makes a killed mutant cost about its fastest killing test rather than
    the slow simulations that happen to come first. Outside mutmut the order is left alone.
    """
    name = os.environ.get('MUTANT_UNDER_TEST')
    if not name or name == 'stats' or not _MUTATION_DURATIONS.is_file():
        return
    duration = json.loads(_MUTATION_DURATIONS.read_text())
    per_file: dict[str, float] = {}
    for nodeid, seconds in duration.items():
        per_file[nodeid.split('::')[0]] = per_file.get(nodeid.split('::')[0], 0.0) + seconds

    def cost(item: pytest.Item) -> tuple[float, float]:
        path = item.nodeid.split('::')[0]
        return per_file.get(path, float('inf')), duration.get(item.nodeid, float('inf'))

    items.sort(key=cost)
