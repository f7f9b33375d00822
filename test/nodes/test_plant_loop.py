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

"""The plant's timing and watchdog without ROS: a fake clock drives PlantLoop."""

import math

from debc_ros.contract import PLANT_STATUS_LABELS, PlantState
from debc_ros.core.controllers import make_controller
from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.model import (plant_step, PlantLimits, PlantStateError, TRUE_PARAMETERS,
                                 UNLIMITED)
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.run import Run
from debc_ros.core.simulator import REST_AT_START, simulate
from debc_ros.nodes.plant_loop import (MAX_CATCHUP_SECONDS, PlantLoop, RESET_GRACE, SAFE_INPUT,
                                       Step, Update)
import numpy as np
import pytest

RATE = 1000.0
PERIOD_NS = 1_000_000
START_NS = 1_700_000_000_000_000_000   # a grid instant of the system clock
MAX_CATCHUP = round(MAX_CATCHUP_SECONDS * RATE)


def loop(lockstep: bool, limits: PlantLimits = UNLIMITED, **kwargs) -> PlantLoop:
    settings = {'command_timeout': 0.1, 'hold_until_command': True}
    settings.update(kwargs)
    return PlantLoop(arm(lockstep, limits=limits), start_ns=0 if lockstep else START_NS,
                     **settings)


def arm(lockstep: bool, rate: float = RATE, x0=REST_AT_START, limits=UNLIMITED) -> Run:
    """Describe the paper's disturbed arm, as the plant node describes it."""
    return Run(case='disturbed', plant=TRUE_PARAMETERS, x0=x0, rate=rate, limits=limits,
               mode='lockstep' if lockstep else 'realtime')


def test_lockstep_steps_equal_simulate_without_delay():
    n = 300
    sim = simulate('debc', 'disturbed', duration=n / RATE, rate=RATE, delay_steps=0)
    plant = loop(True)
    states, rows = [plant.current()], []
    for k in range(n):
        out = plant.on_command(tuple(sim.u[k]), now=k * 1e-3)
        plant.advance(tuple(sim.u[k]), out)
        states += out.states
        rows += out.disturbance
    assert [s.stamp_ns for s in states] == [k * PERIOD_NS for k in range(n + 1)]
    np.testing.assert_array_equal(np.array([s.x for s in states]), sim.x)
    np.testing.assert_array_equal(np.array([s.effort for s in states[1:]]), sim.u[:-1])
    # Disturbance row k: plant time t_k and the true w at x_k with u_k held.
    np.testing.assert_array_equal(np.array(rows)[:, 0], sim.t[:-1])
    np.testing.assert_array_equal(np.array(rows)[:, 1:], sim.w[:-1])
    assert plant.counts['steps'] == n and plant.time == n * (1.0 / RATE)


def test_realtime_with_every_command_in_time_is_simulate_with_one_sample_delay():
    n = 300
    sim = simulate('debc', 'disturbed', duration=n / RATE, rate=RATE, delay_steps=1)
    ctl = make_controller('debc', 1.0 / RATE)
    ref = SinusoidReference()
    plant = loop(False)
    # While waiting, time is frozen at x_0; the stamp of the state the first command answers
    # is the origin of plant time.
    out = plant.tick(START_NS + PERIOD_NS + 50_000, now=0.0)
    (first,) = out.states
    assert plant.state == PlantState.WAITING and first.x == REST_AT_START
    ctl.reset(0.0, first.x, ref(0.0))
    x, stamp = first.x, first.stamp_ns
    states = [first]
    for k in range(n):
        u = ctl.update(k * (1.0 / RATE), x, ref(k * (1.0 / RATE)))
        plant.on_command(u, now=k * 1e-3)
        if k == 0:
            assert plant.origin_ns == stamp
        out = plant.tick(stamp + PERIOD_NS + 50_000, now=k * 1e-3 + 5e-4)
        (step,) = out.states
        states.append(step)
        x, stamp = step.x, step.stamp_ns
    np.testing.assert_array_equal(np.array([s.x for s in states]), sim.x)
    np.testing.assert_array_equal(np.array([s.effort for s in states[1:]]), sim.u[:-1])
    offsets = [s.stamp_ns - first.stamp_ns for s in states]
    assert offsets == [k * PERIOD_NS for k in range(n + 1)]
    assert plant.counts['held_commands'] == 0 and plant.counts['late_ticks'] == 0


def _running(plant: PlantLoop) -> int:
    """Start a realtime plant and return the stamp of its newest state."""
    (step,) = plant.tick(START_NS + PERIOD_NS, now=0.0).states
    plant.on_command((1.0, 2.0), now=0.0)
    return step.stamp_ns


