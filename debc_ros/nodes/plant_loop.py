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
The plant's timing and command watchdog as a plain class: no ROS, unit-tested in milliseconds.

:class:`PlantLoop` owns the arm's state x, the step count k (plant time is k / rate, as in
:func:`debc_ros.core.simulator.simulate`) and the command bookkeeping. The node feeds it
commands and ticks and publishes what the calls return; times come in as arguments, so tests
drive it with a fake clock. The timing rules are those of docs/nodes.md:

* lockstep: :meth:`PlantLoop.advance` with the command computed from x_k integrates one step
  over [t_k, t_k+1) and returns x_k+1 (``simulate(delay_steps=0)``);
* realtime: :meth:`PlantLoop.tick` at each grid instant t_k integrates the periods since the
  last tick with the input latched for them, returns the new states, then latches the command
  the controller computed from x_k-1 for the period [t_k, t_k+1) (``simulate(delay_steps=1)``).
  If it has not arrived, the latch waits: :meth:`PlantLoop.on_command` takes it if it comes
  before t_k + latch_delay; after that, or at the next tick if none came, the previous command
  is held for the period instead.

A tick that comes late (the plant's own process stalled) integrates the periods it missed with
the input each would have had: the latched command while it is younger than command_timeout at
the period's start, the timeout action from the first period at which it is older (the trip is
reported as any other). A command the node hands over before such a tick first brings the plant
up to that time, so a stall is never integrated open loop on a command that came after it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from debc_ros.contract import PlantState, PlantStatus
from debc_ros.core.model import check_state, lumped_disturbance, plant_step, PlantStateError
from debc_ros.core.run import Run

__all__ = ['COUNTERS', 'MAX_CATCHUP_SECONDS', 'PlantLoop', 'RESET_GRACE', 'SAFE_INPUT', 'Step',
           'TIMEOUT_ACTIONS', 'Update']

State = tuple[float, float, float, float]
Input = tuple[float, float]

# Zero current: the actuators exert no torque or force; the arm is left to gravity and springs.
SAFE_INPUT: Input = (0.0, 0.0)
TIMEOUT_ACTIONS = ('brake', 'zero')
# Counters of ~/status, in the order of contract.PLANT_STATUS_LABELS.
COUNTERS = ('commands', 'rejected_nonfinite', 'rejected_length', 'watchdog_trips', 'steps',
            'late_ticks', 'missed_steps', 'held_commands', 'saturated_steps', 'contact_steps',
            'resets', 'discarded_after_reset')
# After a reset, commands are discarded for this long (s, wall clock): they answered states of
# the run before it and may still be on their way. The controller waits as long before it
# answers x_0 again (docs/nodes.md).
RESET_GRACE = 0.2
# Realtime: at most this much plant time (s) is integrated at one late tick; older periods are
# dropped (counted as missed_steps) so that a process stopped for long does not burst for
# seconds. A second covers every stall seen on these machines (at most 0.34 s).
MAX_CATCHUP_SECONDS = 1.0


@dataclass(frozen=True)
class Step:
    """One state to publish: its stamp (ns), x and the input applied over the step before it."""

    stamp_ns: int
    x: State
    effort: Input


@dataclass
class Update:
    """What a call asks the node to publish or report."""

    states: list[Step] = field(default_factory=list)
    # Rows (t, w_phi, w_ell): the lumped disturbance at x_k with the input held over step k.
    disturbance: list[tuple[float, float, float]] = field(default_factory=list)
    # New states of the watchdog/fault machine, in order, with a log text each.
    events: list[tuple[PlantState, str]] = field(default_factory=list)
    # status() as each state left within the call stood when it was left (a watchdog trip and
    # its recovery can fall in one call when the plant catches up): published in order, so no
    # state goes unreported.
    passed: list[tuple[float, ...]] = field(default_factory=list)
    # on_command: the command was taken (not discarded after a reset).
    accepted: bool = False


