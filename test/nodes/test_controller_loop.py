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

"""The controller's sample rules without ROS: ControllerLoop driven with a fake clock."""

import math
from pathlib import Path
import subprocess
import sys

from debc_ros.contract import PlantState, PlantStatus
from debc_ros.core.controllers import make_controller
from debc_ros.core.reference import SinusoidReference
from debc_ros.nodes.controller_loop import (ControllerLoop, LOST_AFTER, NonFinite, RESEND,
                                            Sample)
from debc_ros.nodes.plant_loop import RESET_GRACE
import pytest

ROOT = Path(__file__).resolve().parents[2]
RATE = 1000.0
PERIOD_NS = 1_000_000
PERIOD = 1e-3
REF = SinusoidReference()
X0 = (math.pi, 0.0, 1.0, 0.0)
ORIGIN_NS = 1_700_000_000_000_000_000   # realtime stamps: system time of plant time 0


def status(resets=0, latch_delay=math.nan, origin=math.nan, waiting=False):
    values = {'resets': resets, 'latch_delay': latch_delay, 'origin': origin,
              'state': PlantState.WAITING if waiting else PlantState.RUNNING}
    return PlantStatus.from_labelled(values)


def rows(*ks):
    return [(k * PERIOD_NS, REF(k * PERIOD)) for k in ks]


def state(k, jitter=0):
    x = (math.pi + 1e-3 * k, 0.01, 1.0 + 1e-4 * k, 0.0)
    return ORIGIN_NS + k * PERIOD_NS + jitter, x


def loop(lockstep, law='smc'):
    built = []

    def build():
        built.append(make_controller(law, PERIOD))
        return built[-1]
    return ControllerLoop(RATE, lockstep, build), built


def realtime(latch_delay=0.0005):
    """Make a realtime loop whose plant reported its origin."""
    ctl, built = loop(False)
    ctl.on_status(status(0, latch_delay, ORIGIN_NS / 1e9, False), 0.0)
    return ctl, built


def test_the_loop_imports_no_ros():
    code = ('import sys, debc_ros.nodes.controller_loop, debc_ros.nodes.plant_loop\n'
            "ros = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'std_msgs', "
            "'sensor_msgs'))\nprint(ros)\nsys.exit(1 if ros else 0)\n")
    proc = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_lockstep_runs_the_law_as_the_offline_loop_does():
    ctl, _ = loop(True)
    offline = make_controller('smc', PERIOD)
    states = [(k * PERIOD_NS, state(k)[1]) for k in range(50)]
    assert ctl.on_state(*states[0], 0.0, 0) is None   # no reference yet: it waits
    sample = ctl.on_reference(rows(*range(60)), 0)
    offline.reset(0.0, states[0][1], REF(0.0))
    assert isinstance(sample, Sample) and sample.started == ''
    assert sample.u == offline.update(0.0, states[0][1], REF(0.0))
    for k in range(1, 50):
        sample = ctl.on_state(*states[k], 0.0, 0)
        assert sample.t == k * PERIOD and sample.ref_ns == k * PERIOD_NS
        assert sample.u == offline.update(k * PERIOD, states[k][1], REF(k * PERIOD))
    assert ctl.samples == 50 and ctl.counts['stale_states'] == 0


def test_lockstep_samples_are_at_k_over_the_rate_as_simulate_has_them():
    # At 300 Hz the period (1/300 s) is not a whole number of ns: t_k is still k / 300.
    ctl = ControllerLoop(300.0, True, lambda: make_controller('smc', 1 / 300))
    period_ns = round(1e9 / 300)
    ctl.on_reference([(k * period_ns, REF(k / 300)) for k in range(10)], 0)
    times = [ctl.on_state(k * period_ns, X0, 0.0, 0).t for k in range(10)]
    assert times == [k * (1 / 300) for k in range(10)]


def test_lockstep_resends_a_command_the_plant_did_not_get():
    ctl, _ = loop(True)
    ctl.on_reference(rows(0, 1, 2), 0)
    assert isinstance(ctl.on_state(0, X0, 10.0, 0), Sample)
    ctl.published(10.0)
    # The plant re-sends x_0: not a second step of the law, and no resend yet.
    assert ctl.on_state(0, X0, 10.5, 0) is None
    assert ctl.on_state(0, X0, 10.0 + LOST_AFTER, 0) == RESEND
    assert ctl.on_state(0, X0, 10.0 + LOST_AFTER + 0.1, 0) is None   # LOST_AFTER from then
    assert ctl.counts['resent'] == 1 and ctl.samples == 1


def test_realtime_snaps_to_the_grid_and_counts_stale_and_skipped_states():
    ctl, _ = realtime()
    ctl.on_reference(rows(*range(10)), 0)
    stamp, x = state(0, jitter=400_000)   # under half a period late: still plant time 0
    assert ctl.on_state(stamp, x, 0.0, stamp).state.t_ns == 0
    stamp, x = state(0, jitter=-300_000)
    assert ctl.on_state(stamp, x, 0.0, stamp) is None and ctl.counts['stale_states'] == 1
    # States 20 and 21 come before their references: 20 is replaced by 21 (skipped).
    assert ctl.on_state(*state(20), 0.0, state(20)[0]) is None
    assert ctl.on_state(*state(21), 0.0, state(21)[0]) is None
    assert ctl.counts['skipped'] == 1
    sample = ctl.on_reference(rows(*range(10, 30)), state(21)[0])
    assert sample.state.t_ns == 21 * PERIOD_NS and ctl.samples == 2
    stamp, x = state(22, jitter=-300_000)   # early by under half a period: its own instant
    assert ctl.on_state(stamp, x, 0.0, stamp).state.t_ns == 22 * PERIOD_NS


