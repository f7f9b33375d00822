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

from glob import glob

from setuptools import find_packages, setup

package_name = 'debc_ros'

# One line per executable; `ros2 run debc_ros <name>` and the venv's bin/ use the same names.
console_scripts = [
    'analyze = debc_ros.bag.analyze:main',
    'controller = debc_ros.nodes.controller:main',
    'experiment = debc_ros.apps.experiment:main',
    'plant_simulator = debc_ros.nodes.plant_simulator:main',
    'recorder = debc_ros.nodes.recorder:main',
    'replay = debc_ros.nodes.replay:main',
    'sweep = debc_ros.apps.sweep:main',
    'trajectory_generator = debc_ros.nodes.trajectory_generator:main',
    'tune = debc_ros.apps.tune:main',
]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    # The fair presets' committed tune result, read by debc_ros.core.controllers.fair.
    package_data={'debc_ros.core.controllers': ['fair.json', 'fair_500hz.json', 'fair_edge.json'],
                  # The Fast DDS profile every executable loads (debc_ros.nodes.runtime).
                  'debc_ros.nodes': ['fastdds.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/urdf', glob('urdf/*.urdf')),
        ('share/' + package_name + '/foxglove', glob('foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='debc_ros maintainers',
    maintainer_email='maintainers@debc-ros.invalid',
    description='DEBC, adaptive and sliding mode tracking control of a telescopic arm on ROS 2.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': console_scripts},
)