def test_stamps_keep_to_the_grid_while_the_plant_waits_for_subscribers():
    plant = loop(False)
    assert not plant.tick(START_NS + 3000 * PERIOD_NS, now=0.0, ready=False).states
    (step,) = plant.tick(START_NS + 3001 * PERIOD_NS + 50_000, now=0.0).states
    assert step.stamp_ns == START_NS + 3001 * PERIOD_NS


def test_a_late_tick_integrates_every_missed_period_and_counts_held_commands():
    plant = loop(False)
    stamp = _running(plant)
    out = plant.tick(stamp + 3 * PERIOD_NS + 10, now=0.001)
    assert [s.stamp_ns for s in out.states] == [stamp + k * PERIOD_NS for k in (1, 2, 3)]
    assert plant.counts['steps'] == 3 and plant.counts['late_ticks'] == 1
    # The first step used the input latched before the first command (safe), the next two
    # the command; no new command came in between, so two latches held the old one.
    assert [s.effort for s in out.states] == [SAFE_INPUT, (1.0, 2.0), (1.0, 2.0)]
    assert plant.counts['held_commands'] == 2
    assert len(out.disturbance) == 3


def test_a_stall_longer_than_the_catch_up_limit_drops_and_counts_periods():
    plant = loop(False, command_timeout=10.0)
    stamp = _running(plant)
    assert plant.max_catchup == MAX_CATCHUP == 1000
    due = MAX_CATCHUP + 25
    out = plant.tick(stamp + due * PERIOD_NS, now=0.001)
    assert len(out.states) == MAX_CATCHUP and plant.counts['missed_steps'] == 25
    assert out.states[-1].stamp_ns == stamp + due * PERIOD_NS
    assert plant.counts['steps'] == MAX_CATCHUP


def _stalled(periods: int = 334, timeout_action: str = 'brake'):
    """Give a plant whose command came at 0 s and whose next tick comes periods later (+50 us)."""
    plant = loop(False, command_timeout=0.1, timeout_action=timeout_action)
    stamp = _running(plant)
    wall = stamp + periods * PERIOD_NS + 50_000
    return plant, stamp, wall, periods * 1e-3 + 50e-6


def test_a_stall_of_the_plant_itself_trips_the_watchdog_where_the_command_aged():
    # A publication that blocked the plant for 334 ms: the periods it missed are integrated
    # with the held command while it is at most 0.1 s old, then with the timeout action.
    plant, stamp, wall, now = _stalled()
    out = plant.tick(wall, now=now)
    assert [e[0] for e in out.events] == [PlantState.COMMAND_TIMEOUT]
    assert plant.counts['watchdog_trips'] == 1 and plant.counts['missed_steps'] == 0
    assert plant.braking and plant.state == PlantState.COMMAND_TIMEOUT
    # State k ends the period [t_k-1, t_k); the period beginning at t_k = k ms (monotonic
    # k ms - 50 us here) gets the command, 0 s old, while k - 0.05 <= 100.
    efforts = [s.effort for s in out.states]
    assert len(efforts) == 334 and efforts[0] == SAFE_INPUT   # latched before the command
    assert efforts[1:101] == [(1.0, 2.0)] * 100
    assert efforts[101:] == [SAFE_INPUT] * 233
    # The first latch took the command fresh; the other 99 held it.
    assert plant.counts['held_commands'] == 99
    # The brake acts from the period after the trip: the velocities fall to what gravity keeps.
    speeds = [abs(s.x[1]) + abs(s.x[3]) for s in out.states[101:]]
    assert speeds[-1] < 0.1 * speeds[0]


def test_the_stalled_periods_take_the_zero_current_action_when_it_is_chosen():
    plant, stamp, wall, now = _stalled(timeout_action='zero')
    out = plant.tick(wall, now=now)
    assert plant.state == PlantState.COMMAND_TIMEOUT and not plant.braking
    assert [s.effort for s in out.states[101:]] == [SAFE_INPUT] * 233
    braked = _stalled()[0]
    braked.tick(wall, now=now)
    assert out.states[-1].x != braked.x   # no holding brake: the arm moved otherwise


def test_a_stall_shorter_than_the_timeout_holds_the_command_and_does_not_trip():
    plant, stamp, wall, now = _stalled(periods=60)
    out = plant.tick(wall, now=now)
    assert plant.state == PlantState.RUNNING and not out.events
    assert [s.effort for s in out.states[1:]] == [(1.0, 2.0)] * 59
    # The time of the stall counts: another 0.05 s without a command trips it.
    k, _ = _tick_until(plant, wall - 50_000, lambda: plant.state != PlantState.RUNNING, 200,
                       start_s=now - 50e-6)
    assert plant.state == PlantState.COMMAND_TIMEOUT and k in (40, 41)


