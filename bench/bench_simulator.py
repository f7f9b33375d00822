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
Offline simulator speed: steps/s per controller and real-time factor of a 1 kHz run.

Prints JSON. The baseline, measured in the same run, is the plant alone (RK4 with a constant
input): ``ratio_to_plant`` says how much each controller and the bookkeeping cost on top.
"""

import json
import time

from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.model import rk4_step, TRUE_PARAMETERS
from debc_ros.core.simulator import simulate

DURATION = 10.0
RATE = 1000.0


def best_of(fn, repeats=3):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def plant_only():
    d = disturbance_case('nominal')
    x = (0.1, 0.0, 1.0, 0.0)  # hanging, damped: stays bounded without a controller
    dt = 1.0 / RATE
    for k in range(int(DURATION * RATE)):
        x = rk4_step(TRUE_PARAMETERS, x, 0.0, 0.0, k * dt, dt, d)


def main():
    steps = int(DURATION * RATE)
    base = best_of(plant_only)
    out = {'benchmark': 'offline_simulator', 'duration_s': DURATION, 'rate_hz': RATE,
           'baseline': {'name': 'plant_rk4_only', 'steps_per_s': steps / base},
           'controllers': {}}
    for name in ('debc', 'adaptive', 'smc', 'computed_torque'):
        runs = []
        elapsed = best_of(lambda: runs.append(simulate(name, 'disturbed', duration=DURATION,
                                                       rate=RATE)))
        done = len(runs[-1].t) - 1
        out['controllers'][name] = {
            'steps_completed': done,
            'plant_failure': runs[-1].failure,
            'steps_per_s': done / elapsed,
            'real_time_factor': done / RATE / elapsed,
            'ratio_to_plant': elapsed / base,
        }
    out['goal_real_time_factor'] = 50.0
    out['meets_goal'] = all(c['real_time_factor'] >= 50.0 for c in out['controllers'].values()
                            if c['plant_failure'] is None)
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
