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
Every third-party module the package imports is declared twice: package.xml and requirements.txt.

A colcon workspace installs what package.xml names (rosdep keys, ROS packages by name); the venv
of `make` installs requirements.txt. An import missing from either works on the machine where it
happens to be installed and fails on a fresh one.
"""

import ast
import importlib.metadata
from pathlib import Path
import re
import sys

from catkin_pkg.package import parse_package

PACKAGE_ROOT = Path(__file__).resolve().parents[1]

# Top-level import name: (key in package.xml, distribution name in requirements.txt).
DECLARED_AS = {
    'numpy': ('python3-numpy', 'numpy'),
    'scipy': ('python3-scipy', 'scipy'),
    'yaml': ('python3-yaml', 'PyYAML'),
    'zstandard': ('python3-zstandard', 'zstandard'),
    'lz4': ('python3-lz4', 'lz4'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'mcap': ('python3-mcap-pip', 'mcap'),
    'rosbags': ('python3-rosbags-pip', 'rosbags'),
    'rclpy': ('rclpy', 'ros-rclpy'),
    'std_msgs': ('std_msgs', 'ros-std-msgs'),
    'sensor_msgs': ('sensor_msgs', 'ros-sensor-msgs'),
    'rosgraph_msgs': ('rosgraph_msgs', 'ros-rosgraph-msgs'),
    'rcl_interfaces': ('rcl_interfaces', 'ros-rcl-interfaces'),
    'builtin_interfaces': ('builtin_interfaces', 'ros-builtin-interfaces'),
    'diagnostic_msgs': ('diagnostic_msgs', 'ros-diagnostic-msgs'),
    'std_srvs': ('std_srvs', 'ros-std-srvs'),
    'visualization_msgs': ('visualization_msgs', 'ros-visualization-msgs'),
    'distributed': ('python3-distributed-pip', 'distributed'),
    'pandas': ('python3-pandas', 'pandas'),
    'dask': ('python3-dask-pip', 'dask'),
}


def third_party_imports(root):
    """Map each top-level third-party module imported anywhere under root to its importers."""
    found = {}
    for path in sorted(root.rglob('*.py')):
        tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top not in sys.stdlib_module_names and top != 'debc_ros':
                    found.setdefault(top, set()).add(str(path.relative_to(PACKAGE_ROOT)))
    return found


def _normalized(name):
    return re.sub(r'[-_.]+', '-', name).lower()


def pinned_requirements():
    """Return {normalized name: version} of the `name==version` lines of requirements.txt."""
    pins = {}
    for line in (PACKAGE_ROOT / 'requirements.txt').read_text(encoding='utf-8').splitlines():
        line = line.split('#')[0].strip()
        if line:
            match = re.fullmatch(r'([A-Za-z0-9][A-Za-z0-9._-]*)==([^=<>!~;\s]+)', line)
            assert match, f'requirements.txt: {line!r} is not pinned as name==version'
            pins[_normalized(match[1])] = match[2]
    return pins


IMPORTS = third_party_imports(PACKAGE_ROOT / 'debc_ros')


def test_the_scan_sees_the_known_imports():
    # The scan finds imports at module level and inside functions (matplotlib is loaded late).
    assert {'numpy', 'scipy', 'yaml', 'zstandard', 'matplotlib', 'rclpy'} <= set(IMPORTS)
    assert 'debc_ros/bag/analyze.py' in IMPORTS['matplotlib']
    assert not {'json', 'math', 'os', 'debc_ros'} & set(IMPORTS)


def test_every_import_has_a_known_declaration():
    unknown = {name: sorted(paths) for name, paths in IMPORTS.items() if name not in DECLARED_AS}
    assert not unknown, ('imports without an entry in DECLARED_AS (add the rosdep key or ROS '
                         f'package and the PyPI name): {unknown}')


def test_every_import_is_declared_in_package_xml():
    package = parse_package(str(PACKAGE_ROOT / 'package.xml'))
    declared = {dep.name for dep in package.exec_depends + package.build_export_depends}
    missing = {name: DECLARED_AS[name][0] for name in IMPORTS
               if name in DECLARED_AS and DECLARED_AS[name][0] not in declared}
    assert not missing, f'package.xml lacks <exec_depend> for these imports: {missing}'


def test_every_import_is_pinned_in_requirements():
    pins = pinned_requirements()
    missing = {name: DECLARED_AS[name][1] for name in IMPORTS
               if name in DECLARED_AS and _normalized(DECLARED_AS[name][1]) not in pins}
    assert not missing, f'requirements.txt pins none of: {missing}'


def test_the_pinned_versions_are_the_installed_ones():
    # The suite runs against the versions it declares: `make` installs requirements.txt.
    pins = pinned_requirements()
    wrong = {}
    for name in IMPORTS:
        dist = DECLARED_AS.get(name, (None, name))[1]
        pin = pins.get(_normalized(dist))
        try:
            installed = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            installed = None
        if pin is not None and installed != pin:
            wrong[dist] = f'pinned {pin}, installed {installed}'
    assert not wrong, f'installed versions differ from requirements.txt: {wrong}'