def test_a_command_handed_over_before_the_late_tick_does_not_cover_the_stall():
    # After a stall the executor may run a queued command before the timer: the missed periods
    # are integrated first, as they ran, and the command then ends the timeout.
    plant, stamp, wall, now = _stalled()
    out = plant.on_command((5.0, 6.0), now=now, wall_ns=wall)
    assert [e[0] for e in out.events] == [PlantState.COMMAND_TIMEOUT, PlantState.RUNNING]
    assert len(out.states) == 334 and out.states[-1].effort == SAFE_INPUT
    assert [s.effort for s in out.states[101:]] == [SAFE_INPUT] * 233
    assert plant.counts['watchdog_trips'] == 1 and plant.state == PlantState.RUNNING
    # The timeout began and ended in this call: its status as it stood when it ended is kept
    # for the node to publish before today's, braking, with the trip counted.
    (left,) = out.passed
    left = dict(zip(PLANT_STATUS_LABELS, left))
    assert (left['state'], left['braking'], left['watchdog_trips']) == \
        (float(PlantState.COMMAND_TIMEOUT), 1.0, 1.0)
    assert left['time'] == pytest.approx(334e-3, abs=2e-3)
    assert not plant.tick(wall + 10_000, now=now + 1e-5).passed
    # The tick that follows has nothing left to integrate; the next period applies the command.
    assert not plant.tick(wall + 10_000, now=now + 1e-5).states
    (step,) = plant.tick(wall + PERIOD_NS, now=now + 1e-3).states
    (step,) = plant.tick(wall + 2 * PERIOD_NS, now=now + 2e-3).states
    assert step.effort == (5.0, 6.0)
    # Without an overdue period the command is taken as before, with nothing integrated.
    fresh = loop(False)
    stamp = _running(fresh)
    fresh.tick(stamp + PERIOD_NS + 50_000, now=0.001)
    assert not fresh.on_command((1.0, 1.0), now=0.0015,
                                wall_ns=stamp + PERIOD_NS + 500_000).states


def test_watchdog_applies_the_safe_input_and_the_next_command_resumes():
    plant = loop(False, command_timeout=0.1)
    stamp = _running(plant)
    out = plant.tick(stamp + PERIOD_NS, now=0.05)
    assert plant.state == PlantState.RUNNING and not out.events
    out = plant.tick(stamp + 2 * PERIOD_NS, now=0.1001)
    assert [e[0] for e in out.events] == [PlantState.COMMAND_TIMEOUT]
    assert plant.counts['watchdog_trips'] == 1 and plant.latched == SAFE_INPUT
    out = plant.tick(stamp + 3 * PERIOD_NS, now=0.2)
    assert out.states[-1].effort == SAFE_INPUT
    out = plant.on_command((3.0, 4.0), now=0.21)
    assert [e[0] for e in out.events] == [PlantState.RUNNING]
    plant.tick(stamp + 4 * PERIOD_NS, now=0.211)
    out = plant.tick(stamp + 5 * PERIOD_NS, now=0.212)
    assert out.states[-1].effort == (3.0, 4.0)


def test_a_model_fault_stops_the_plant_and_nothing_more_is_integrated():
    plant = loop(True)
    plant.on_command((0.0, -1e12), now=0.0)
    out = plant.advance((0.0, -1e12))
    assert [e[0] for e in out.events] == [PlantState.STOPPED]
    assert not out.states
    steps = plant.counts['steps']
    assert not plant.advance((0.0, 0.0)).states and plant.counts['steps'] == steps


def test_lockstep_stops_at_end_time():
    plant = loop(True, end_time=0.005)
    for k in range(10):
        plant.advance((0.0, 0.0))
    assert plant.counts['steps'] == 5 and plant.finished()
    assert [e[0] for e in plant.finish().events] == [PlantState.FINISHED]


def test_status_follows_the_contract_labels():
    plant = loop(False)
    values = dict(zip(PLANT_STATUS_LABELS, plant.status()))
    assert values['state'] == PlantState.WAITING and math.isnan(values['origin'])
    stamp = _running(plant)
    plant.reject('rejected_length')
    plant.reject('rejected_nonfinite')
    plant.tick(stamp + PERIOD_NS, now=0.001)
    values = dict(zip(PLANT_STATUS_LABELS, plant.status()))
    # origin: the stamp in s of the system clock, to the microsecond (float resolution).
    assert values['origin'] == pytest.approx(stamp / 1e9, rel=0.0, abs=1e-6)
    assert values == {**values, 'state': PlantState.RUNNING, 'commands': 1.0,
                      'rejected_length': 1.0, 'rejected_nonfinite': 1.0, 'steps': 1.0,
                      'time': 1.0 / RATE}
    assert len(plant.status()) == len(PLANT_STATUS_LABELS) and values['latch_delay'] == 0.0
    # latch_delay: how long the plant waits for a period's command, in s (the controller's
    # deadline for withholding).
    assert loop(False, latch_delay_ns=900_000).status()[-1] == 9e-4