class PlantLoop:
    """Arm state, plant time, latched input and watchdog of the simulated arm."""

    def __init__(self, run: Run, command_timeout: float, hold_until_command: bool = True,
                 end_time: float = 0.0, start_ns: int = 0, with_disturbance: bool = True,
                 timeout_action: str = 'zero', latch_delay_ns: int = 0,
                 recorder_lag: int = 0) -> None:
        """
        Simulate run's arm (plant, disturbance, x_0, limits) at its rate, in its mode.

        The rest are the node's loop settings (docs/nodes.md); the law of run is the
        controller's business.
        """
        check_state(tuple(float(v) for v in run.x0), 0.0)
        if timeout_action not in TIMEOUT_ACTIONS:
            msg = (f'timeout_action must be one of {", ".join(TIMEOUT_ACTIONS)}, got '
                   f'{timeout_action!r}')
            raise ValueError(msg)
        if not run.live:
            msg = 'the plant loop runs a live run: give mode lockstep or realtime'
            raise ValueError(msg)
        self.limits = run.limits
        self.timeout_action = timeout_action
        self.params = run.arm()
        self.disturbance = run.disturbance()
        self.x0: State = tuple(float(v) for v in run.x0)
        rate = float(run.rate)
        lockstep = run.mode == 'lockstep'
        self.rate = rate
        self.dt = 1.0 / rate
        self.period_ns = round(1e9 / rate)
        self.max_catchup = max(1, round(MAX_CATCHUP_SECONDS * rate))
        if not 0 <= latch_delay_ns < self.period_ns:
            msg = f'latch_delay_ns must be in [0, {self.period_ns}), got {latch_delay_ns}'
            raise ValueError(msg)
        self.latch_delay_ns = latch_delay_ns
        self.lockstep = lockstep
        self.command_timeout = command_timeout
        self.hold_until_command = hold_until_command
        self.end_time = end_time
        self.with_disturbance = with_disturbance
        self.counts = dict.fromkeys(COUNTERS, 0)
        # Lockstep paced by a recorder: never more than recorder_lag states (0: no limit) ahead
        # of the states it reports written.
        self.recorder_lag = recorder_lag
        self.recorded = 0
        self._discard_until = float('-inf')
        # Lockstep stamps are plant time; realtime stamps are grid instants of the system clock.
        self.stamp_ns = 0 if lockstep else start_ns
        self._grid_ns = start_ns
        self._restart()

    def _restart(self) -> None:
        """Put the arm at x_0, plant time 0, waiting for a first command."""
        self.state = PlantState.WAITING
        self.x: State = self.x0
        self.k = 0
        self.contact = 0
        self.origin_ns: int | None = 0 if self.lockstep else None
        self.applied: Input = SAFE_INPUT   # input of the step that ended at the current state
        self.latched: Input = SAFE_INPUT   # realtime: input of the step now running
        self.latest: Input | None = None   # newest valid command
        self._fresh = False
        self.last_command = 0.0            # monotonic s of the newest valid command
        self.pending = False               # realtime: the latch waits for a command
        self._deadline = 0.0               # until this monotonic time (s)
        self.queued: Input | None = None   # lockstep: a command waiting for the recorder

    @property
    def braking(self) -> bool:
        return self.state == PlantState.COMMAND_TIMEOUT and self.timeout_action == 'brake'

    def reset(self, now: float = float('-inf')) -> Update:
        """
        Restore x_0 and plant time 0 from any state (a fault included); wait for a command.

        Lockstep stamps restart at 0; realtime stamps keep to the system clock, and the
        origin is set again by the next first command. Commands are discarded for RESET_GRACE s
        after now (monotonic).
        """
        out = Update()
        self.counts['resets'] += 1
        self._discard_until = now + RESET_GRACE
        if self.lockstep:
            self.stamp_ns = 0
        self._restart()
        out.events.append((PlantState.WAITING, 'reset: x_0 restored at plant time 0, waiting '
                           'for the first command'))
        out.states.append(self.current())
        return out

    @property
    def time(self) -> float:
        """Give the current plant time in s: k / rate."""
        return self.k * self.dt

    # Commands and the watchdog.

    def recorder_wrote(self, states: int) -> None:
        """Lockstep: the recorder reports this many states written."""
        self.recorded = states

    def queue(self, u: Input) -> None:
        """Lockstep: keep an accepted command until :meth:`next_step` may apply it."""
        self.queued = u

    def next_step(self) -> Input | None:
        """Lockstep: the queued command, once the recorder has room for the state it makes."""
        if self.queued is None or (
                self.recorder_lag > 0 and
                self.counts['steps'] - self.recorded >= self.recorder_lag):
            return None
        u, self.queued = self.queued, None
        return u

    def reject(self, kind: str) -> None:
        """Count a command refused at the boundary: 'rejected_length' or 'rejected_nonfinite'."""
        self.counts[kind] += 1

    def on_command(self, u: Input, now: float, wall_ns: int | None = None) -> Update:
        """
        Take a valid command at monotonic time now: the newest; it ends a wait or timeout.

        Realtime with wall_ns (system time now): periods that ended before it and were not
        ticked yet are integrated first, without it. Lockstep then applies it with
        :meth:`advance` (the node may first wait for a recorder).
        """
        out = Update()
        if now < self._discard_until:
            self.counts['discarded_after_reset'] += 1
            return out
        if wall_ns is not None and not self.lockstep and \
                wall_ns - self._grid_ns >= 2 * self.period_ns:
            # The tick of a period that ended is overdue: those periods ran without this command.
            out = self.tick(wall_ns, now)
        if self.pending and now > self._deadline:
            self._latch(self._deadline, out)   # too late for the period that began
        out.accepted = True
        self.counts['commands'] += 1
        self.latest = u
        self._fresh = True
        self.last_command = now
        if self.state in (PlantState.STOPPED, PlantState.FINISHED):
            return out
        if self.pending and self.state == PlantState.RUNNING:
            # The command of the period that began at the last grid instant, within its
            # deadline: applied over the whole period, as if it had come before the tick.
            self.pending = False
            self._fresh = False
            self.latched = u
        if self.state == PlantState.WAITING and self.origin_ns is None:
            self.origin_ns = self.stamp_ns
        if self.state != PlantState.RUNNING:
            text = ('valid commands are back: the watchdog fault is cleared'
                    if self.state == PlantState.COMMAND_TIMEOUT
                    else 'first valid command: running')
            self._set(PlantState.RUNNING, text, out)
        return out

    def timed_out(self, now: float) -> bool:
        return self.latest is not None and now - self.last_command > self.command_timeout

    def check_watchdog(self, now: float, out: Update) -> None:
        if self.state == PlantState.RUNNING and self.timed_out(now):
            self.trip(out)

    def trip(self, out: Update) -> None:
        """Enter the command timeout: the timeout action from now on, until the next command."""
        self.counts['watchdog_trips'] += 1
        action = ('zero current and the holding brake' if self.timeout_action == 'brake'
                  else 'zero current (u = [0, 0] A)')
        self._set(PlantState.COMMAND_TIMEOUT,
                  f'no valid command for {self.command_timeout:g} s: {action}', out)

    def _next_input(self, now: float, out: Update) -> Input:
        """Realtime: the input to latch now, tripping the watchdog when commands stopped."""
        self.check_watchdog(now, out)
        if self.state == PlantState.RUNNING:
            if not self._fresh:
                self.counts['held_commands'] += 1
            self._fresh = False
            return self.latest
        return SAFE_INPUT

    def _latch(self, now: float, out: Update, wait_until: float | None = None) -> None:
        """Latch the input of the period starting now, or wait until then for its command."""
        if wait_until is not None and not self._fresh and \
                self.state == PlantState.RUNNING and not self.timed_out(now):
            self.pending = True
            self._deadline = wait_until
            return
        self.pending = False
        self.latched = self._next_input(now, out)

    def _set(self, state: PlantState, text: str, out: Update) -> None:
        if out.events:
            out.passed.append(self.status())
        self.state = state
        out.events.append((state, text))

    # Stepping.

    def _integrate(self, u: Input, out: Update) -> bool:
        t = self.k * self.dt
        applied = self.limits.saturate(u[0], u[1])
        if applied != u:
            self.counts['saturated_steps'] += 1
        if self.with_disturbance:
            w = lumped_disturbance(self.params, self.x, applied[0], applied[1],
                                   *self.disturbance(t))
            out.disturbance.append((t, w[0], w[1]))
        try:
            self.x, self.contact = plant_step(self.params, self.x, applied[0], applied[1], t,
                                              self.dt, self.disturbance, self.limits,
                                              self.braking)
        except PlantStateError as error:
            self._set(PlantState.STOPPED, f'plant stopped: {error}', out)
            return False
        if self.contact:
            self.counts['contact_steps'] += 1
        self.k += 1
        self.applied = applied
        self.counts['steps'] += 1
        return True

    def finished(self) -> bool:
        """Lockstep: plant time has reached end_time (0: never)."""
        return self.end_time > 0.0 and self.k * self.dt >= self.end_time - 0.5 * self.dt

    def advance(self, u: Input, out: Update | None = None) -> Update:
        """Lockstep: one step with u held; returns the new state (or the finish)."""
        out = out if out is not None else Update()
        if self.state in (PlantState.STOPPED, PlantState.FINISHED) or self.finished():
            return out
        if self._integrate(u, out):
            self.stamp_ns += self.period_ns
            out.states.append(Step(self.stamp_ns, self.x, self.applied))
        return out

    def finish(self, out: Update | None = None) -> Update:
        out = out if out is not None else Update()
        if self.state != PlantState.FINISHED:
            self._set(PlantState.FINISHED, f'finished at t={self.time:.6f} s after '
                      f'{self.counts["steps"]} steps', out)
        return out

    def current(self) -> Step:
        return Step(self.stamp_ns, self.x, self.applied)

    def tick(self, wall_ns: int, now: float, ready: bool = True) -> Update:
        """
        Realtime grid tick at system time wall_ns (monotonic now for the watchdog).

        Integrates every period that ended since the last tick (at most max_catchup), then
        latches, or waits until latch_delay_ns past the grid instant for a missing command.
        Each period a late tick missed gets the input latched at its start (in monotonic time,
        now less the system time since it began): the watchdog runs at every one of them.
        ``ready`` False (subscribers missing) keeps a waiting plant silent.
        """
        out = Update()
        grid = wall_ns // self.period_ns * self.period_ns
        due = (grid - self._grid_ns) // self.period_ns
        if due <= 0:
            return out
        if self.state == PlantState.STOPPED:
            # Nothing is integrated or published; the stamps keep to the clock, so that a
            # reset starts again on the grid, without catch-up states.
            self._grid_ns = self.stamp_ns = grid
            return out
        if due > 1:
            self.counts['late_ticks'] += 1
        if self.pending:
            # No command came for the period that began at the last tick: held from its deadline.
            self._latch(min(now, self._deadline), out)
        self._grid_ns = grid
        if self.state == PlantState.WAITING and (self.hold_until_command or not ready):
            # Plant time is frozen: x_0 once, stamped with this grid instant, if anyone listens.
            self.stamp_ns = grid
            if ready:
                out.states.append(self.current())
                self._latch(now, out)
            return out
        if due > self.max_catchup:
            self.counts['missed_steps'] += due - self.max_catchup
            self.stamp_ns += (due - self.max_catchup) * self.period_ns
            due = self.max_catchup
        for i in range(due):
            if self.origin_ns is None:
                self.origin_ns = self.stamp_ns
            if not self._integrate(self.latched, out):
                return out
            self.stamp_ns += self.period_ns
            out.states.append(Step(self.stamp_ns, self.x, self.applied))
            if i < due - 1:
                # A grid instant the stall passed: the latch it would have made then.
                self._latch(now - (wall_ns - self.stamp_ns) / 1e9, out)
            else:
                self._latch(now, out, now + (grid + self.latch_delay_ns - wall_ns) / 1e9
                            if self.latch_delay_ns else None)
        return out

    def status(self) -> PlantStatus:
        """Give the plant's status now."""
        origin = float('nan') if self.origin_ns is None else self.origin_ns / 1e9
        c = self.counts
        return PlantStatus(float(self.state), origin, self.time, *(float(c[k]) for k in COUNTERS),
                           float(self.contact), float(self.braking), self.latch_delay_ns / 1e9)