def test_realtime_withholds_a_command_the_plant_no_longer_waits_for():
    ctl, built = realtime(latch_delay=0.0005)
    ctl.on_reference(rows(*range(10)), 0)
    stamp, x = state(3)
    late = stamp + PERIOD_NS + 500_001   # past the next grid instant plus the latch delay
    assert ctl.on_state(stamp, x, 0.0, late) is None
    assert ctl.counts['withheld'] == 1 and ctl.samples == 0 and built == []   # the law never ran
    stamp, x = state(4)
    assert isinstance(ctl.on_state(stamp, x, 0.0, stamp + PERIOD_NS + 500_000), Sample)


def test_realtime_without_the_plants_origin_takes_the_first_answered_state():
    ctl, _ = loop(False)
    ctl.on_reference(rows(*range(10)), 0)
    assert ctl.origin() == (None, 'none')
    stamp, x = state(7)
    sample = ctl.on_state(stamp, x, 0.0, stamp)
    assert sample.sets_origin and sample.state.t_ns == 0
    assert ctl.origin() == (stamp, 'first answered state')
    second = ctl.on_state(stamp + PERIOD_NS, x, 0.0, stamp)
    assert second.state.t_ns == PERIOD_NS and not second.sets_origin
    assert ctl.origin() == (stamp, 'first answered state')
    # The plant's status, once it comes, is the origin; a waiting plant has none.
    ctl.on_status(status(0, math.nan, ORIGIN_NS / 1e9, False), 0.0)
    assert ctl.origin() == (ORIGIN_NS, 'plant status')
    ctl.on_status(status(0, math.nan, ORIGIN_NS / 1e9, True), 0.0)
    assert ctl.origin()[1] == 'first answered state'


def test_a_plant_reset_restarts_the_law_at_plant_time_0_after_the_grace():
    starts = []
    ctl, built = loop(True)
    build = ctl.build

    def recorded():
        law = build()
        reset = law.reset

        def start(t, x, ref, u_prev=None):
            starts.append(u_prev)
            reset(t, x, ref, u_prev=u_prev)
        law.reset = start
        return law
    ctl.build = recorded
    ctl.on_reference(rows(*range(5)), 0)
    ctl.on_state(0, X0, 1.0, 0)
    ctl.on_state(PERIOD_NS, X0, 1.0, 0)
    assert ctl.on_status(status(0), 1.0) is False   # the first status
    assert ctl.on_status(status(1), 2.0) is True
    assert ctl.on_state(0, X0, 2.0 + RESET_GRACE / 2, 0) is None   # commands still discarded
    ctl.on_reference(rows(0, 1), 0)
    sample = ctl.on_state(0, X0, 2.0 + RESET_GRACE, 0)
    assert sample.started == 'smc' and len(built) == 2 and sample.t == 0.0
    assert starts == [None, None]   # a fresh start, not a bumpless one
    assert ctl.on_status(status(1), 3.0) is False   # a late, older status


def test_a_switch_starts_the_new_law_from_the_last_command():
    starts = []

    def build():
        law = make_controller('debc', PERIOD)
        reset = law.reset

        def recorded(t, x, ref, u_prev=None):
            starts.append((t, u_prev))
            reset(t, x, ref, u_prev=u_prev)
        law.reset = recorded
        return law
    ctl = ControllerLoop(RATE, True, build)
    ctl.on_reference(rows(*range(5)), 0)
    assert ctl.on_state(0, X0, 0.0, 0).started == ''
    second = ctl.on_state(PERIOD_NS, X0, 0.0, 0)
    assert second.started is None
    ctl.switch_due = True
    assert ctl.on_state(2 * PERIOD_NS, X0, 0.0, 0).started == 'debc'
    assert starts == [(0.0, None), (2 * PERIOD, second.u)]


def test_references_are_kept_once_each_in_order():
    ctl, _ = loop(True)
    ctl.on_reference(rows(0, 1, 3, 4), 0)
    ctl.on_reference(rows(1, 2, 3, 5), 0)   # a re-sent window brings 2
    assert [t for t, _ in ctl.references] == [k * PERIOD_NS for k in range(6)]


def test_a_non_finite_input_is_not_published_and_the_state_stays_unanswered():
    ctl, _ = loop(True)
    ctl.on_reference(rows(0, 1), 0)
    result = ctl.on_state(0, (math.nan, 0.0, 1.0, 0.0), 0.0, 0)
    assert isinstance(result, NonFinite) and result.started == '' and result.law == 'smc'
    assert ctl.counts['nonfinite'] == 1 and ctl.last_stamp == -1 and ctl.samples == 0


@pytest.mark.parametrize('lockstep', [True, False])
def test_nothing_is_answered_before_a_state_and_its_reference(lockstep):
    ctl, built = loop(lockstep)
    assert ctl.on_reference(rows(0, 1), 0) is None
    assert ctl.waiting() is None and built == []


def test_a_plant_status_of_an_older_layout_reads_with_nan_for_what_it_lacks():
    old = PlantStatus.from_labelled({'state': 1.0, 'origin': 2.5, 'resets': 0.0})
    assert old.origin == 2.5 and not old.waiting and math.isnan(old.latch_delay)
    ctl, _ = loop(False)
    ctl.on_status(old, 0.0)
    assert ctl.origin() == (2_500_000_000, 'plant status') and ctl.latch_delay_ns is None