def _late_commands_run(n: int, late: set, latch_delay_ns: int, lost: set = frozenset(),
                       too_late: set = frozenset()):
    """
    Close the realtime loop with debc, ticks 50 us after the grid instants, a 0.5 ms deadline.

    The command of a step in late comes 0.3 ms after the next tick (before the deadline), one in
    too_late 0.7 ms after it (past the deadline), one in lost never. Returns x and the plant.
    """
    ctl = make_controller('debc', 1.0 / RATE)
    ref = SinusoidReference()
    plant = loop(False, latch_delay_ns=latch_delay_ns)
    (first,) = plant.tick(START_NS + PERIOD_NS + 50_000, now=0.0).states
    ctl.reset(0.0, first.x, ref(0.0))
    x, grid = first.x, first.stamp_ns
    xs = [first.x]
    for k in range(n):
        u = ctl.update(k * (1.0 / RATE), x, ref(k * (1.0 / RATE)))
        tick = k * 1e-3 + 1e-3    # monotonic s of the tick that follows the state
        if k not in late | lost | too_late:
            plant.on_command(u, now=tick - 4e-4)
        (step,) = plant.tick(grid + PERIOD_NS + 50_000, now=tick).states
        grid = step.stamp_ns
        if k in late:
            assert plant.pending
            plant.on_command(u, now=tick + 3e-4)
            assert not plant.pending
        elif k in too_late:
            plant.on_command(u, now=tick + 7e-4)
        x = step.x
        xs.append(x)
    return np.array(xs), plant


def test_a_command_within_the_latch_deadline_is_applied_from_the_grid_instant():
    """Late but within latch_delay: the run equals simulate(delay_steps=1) bit for bit."""
    n = 200
    sim = simulate('debc', 'disturbed', duration=n / RATE, rate=RATE, delay_steps=1)
    late = set(range(5, n, 7))
    xs, plant = _late_commands_run(n, late, latch_delay_ns=500_000)
    np.testing.assert_array_equal(xs, sim.x[:n + 1])
    assert plant.counts['held_commands'] == 0 and plant.counts['commands'] == n


def test_without_a_latch_delay_a_late_command_is_held_one_period_more():
    n = 200
    sim = simulate('debc', 'disturbed', duration=n / RATE, rate=RATE, delay_steps=1)
    plant = loop(False)
    (first,) = plant.tick(START_NS + PERIOD_NS + 50_000, now=0.0).states
    ctl = make_controller('debc', 1.0 / RATE)
    ref = SinusoidReference()
    ctl.reset(0.0, first.x, ref(0.0))
    x, grid, xs = first.x, first.stamp_ns, [first.x]
    for k in range(n):
        u = ctl.update(k * 1e-3, x, ref(k * 1e-3))
        if k != 50:
            plant.on_command(u, now=k * 1e-3)
        (step,) = plant.tick(grid + PERIOD_NS + 50_000, now=k * 1e-3 + 1e-3).states
        assert not plant.pending
        if k == 50:
            plant.on_command(u, now=k * 1e-3 + 1.3e-3)
        grid, x = step.stamp_ns, step.x
        xs.append(x)
    xs = np.array(xs)
    assert plant.counts['held_commands'] == 1
    np.testing.assert_array_equal(xs[:52], sim.x[:52])
    assert not np.array_equal(xs[52], sim.x[52])


@pytest.mark.parametrize('kind', ['lost', 'too_late'])
def test_a_command_that_misses_the_deadline_holds_the_previous_one_counted(kind):
    """Two commands in a row miss the deadline: the period is held, counted once each."""
    n = 120
    missing = {40, 41}
    xs, plant = _late_commands_run(n, late=set(), latch_delay_ns=500_000,
                                   **{kind: missing})
    # Lost: both periods hold u(x_39). Too late: the first holds u(x_39); the second takes
    # u(x_40), which came after its own deadline and before the next tick (the newest command).
    assert plant.counts['held_commands'] == (2 if kind == 'lost' else 1)
    assert plant.counts['commands'] == (n - 2 if kind == 'lost' else n)
    sim = simulate('debc', 'disturbed', duration=n / RATE, rate=RATE, delay_steps=1)
    np.testing.assert_array_equal(xs[:42], sim.x[:42])
    assert not np.array_equal(xs[42], sim.x[42])


