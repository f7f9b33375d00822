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
The `ros2 run` / `ros2 launch` contract, checked on a real colcon build of a copy of the tree.

ros2cli is not on PyPI, so this does what `ros2 run debc_ros <name>` relies on: the package
prefix from the ament index of a sourced install, an executable `<prefix>/lib/debc_ros/<name>`
per console script, and the share/ files that launch files and nodes look up.
"""

from concurrent.futures import ThreadPoolExecutor
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import sysconfig

from catkin_pkg.package import parse_package
import pytest

pytestmark = pytest.mark.colcon

PACKAGE = 'debc_ros'
SOURCE = Path(__file__).resolve().parents[1]

# Top-level entries of the checkout that are environments or outputs, not package sources.
NOT_COPIED = {'.venv', '.git', '.pytest_cache', 'build', 'install', 'log', 'runs', 'mutants'}

# Runs setup.py with setup() replaced, so entries are seen however the list is spelled.
SETUP_PROBE = r"""
import json, runpy, setuptools
seen = {}
setuptools.setup = lambda **kwargs: seen.update(kwargs)
runpy.run_path('setup.py', run_name='__main__')
scripts = (seen.get('entry_points') or {}).get('console_scripts') or []
if isinstance(scripts, str):
    scripts = scripts.splitlines()
names = [s.split('=', 1)[0].strip() for s in scripts if s.strip()]
print(json.dumps({'name': seen.get('name'), 'version': seen.get('version'), 'scripts': names}))
"""

# Runs inside the shell that sourced install/setup.bash; reports what a node would see.
ENV_PROBE = r"""
import importlib.util, json, os
from ament_index_python.packages import get_package_prefix, get_package_share_directory
spec = importlib.util.find_spec('debc_ros')
print(json.dumps({
    'prefix': get_package_prefix('debc_ros'),
    'share': get_package_share_directory('debc_ros'),
    'module': spec.origin if spec else None,
    'env': dict(os.environ),
}))
"""


def _ignore(directory, names):
    ignored = {name for name in names if name == '__pycache__' or name.endswith('.egg-info')}
    if Path(directory) == SOURCE:
        ignored |= NOT_COPIED & set(names)
    return ignored


def _run(cmd, **kwargs):
    result = subprocess.run(cmd, capture_output=True, text=True, **kwargs)
    command = ' '.join(map(str, cmd))
    output = f'$ {command}\n--- stdout\n{result.stdout}\n--- stderr\n{result.stderr}'
    return result, output


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Copy the tree into `<ws>/src/debc_ros`, so the build never writes into the checkout."""
    ws = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(SOURCE, ws / 'src' / PACKAGE, ignore=_ignore, symlinks=True)
    return ws


@pytest.fixture(scope='module')
def declared(workspace):
    """Introspect setup() of the copied tree: name, version and console script names."""
    result, output = _run([sys.executable, '-c', SETUP_PROBE], cwd=workspace / 'src' / PACKAGE,
                          timeout=60)
    assert result.returncode == 0, 'could not introspect setup.py:\n' + output
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.fixture(scope='module')
def base_env(workspace):
    """Environment of a developer shell: the venv first, its prefix the only ament prefix."""
    env = dict(os.environ)
    for name in ('COLCON_PREFIX_PATH', 'COLCON_DEFAULTS_FILE', 'CMAKE_PREFIX_PATH'):
        env.pop(name, None)
    env['AMENT_PREFIX_PATH'] = sys.prefix
    env['COLCON_HOME'] = str(workspace / 'colcon_home')
    env['PATH'] = sysconfig.get_path('scripts') + os.pathsep + env.get('PATH', '')
    return env


