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
The controller's sample rules as a plain class: no ROS, unit-tested with a fake clock.

:class:`ControllerLoop` pairs each state x_k with the reference for the same plant time and runs
the active law, u_k = law.update(t_k, x_k, ref(t_k)), as soon as both are there. The node feeds
it states, reference rows and the plant's status, and publishes what the calls return; times
come in as arguments. The rules are those of docs/nodes.md:

* lockstep: plant time is the state's stamp (``simulate(delay_steps=0)``). A state whose stamp
  is not newer than the last one answered (the plant re-sending x_0) is not answered again;
  still re-sent LOST_AFTER s after its command went out, the command is sent again.
* realtime: plant time is the stamp less the plant's origin (its status; before it is known,
  the first answered state is plant time 0), snapped to the sample grid (a robot whose stamps
  jitter by under half a period keeps one command per state). A state not newer than the last
  one answered is stale; a newer state that comes before the reference of the one waiting
  replaces it (skipped). A state whose command the plant no longer waits for (``latch_delay``
  after the next grid instant) is withheld: the law does not run for it.

The law is switched at the next sample: built anew and started with ``reset(t, x, ref,
u_prev=last command)``. A plant reset restarts it at plant time 0, after RESET_GRACE s.
"""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass
import math
from typing import Callable, Iterable, NamedTuple

from debc_ros.contract import PlantStatus, sample_time
from debc_ros.core.controllers import Controller
from debc_ros.core.reference import ReferenceSample

from .plant_loop import RESET_GRACE

__all__ = ['COUNTERS', 'ControllerLoop', 'LOST_AFTER', 'NonFinite', 'REFERENCE_BUFFER', 'RESEND',
           'Sample', 'StateSample']

State = tuple[float, float, float, float]
# Counters of the loop, in the order the node reports them.
COUNTERS = ('overruns', 'stale_states', 'skipped', 'nonfinite', 'withheld', 'resent')
# At most this many future references are buffered for matching by stamp.
REFERENCE_BUFFER = 100_000
# Lockstep: a state the plant still re-sends this long (s) after its command went out did not
# get the command.
LOST_AFTER = 1.0
# on_state's answer when the last command must go out again (lockstep).
RESEND = 'resend'


class StateSample(NamedTuple):
    """A state waiting to be answered."""

    t_ns: int           # plant time of the state
    x: State
    received: float     # s, the node's monotonic clock at arrival
    arrival: float      # realtime: s of system time from the state's stamp to its arrival
    stamp: int          # header stamp (ns)


@dataclass(frozen=True)
class Sample:
    """The law ran for a state: the command to publish, and what the node reports of it."""

    state: StateSample
    t: float
    ref_ns: int                   # plant time (ns) of the reference used
    ref: ReferenceSample
    u: tuple[float, float]
    #: The law was started at this sample: the name of the one it replaced ('' for none).
    started: str | None = None
    #: Realtime without the plant's origin: this first answered state is plant time 0.
    sets_origin: bool = False


@dataclass(frozen=True)
class NonFinite:
    """The law returned a non-finite input: nothing is published."""

    law: str
    u: tuple[float, float]
    started: str | None = None


class ControllerLoop:
    """States, references, the active law and the counters of one controller."""

    def __init__(self, rate: float, lockstep: bool, build: Callable[[], Controller]) -> None:
        # The sample grid in ns, and the period as simulate() takes it (1 / rate, which is not
        # period_ns / 1e9 at every rate): sample k is at k * period, to the last bit.
        self.period_ns = round(1e9 / rate)
        self.period = 1.0 / rate
        self.lockstep = lockstep
        #: Builds the law that controller_type names, from its current parameters.
        self.build = build
        self.law: Controller | None = None
        self.switch_due = True
        self.last_u: tuple[float, float] | None = None
        self.last_stamp = -1          # plant time (ns) of the last state answered
        self.state: StateSample | None = None
        self.first_stamp = 0          # realtime: stamp of the first state answered
        self.references: deque = deque(maxlen=REFERENCE_BUFFER)  # (plant ns, sample), increasing
        self.older = None             # newest reference dropped from the buffer as too old
        self.tolerance_ns = self.period_ns // 4
        self.counts = dict.fromkeys(COUNTERS, 0)
        self.samples = 0
        # Lockstep: when the last command went out (s).
        self.sent_at: float | None = None
        # Realtime: ns after a grid instant until which the plant waits for that period's
        # command (its status' latch_delay); None: not known, every command is sent.
        self.latch_delay_ns: int | None = None
        self.origin_ns: int | None = 0 if lockstep else None
        self.resets: int | None = None   # the plant's reset count, from its status
        self.answer_after = -math.inf

    # The plant.

    def on_status(self, status: PlantStatus, now: float) -> bool:
        """Follow the plant's status (now: s); True if the plant was reset."""
        resets = int(status.resets) if math.isfinite(status.resets) else 0
        reset = self.resets is not None and resets > self.resets
        if reset:
            # Counted, so a status sent before the reset and arriving late changes nothing.
            self.last_stamp = -1
            self.last_u = None         # a fresh start, not a bumpless one
            self.sent_at = None
            # The plant discards commands for RESET_GRACE s: answer x_0 after that.
            self.answer_after = now + RESET_GRACE
            self.switch_due = self.law is not None
            self.state = None
        self.resets = resets
        if not self.lockstep:
            latch, origin = status.latch_delay, status.origin
            self.latch_delay_ns = round(latch * 1e9) if math.isfinite(latch) else None
            self.origin_ns = None if status.waiting or not math.isfinite(origin) else \
                round(origin * 1e9 / self.period_ns) * self.period_ns
        return reset

    def origin(self) -> tuple[int | None, str]:
        """Return the origin of plant time in use (stamp ns) and where it came from."""
        if self.origin_ns is not None:
            return self.origin_ns, 'plant status'
        if self.last_stamp >= 0 and not self.lockstep:
            return self.first_stamp, 'first answered state'
        return None, 'none'

    # Inputs.

    def on_state(self, stamp: int, x: State, received: float,
                 now_ns: int) -> Sample | NonFinite | str | None:
        """
        Take a state (header stamp ns; received: s; now_ns: system time).

        Returns the sample to publish, RESEND (lockstep: the last command again), or None.
        """
        if received < self.answer_after:
            return None
        if self.lockstep:
            self.state = StateSample(stamp, x, received, 0.0, stamp)
            if stamp > self.last_stamp:
                return self._try_sample(now_ns)
            if stamp == self.last_stamp and self.sent_at is not None and \
                    received - self.sent_at >= LOST_AFTER:
                # x_0 answered before the plant's subscription had matched: the same bytes
                # again, not a second step of the law.
                self.counts['resent'] += 1
                self.sent_at = received
                return RESEND
            return None
        arrival = (now_ns - stamp) / 1e9
        if self.origin_ns is None:
            # The plant waits at plant time 0 until the first command; if the first command
            # is out, it answered this stamp: the plant's origin.
            t_ns = 0 if self.last_stamp < 0 else stamp - self.first_stamp
        else:
            t_ns = stamp - self.origin_ns
        t_ns = (t_ns + self.period_ns // 2) // self.period_ns * self.period_ns
        if t_ns <= self.last_stamp:
            self.counts['stale_states'] += 1
            return None
        if self.state is not None and self.state.t_ns > self.last_stamp:
            self.counts['skipped'] += 1   # a newer state came before its reference
        self.state = StateSample(t_ns, x, received, arrival, stamp)
        return self._try_sample(now_ns)

    def on_reference(self, rows: Iterable[tuple[int, ReferenceSample]],
                     now_ns: int) -> Sample | NonFinite | None:
        """Take reference rows (plant time ns, sample); the waiting state may now be answered."""
        refs, tolerance = self.references, self.tolerance_ns
        for stamp, sample in rows:
            if not refs or stamp > refs[-1][0] + tolerance:
                refs.append((stamp, sample))
            elif self.last_stamp < 0 or stamp > self.last_stamp + tolerance:
                # A re-sent window (start-up) may bring samples that the first one lost while
                # the endpoints were still matching: keep each instant once, in order.
                stamps = [r[0] for r in refs]
                i = bisect.bisect_left(stamps, stamp - tolerance)
                if i == len(stamps) or stamps[i] > stamp + tolerance:
                    refs.insert(i, (stamp, sample))
        return self._try_sample(now_ns)

    def published(self, at: float) -> None:
        """Lockstep: the command of the last sample went out at this time (s)."""
        self.sent_at = at

    def waiting(self) -> StateSample | None:
        """Return the state that waits for its reference, if one does."""
        if self.state is None or self.state.t_ns <= self.last_stamp:
            return None
        return self.state

    # Samples.

    def _reference_for(self, stamp: int) -> tuple[int, ReferenceSample] | None:
        """Find the reference for plant time stamp (ns); older ones are dropped on the way."""
        refs, tolerance = self.references, self.tolerance_ns
        while refs and refs[0][0] < stamp - tolerance:
            self.older = refs.popleft()
        if refs and refs[0][0] <= stamp + tolerance:
            return refs[0]
        return None

    def _try_sample(self, now_ns: int) -> Sample | NonFinite | None:
        state = self.waiting()
        if state is None:
            return None
        ref = self._reference_for(state.t_ns)
        if ref is None:
            return None
        if self._too_late(state.stamp, now_ns):
            # Its command would come after the plant stopped waiting for it. The law does not
            # run for it either: a controller working through a backlog (a restart, a stall)
            # would otherwise integrate its estimates over samples whose commands never act,
            # and wind up (docs/nodes.md).
            self.counts['withheld'] += 1
            self.last_stamp = state.t_ns
            return None
        t = sample_time(state.t_ns, self.period_ns, self.period)
        started = None
        if self.switch_due:
            started = self.law.name if self.law is not None else ''
            self.law = self.build()
            self.law.reset(t, state.x, ref[1], u_prev=self.last_u)
            self.switch_due = False
        u = self.law.update(t, state.x, ref[1])
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):
            self.counts['nonfinite'] += 1
            return NonFinite(self.law.name, (u[0], u[1]), started)
        sets_origin = not self.lockstep and self.last_stamp < 0 and self.origin_ns is None
        if sets_origin:
            self.first_stamp = state.stamp
        self.last_u = (u[0], u[1])
        self.last_stamp = state.t_ns
        self.samples += 1
        return Sample(state, t, ref[0], ref[1], self.last_u, started, sets_origin)

    def _too_late(self, stamp: int, now_ns: int) -> bool:
        """
        Realtime: the plant has stopped waiting for the command answering the state at stamp.

        It would take that command for a later period, where it is one or more samples old and
        looks on time; withheld, the plant holds its previous command and counts it, and every
        command it does take answers the state before its period (docs/nodes.md).
        """
        if self.lockstep or self.latch_delay_ns is None or self.origin_ns is None:
            return False
        return now_ns > stamp + self.period_ns + self.latch_delay_ns