def _tick_until(plant: PlantLoop, grid: int, done, ticks: int,
                start_s: float = 0.0) -> tuple[int, int]:
    """Tick 50 us after each grid instant after grid (monotonic start_s + k ms) until done()."""
    for k in range(1, ticks):
        grid += PERIOD_NS
        plant.tick(grid + 50_000, now=start_s + k * 1e-3)
        if done():
            break
    return k, grid


def test_the_watchdog_trips_at_the_tick_when_commands_stop():
    plant = loop(False, latch_delay_ns=500_000)
    (first,) = plant.tick(START_NS + PERIOD_NS + 50_000, now=0.0).states
    plant.on_command((1.0, 2.0), now=0.0)
    k, _ = _tick_until(plant, first.stamp_ns, lambda: plant.state != PlantState.RUNNING, 200)
    assert plant.state == PlantState.COMMAND_TIMEOUT and not plant.pending
    assert plant.latched == SAFE_INPUT and k == 101


def test_a_wait_with_no_command_is_settled_as_held_at_the_next_tick():
    plant = loop(False, latch_delay_ns=500_000)
    (first,) = plant.tick(START_NS + PERIOD_NS + 50_000, now=0.0).states
    plant.on_command((1.0, 2.0), now=0.0)
    grid = first.stamp_ns + PERIOD_NS
    plant.tick(grid + 50_000, now=1e-3)
    assert plant.latched == (1.0, 2.0) and not plant.pending
    plant.tick(grid + PERIOD_NS + 50_000, now=2e-3)
    assert plant.pending and plant.counts['held_commands'] == 0
    plant.tick(grid + 2 * PERIOD_NS + 50_000, now=3e-3)
    assert plant.pending and plant.counts['held_commands'] == 1
    assert plant.latched == (1.0, 2.0)


def test_a_latch_delay_of_a_period_or_more_is_refused():
    with pytest.raises(ValueError, match=r'latch_delay_ns must be in \[0, 1000000\)'):
        loop(False, latch_delay_ns=PERIOD_NS)


def test_defaults_hold_a_realtime_plant_at_x0_on_the_clock_from_0():
    plant = PlantLoop(arm(False), 0.1)
    assert plant.rate == RATE and plant.lockstep is False and plant.timeout_action == 'zero'
    assert plant.current() == Step(0, REST_AT_START, SAFE_INPUT)
    # Waiting for the first command: x_0 is held (not integrated), stamped on the grid from 0;
    # a late tick sends it once, at its grid instant.
    out = plant.tick(3 * PERIOD_NS, now=0.0)
    assert [(s.stamp_ns, s.x) for s in out.states] == [(3 * PERIOD_NS, REST_AT_START)]
    assert plant.counts['late_ticks'] == 1 and plant.counts['missed_steps'] == 0
    plant.on_command((1.0, 2.0), now=0.0)
    out = plant.tick(5 * PERIOD_NS, now=0.0)
    assert len(out.disturbance) == 2 and plant.counts['steps'] == 2
    # No end_time: a lockstep plant never finishes.
    plant = PlantLoop(arm(True, 100.0), 0.1)
    for _ in range(150):
        plant.advance(SAFE_INPUT)
    assert plant.counts['steps'] == 150 and not plant.finished()


def test_without_hold_the_realtime_plant_integrates_from_the_first_tick():
    plant = loop(False, hold_until_command=False)
    out = plant.tick(START_NS + 2 * PERIOD_NS, now=0.0)
    assert plant.origin_ns == START_NS
    assert [s.effort for s in out.states] == [SAFE_INPUT, SAFE_INPUT]
    assert out.states[-1].x != REST_AT_START and plant.counts['steps'] == 2
    # The first command keeps the origin the first tick set.
    plant.on_command((1.0, 2.0), now=0.0)
    assert plant.origin_ns == START_NS and plant.state == PlantState.RUNNING


def test_x0_and_timeout_action_are_checked():
    with pytest.raises(PlantStateError, match=r'^arm length ell=0 m <= 0 at t=0\.000000 s'):
        PlantLoop(arm(True, x0=(0.0, 0.0, 0.0, 0.0)), 0.1)
    with pytest.raises(ValueError, match='^timeout_action must be one of brake, zero, got '
                                         "'hold'$"):
        loop(True, timeout_action='hold')


def test_lockstep_stamps_are_plant_time_whatever_start_ns():
    plant = PlantLoop(arm(True, 286.0), 0.1, start_ns=START_NS)
    assert plant.current().stamp_ns == 0
    plant.advance((0.0, 0.0))
    out = plant.advance((0.0, 0.0))
    # The period is 1 / rate rounded to the nanosecond: 1e9 / 286 = 3496503.4965... ns.
    assert out.states[-1].stamp_ns == 2 * 3_496_503
    values = dict(zip(PLANT_STATUS_LABELS, plant.status()))
    assert values['origin'] == 0.0 and values['time'] == 2 * (1.0 / 286.0)