@pytest.fixture(scope='module')
def installed(workspace, base_env):
    """Build with colcon, then source install/setup.bash and capture the resulting state."""
    colcon = Path(sysconfig.get_path('scripts'), 'colcon')
    build = [
        sys.executable, str(colcon), '--log-base', str(workspace / 'log'),
        'build', '--base-paths', str(workspace / 'src'),
        '--build-base', str(workspace / 'build'), '--install-base', str(workspace / 'install'),
        '--event-handlers', 'console_direct+',
    ]
    result, output = _run(build, cwd=workspace, env=base_env, timeout=300)
    assert result.returncode == 0, 'colcon build failed:\n' + output
    setup_bash = workspace / 'install' / 'setup.bash'
    assert setup_bash.is_file(), output
    probe = ['bash', '-c', 'source "$1" && exec "$2" -c "$3"', 'bash',
             str(setup_bash), sys.executable, ENV_PROBE]
    result, output = _run(probe, cwd=workspace, env=base_env, timeout=60)
    assert result.returncode == 0, 'probe in the sourced install failed:\n' + output
    state = json.loads(result.stdout.strip().splitlines()[-1])
    state['install'] = workspace / 'install' / PACKAGE
    return state


def test_setup_py_matches_package_xml(workspace, declared):
    package = parse_package(str(workspace / 'src' / PACKAGE / 'package.xml'))
    assert (declared['name'], declared['version']) == (package.name, package.version)


def test_package_prefix_is_the_install(installed):
    prefix = Path(installed['prefix']).resolve()
    assert prefix == installed['install'].resolve(), (
        'ament index resolves debc_ros to %s, not the sourced install; AMENT_PREFIX_PATH=%s'
        % (prefix, installed['env'].get('AMENT_PREFIX_PATH')))
    assert Path(installed['share']).resolve() == prefix / 'share' / PACKAGE


def test_python_package_imports_from_the_install(workspace, installed):
    if not (workspace / 'src' / PACKAGE / PACKAGE / '__init__.py').is_file():
        pytest.fail('debc_ros/__init__.py is missing: setup.py would install no Python package')
    module = installed['module']
    assert module is not None, 'debc_ros is not importable in the sourced install'
    assert Path(module).resolve().is_relative_to(installed['install'].resolve()), (
        'debc_ros is imported from %s, not from the install' % module)


def test_data_files_installed(workspace, installed):
    source = workspace / 'src' / PACKAGE
    prefix = Path(installed['prefix'])
    share = prefix / 'share' / PACKAGE
    expected = {
        prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE:
            source / 'resource' / PACKAGE,
        share / 'package.xml': source / 'package.xml',
    }
    for pattern in ('config/*.yaml', 'launch/*.launch.py'):
        for path in sorted(source.glob(pattern)):
            expected[share / path.relative_to(source)] = path
    missing = [str(dst) for dst in expected if not dst.is_file()]
    assert not missing, 'not installed:\n' + '\n'.join(missing)
    differ = [str(dst) for dst, src in expected.items() if dst.read_bytes() != src.read_bytes()]
    assert not differ, 'installed copies differ from the sources:\n' + '\n'.join(differ)


def test_package_data_installed(workspace, installed):
    # Read at run time beside their modules: the tuned presets and the nodes' Fast DDS profile.
    source = workspace / 'src' / PACKAGE / PACKAGE
    package = Path(installed['module']).parent
    for relative in ('core/controllers/fair.json', 'core/controllers/fair_500hz.json',
                     'core/controllers/fair_edge.json', 'nodes/fastdds.xml'):
        assert (package / relative).read_bytes() == (source / relative).read_bytes(), relative


def test_console_scripts_run_like_ros2_run(declared, installed):
    lib = Path(installed['prefix']) / 'lib' / PACKAGE
    env = installed['env']
    problems = []
    runnable = []
    for name in declared['scripts']:
        path = lib / name
        if not path.is_file():
            problems.append(f'{name}: {path} does not exist')
        elif not os.access(path, os.X_OK):
            problems.append(f'{name}: {path} is not executable')
        else:
            runnable.append((name, path))

    def check_help(item):
        name, path = item
        try:
            result, output = _run([str(path), '--help'], cwd=lib, env=env, timeout=60)
        except subprocess.TimeoutExpired:
            return f'{name}: `--help` did not exit within 60 s'
        if result.returncode != 0:
            return f'{name}: `--help` exited {result.returncode}\n{output}'
        if 'usage' not in result.stdout.lower():
            return f'{name}: `--help` printed no usage on stdout\n{output}'
        return None

    with ThreadPoolExecutor(max_workers=2) as pool:
        problems.extend(p for p in pool.map(check_help, runnable) if p)
    assert not problems, (
        'console scripts in setup.py that `ros2 run debc_ros <name>` could not use:\n'
        + '\n\n'.join(problems))
