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
A law from outside the package, added the way a user adds one: one module and one registry line.

The registry line is an entry point of the group ``debc_ros.controllers``
(``toy_pd = debc_toy_law:ToyPd``); ``install`` writes the distribution metadata that declares it
next to this module, as ``pip install`` of a package with that entry point would.
"""

from pathlib import Path

from debc_ros.core.controllers import Controller, DEFAULT_BOUNDS, ENTRY_POINTS
from debc_ros.core.controllers.base import LawStep, pd_loop
from debc_ros.core.controllers.computed_torque import nominal_inverse, TRACKING_GAINS
from debc_ros.core.controllers.search import double_pole, Knob, SearchSpace
from debc_ros.core.ops import SCALAR
from debc_ros.core.params import ParamSpec

NAME = 'toy_pd'


class ToyPd(Controller):
    """Nominal computed torque with a scaled output: a law none of the package's code names."""

    name = NAME
    diagnostic_labels = ('e_phi', 'e_ell')
    PARAMETERS = TRACKING_GAINS + (
        ParamSpec('scale', 1.0, 'output scale (dimensionless), fixed once a node runs', 0.1,
                  10.0),
    )
    PRESETS = {'base': {}, 'stiff': {'k1': 40.0, 'k2': 400.0, 'k3': 40.0, 'k4': 400.0}}
    default_preset = 'stiff'
    runtime_read_only = ('scale',)
    search_space = SearchSpace((Knob('w', 2.0, 40.0, 'rad/s'),),
                               lambda v: double_pole(v['w'], v['w']), {'w': 20.0},
                               'one double pole for both joints')

    def step(self, state, t, x, ref, ops=SCALAR):
        g = self.gains
        e_phi, e_ell = x[0] - ref.q[0], x[2] - ref.q[1]
        v1 = ref.q_ddot[0] - g['k1'] * (x[1] - ref.q_dot[0]) - g['k2'] * e_phi
        v2 = ref.q_ddot[1] - g['k3'] * (x[3] - ref.q_dot[1]) - g['k4'] * e_ell
        u1, u2 = nominal_inverse(self.model, x, v1, v2, ops)
        return LawStep(g['scale'] * u1, g['scale'] * u2, (e_phi, e_ell), state)

    def loop_model(self, x, ref):
        g, s = self.gains, self.gains['scale']
        low, high = DEFAULT_BOUNDS.model_gain_ratio(self.model, 0)
        low2, high2 = DEFAULT_BOUNDS.model_gain_ratio(self.model, 1)
        return (pd_loop(g['k2'], g['k1'], (s * low, s * high)),
                pd_loop(g['k4'], g['k3'], (s * low2, s * high2)))


def install(site: Path) -> Path:
    """Declare the entry point in site (a directory for sys.path / PYTHONPATH); give site."""
    info = site / 'debc_toy_law-1.0.dist-info'
    info.mkdir(parents=True, exist_ok=True)
    (info / 'METADATA').write_text('Metadata-Version: 2.1\nName: debc-toy-law\nVersion: 1.0\n')
    (info / 'entry_points.txt').write_text(f'[{ENTRY_POINTS}]\n{NAME} = debc_toy_law:ToyPd\n')
    return site