def test_status_starts_with_zero_counters_free_and_not_braking():
    for lockstep in (True, False):
        values = dict(zip(PLANT_STATUS_LABELS, loop(lockstep).status()))
        assert values.pop('state') == PlantState.WAITING
        origin = values.pop('origin')
        assert origin == 0.0 if lockstep else math.isnan(origin)
        assert set(values.values()) == {0.0}


def test_reset_restores_x0_and_lockstep_again_equals_simulate():
    n = 50
    sim = simulate('debc', 'disturbed', duration=n / RATE, rate=RATE, delay_steps=0)
    plant = loop(True, timeout_action='brake')
    for k in range(20):
        plant.advance((5.0, -3.0))
    plant.trip(Update())
    out = plant.reset(now=10.0)
    assert out.events == [(PlantState.WAITING, 'reset: x_0 restored at plant time 0, waiting '
                                               'for the first command')]
    assert out.states == [Step(0, REST_AT_START, SAFE_INPUT)]
    assert plant.state == PlantState.WAITING and not plant.braking
    assert plant.counts['resets'] == 1 and plant.reset(now=10.0).states and \
        plant.counts['resets'] == 2
    # Commands within RESET_GRACE of the reset are discarded and counted, later ones taken.
    assert not plant.on_command((1.0, 1.0), now=10.0).accepted
    assert not plant.on_command((1.0, 1.0), now=10.0 + RESET_GRACE - 1e-6).accepted
    assert plant.counts['discarded_after_reset'] == 2 and plant.counts['commands'] == 0
    states = [plant.current()]
    for k in range(n):
        out = plant.on_command(tuple(sim.u[k]), now=10.0 + RESET_GRACE + k * 1e-3)
        assert out.accepted
        plant.advance(tuple(sim.u[k]), out)
        states += out.states
    assert [s.stamp_ns for s in states] == [k * PERIOD_NS for k in range(n + 1)]
    np.testing.assert_array_equal(np.array([s.x for s in states]), sim.x)
    assert plant.counts['commands'] == n and plant.counts['resets'] == 2


def test_a_realtime_reset_waits_for_a_new_origin():
    plant = loop(False)
    stamp = _running(plant)
    plant.tick(stamp + PERIOD_NS, now=0.001)
    plant.reset(now=1.0)
    assert plant.origin_ns is None and plant.current().stamp_ns == stamp + PERIOD_NS
    plant.tick(stamp + 2 * PERIOD_NS, now=1.5)
    plant.on_command((1.0, 2.0), now=1.5)
    assert plant.origin_ns == stamp + 2 * PERIOD_NS


def test_events_are_logged_with_their_reason():
    plant = loop(False, command_timeout=0.125)
    stamp = _running(plant)
    assert plant.state == PlantState.RUNNING
    fresh = loop(False)
    (first,) = fresh.tick(START_NS + PERIOD_NS, now=0.0).states
    assert fresh.on_command((0.0, 0.0), now=0.0).events == [(PlantState.RUNNING,
                                                            'first valid command: running')]
    # Exactly command_timeout after the last command is not yet a timeout.
    assert not plant.tick(stamp + PERIOD_NS, now=0.125).events
    out = plant.tick(stamp + 2 * PERIOD_NS, now=0.1251)
    assert out.events == [(PlantState.COMMAND_TIMEOUT,
                           'no valid command for 0.125 s: zero current (u = [0, 0] A)')]
    assert plant.on_command((1.0, 2.0), now=0.2).events == [
        (PlantState.RUNNING, 'valid commands are back: the watchdog fault is cleared')]
    plant.tick(stamp + 3 * PERIOD_NS, now=0.2)
    plant.tick(stamp + 4 * PERIOD_NS, now=0.4)
    assert plant.counts['watchdog_trips'] == 2 and plant.counts['commands'] == 2
    braking = loop(True, timeout_action='brake')
    out = Update()
    braking.trip(out)
    assert out.events == [(PlantState.COMMAND_TIMEOUT, 'no valid command for 0.1 s: zero '
                                                       'current and the holding brake')]
    finished = loop(True, end_time=0.002)
    finished.advance((0.0, 0.0))
    finished.advance((0.0, 0.0))
    out = Update()
    assert finished.finish(out) is out
    assert out.events == [(PlantState.FINISHED, 'finished at t=0.002000 s after 2 steps')]
    assert not finished.finish().events


