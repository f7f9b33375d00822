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
ament's linters (flake8, pep257, copyright, xmllint) as they would run under `colcon test`.

ament_copyright and ament_xmllint cannot run here (not on PyPI; xmllint needs a binary and
fetches its schema from the network), so their checks are reimplemented with the same intent.
"""

import importlib.metadata
import os
from pathlib import Path
import shutil
import subprocess
from xml.etree import ElementTree

from ament_flake8.main import main_with_errors
from ament_pep257.main import main as pep257_main
from catkin_pkg.package import parse_package
import pytest

PACKAGE_ROOT = Path(__file__).resolve().parents[1]

# The package's Python sources; missing ones are skipped since git keeps no empty directories.
LINTED_PATHS = ('debc_ros', 'test', 'bench', 'launch', 'setup.py')

# ament_flake8's package.xml depends on the first five; the last three are in ROS 2's developer
# setup. A missing plugin silently turns its checks off, so their presence is tested.
FLAKE8_PLUGINS = (
    'flake8-builtins',
    'flake8-comprehensions',
    'flake8-docstrings',
    'flake8-import-order',
    'flake8-quotes',
    'flake8-blind-except',
    'flake8-class-newline',
    'flake8-deprecated',
)

# Directories that hold generated files, other checkouts or environments, never sources.
NOT_SOURCES = {'build', 'install', 'log', 'runs', '__pycache__'}

EXEC_DEPENDS = {'rclpy', 'sensor_msgs', 'std_msgs', 'rosgraph_msgs'}


def _linted_paths():
    return [path for path in LINTED_PATHS if (PACKAGE_ROOT / path).exists()]


def _python_files():
    """Yield every .py file of the package, as a colcon or git checkout would contain it."""
    for dirpath, dirnames, filenames in os.walk(PACKAGE_ROOT):
        if {'COLCON_IGNORE', 'AMENT_IGNORE'} & set(filenames):
            dirnames[:] = []
            continue
        dirnames[:] = sorted(
            d for d in dirnames
            if d not in NOT_SOURCES and not d.startswith('.') and not d.endswith('.egg-info'))
        for name in sorted(filenames):
            if name.endswith('.py'):
                yield Path(dirpath, name)


def test_flake8_plugins_installed():
    missing = []
    for name in FLAKE8_PLUGINS:
        try:
            dist = importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            missing.append(name)
            continue
        if not any(ep.group == 'flake8.extension' for ep in dist.entry_points):
            missing.append(name + ' (installed, but registers no flake8 extension)')
    assert not missing, (
        'flake8 plugins needed by ament_flake8.ini are missing, so their checks would be '
        'skipped silently: ' + ', '.join(missing) + '. Run: pip install -r requirements.txt')


@pytest.mark.flake8
def test_flake8(monkeypatch):
    monkeypatch.chdir(PACKAGE_ROOT)
    rc, errors = main_with_errors(argv=_linted_paths())
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)


@pytest.mark.pep257
def test_pep257(monkeypatch, capsys):
    monkeypatch.chdir(PACKAGE_ROOT)
    rc = pep257_main(argv=_linted_paths())
    report = capsys.readouterr().err
    assert rc == 0, 'Found docstring style errors / warnings:\n' + report


def test_copyright():
    header = (PACKAGE_ROOT / 'docs' / 'license-header.txt').read_text(encoding='utf-8')
    files = list(_python_files())
    assert files, 'no Python files found under ' + str(PACKAGE_ROOT)
    bad = []
    for path in files:
        try:
            text = path.read_text(encoding='utf-8')
        except (OSError, UnicodeDecodeError) as error:
            bad.append(f'{path.relative_to(PACKAGE_ROOT)} (unreadable: {error})')
            continue
        if text.startswith('#!'):
            text = text.partition('\n')[2]
        if not text.startswith(header):
            bad.append(str(path.relative_to(PACKAGE_ROOT)))
    assert not bad, (
        '%d file(s) do not start with the license header of docs/license-header.txt '
        '(only a shebang line may precede it):\n' % len(bad) + '\n'.join(bad))


def test_package_xml():
    path = PACKAGE_ROOT / 'package.xml'
    ElementTree.parse(path)
    warnings = []
    package = parse_package(str(path), warnings=warnings)
    assert not warnings, 'catkin_pkg warnings for package.xml:\n' + '\n'.join(warnings)
    assert package.name == 'debc_ros'
    assert package.package_format == 3
    assert package.get_build_type() == 'ament_python'
    missing = EXEC_DEPENDS - {dep.name for dep in package.exec_depends}
    assert not missing, 'package.xml lacks exec_depend on: ' + ', '.join(sorted(missing))
    if shutil.which('xmllint'):
        result = subprocess.run(
            ['xmllint', '--noout', '--nonet', str(path)],
            capture_output=True, text=True, timeout=30)
        assert result.returncode == 0, 'xmllint: ' + result.stderr