def test_a_model_fault_is_logged_and_a_stopped_realtime_plant_stays_silent():
    plant = loop(False)
    stamp = _running(plant)
    plant.on_command((0.0, -1e12), now=0.0)
    plant.tick(stamp + PERIOD_NS, now=0.001)       # latches the command
    out = plant.tick(stamp + 2 * PERIOD_NS, now=0.002)
    ((state, text),) = out.events
    assert state == PlantState.STOPPED and text.startswith('plant stopped: arm length ell=')
    assert not plant.tick(stamp + 3 * PERIOD_NS, now=0.003).states
    assert plant.state == PlantState.STOPPED


def test_the_brake_damps_every_step_of_a_braking_timeout():
    plant = loop(True, timeout_action='brake')
    plant.on_command((0.0, 0.0), now=0.0)
    for _ in range(10):
        plant.advance((20.0, 30.0))
    plant.trip(Update())
    assert plant.braking and dict(zip(PLANT_STATUS_LABELS, plant.status()))['braking'] == 1.0
    x, t = plant.x, plant.time
    (step,) = plant.advance(SAFE_INPUT).states
    expected, _ = plant_step(TRUE_PARAMETERS, x, 0.0, 0.0, t, 1.0 / RATE,
                             disturbance_case('disturbed'), UNLIMITED, braking=True)
    assert step.x == expected and step.x != plant_step(
        TRUE_PARAMETERS, x, 0.0, 0.0, t, 1.0 / RATE, disturbance_case('disturbed'),
        UNLIMITED)[0]


def test_saturation_and_end_stop_contact_are_counted():
    plant = loop(True, limits=PlantLimits((0.9, 1.5), (400.0, 500.0)))
    plant.on_command((0.0, -1000.0), now=0.0)
    plant.advance((10.0, -20.0))
    assert plant.counts['saturated_steps'] == 0
    steps = []
    for _ in range(40):
        steps += plant.advance((0.0, -1000.0)).states
    # Every step saturated at -500 A; the arm reaches the lower end stop and stays on it.
    assert plant.counts['saturated_steps'] == 40
    assert {s.effort for s in steps} == {(0.0, -500.0)}
    on_stop = [s for s in steps if s.x[2] == 0.9]
    assert len(on_stop) == plant.counts['contact_steps'] >= 2
    assert all(s.x[3] >= 0.0 for s in on_stop)
    assert dict(zip(PLANT_STATUS_LABELS, plant.status()))['contact'] == -1.0


def test_late_ticks_and_dropped_periods_add_up():
    # The monotonic clock follows the system clock; the watchdog brakes the arm after 0.1 s.
    plant = loop(False, timeout_action='brake')
    stamp = origin = _running(plant)

    def tick(wall_ns: int) -> Update:
        return plant.tick(wall_ns, now=(wall_ns - origin) / 1e9)
    tick(stamp + 2 * PERIOD_NS)
    assert plant.counts['late_ticks'] == 1
    tick(stamp + 4 * PERIOD_NS)
    assert plant.counts['late_ticks'] == 2 and plant.counts['missed_steps'] == 0
    # A stall of exactly MAX_CATCHUP periods drops none.
    out = tick(stamp + (4 + MAX_CATCHUP) * PERIOD_NS)
    assert len(out.states) == MAX_CATCHUP and plant.counts['missed_steps'] == 0
    stamp += (4 + MAX_CATCHUP) * PERIOD_NS
    tick(stamp + (MAX_CATCHUP + 3) * PERIOD_NS)
    stamp += (MAX_CATCHUP + 3) * PERIOD_NS
    out = tick(stamp + (MAX_CATCHUP + 4) * PERIOD_NS)
    assert plant.counts['missed_steps'] == 7
    assert out.states[-1].stamp_ns == stamp + (MAX_CATCHUP + 4) * PERIOD_NS


def test_a_tick_at_or_before_the_last_grid_instant_does_nothing():
    plant = loop(False)
    stamp = _running(plant)
    assert not plant.tick(stamp + PERIOD_NS - 1, now=0.0).states
    assert not plant.tick(stamp - 5 * PERIOD_NS, now=0.0).states
    out = plant.tick(stamp + PERIOD_NS, now=0.0)
    assert [s.stamp_ns for s in out.states] == [stamp + PERIOD_NS]


def test_rejected_commands_are_counted_per_kind():
    plant = loop(True)
    for kind in ('rejected_length', 'rejected_length', 'rejected_nonfinite'):
        plant.reject(kind)
    assert plant.counts['rejected_length'] == 2 and plant.counts['rejected_nonfinite'] == 1


def test_lockstep_finishes_at_the_step_nearest_end_time():
    # dt = 1/1024 s is exact in binary, so end_time half-way between two steps is a true tie;
    # it ends at the earlier step.
    for end_steps, steps in ((4.5, 4), (4.6, 5), (4.4, 4)):
        plant = PlantLoop(arm(True, 1024.0), 0.1, end_time=end_steps / 1024.0)
        for _ in range(10):
            plant.advance((0.0, 0.0))
        assert plant.counts['steps'] == steps and plant.finished()


def test_after_a_fault_and_a_reset_the_states_are_back_on_the_grid():
    """A fault stops integration; a reset seconds later sends x_0 once, at the grid instant."""
    plant = loop(False)
    (first,) = plant.tick(START_NS + PERIOD_NS + 50_000, now=0.0).states
    plant.on_command((1e300, 1e300), now=0.0)
    _, grid = _tick_until(plant, first.stamp_ns, lambda: plant.state == PlantState.STOPPED, 50)
    assert plant.state == PlantState.STOPPED
    stopped = dict(plant.counts)
    grid += 3000 * PERIOD_NS    # three seconds stopped
    assert plant.tick(grid + 50_000, now=3.0).states == []
    reset = plant.reset(now=3.0)
    assert reset.states[0].stamp_ns == grid and reset.states[0].x == REST_AT_START
    grid += PERIOD_NS
    out = plant.tick(grid + 50_000, now=3.001)
    assert [(s.stamp_ns, s.x) for s in out.states] == [(grid, REST_AT_START)]
    for name in ('late_ticks', 'missed_steps'):
        assert plant.counts[name] == stopped[name], name
    # The first command after the reset: plant time starts at that state's stamp.
    plant.on_command((1.0, 2.0), now=3.3)
    assert plant.origin_ns == grid
    grid += PERIOD_NS
    (step,) = plant.tick(grid + 50_000, now=3.301).states
    assert step.stamp_ns == grid and plant.time == 1.0 / RATE


def test_a_command_taken_in_the_window_is_not_fresh_for_the_next_period():
    """In time for its window, then the next command lost: that period is held, counted."""
    n = 60
    xs, plant = _late_commands_run(n, late={30}, latch_delay_ns=500_000, lost={31})
    assert plant.counts['held_commands'] == 1 and plant.counts['commands'] == n - 1


def test_a_command_at_the_deadline_itself_is_still_in_time():
    plant = loop(False, latch_delay_ns=500_000)
    (first,) = plant.tick(START_NS + PERIOD_NS + 50_000, now=0.0).states
    plant.on_command((1.0, 2.0), now=0.0)
    grid = first.stamp_ns + PERIOD_NS
    plant.tick(grid + 50_000, now=0.001)          # latches (1, 2); the next one is missing
    plant.tick(grid + PERIOD_NS + 50_000, now=0.002)
    assert plant.pending
    plant.on_command((3.0, 4.0), now=0.002 + 450_000 / 1e9)   # 0.5 ms after the grid instant
    assert not plant.pending and plant.latched == (3.0, 4.0)
    assert plant.counts['held_commands'] == 0


def test_a_second_tick_in_the_same_period_changes_nothing():
    """A timer that fires twice in one period: no state, the wait for the command goes on."""
    plant = loop(False, latch_delay_ns=500_000)
    (first,) = plant.tick(START_NS + PERIOD_NS + 50_000, now=0.0).states
    assert plant.tick(START_NS + PERIOD_NS + 70_000, now=0.0).states == []
    plant.on_command((1.0, 2.0), now=0.0)
    grid = first.stamp_ns + PERIOD_NS
    plant.tick(grid + 50_000, now=0.001)
    plant.tick(grid + PERIOD_NS + 50_000, now=0.002)
    assert plant.pending
    again = plant.tick(grid + PERIOD_NS + 80_000, now=0.00203)
    assert again.states == [] and plant.pending and plant.counts['held_commands'] == 0


def test_lockstep_paced_by_the_recorder_steps_only_when_it_has_room():
    plant = loop(True, recorder_lag=2)
    plant.on_command((1.0, 0.0), 0.0)
    for k in range(2):
        plant.queue((1.0, 0.0))
        u = plant.next_step()
        assert u == (1.0, 0.0)
        plant.advance(u)
    plant.queue((2.0, 0.0))
    # Two states ahead of what the recorder wrote: the command waits.
    assert plant.next_step() is None and plant.queued == (2.0, 0.0)
    plant.recorder_wrote(1)
    assert plant.next_step() == (2.0, 0.0) and plant.queued is None
    assert plant.next_step() is None
    plant.queue((3.0, 0.0))
    plant.reset()
    assert plant.queued is None   # a reset drops what waited
    free = loop(True)
    free.queue((1.0, 0.0))
    assert free.next_step() == (1.0, 0.0)   # recorder_lag 0: never waits
