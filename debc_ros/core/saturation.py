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
Saturation case: every law at stated effort limits, with and without its anti-windup.

``python -m debc_ros.core.saturation`` prints the comparison as JSON (``--markdown``: the table of
docs/derivation.md, "Saturation and anti-windup"). Every run starts from rest, where the tracking
laws command far more than the drives give (DEBC about 4600 A on u1 at t = 0), so the start-up
saturates; the figures say how each law comes out of it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from debc_ros.core.controllers import REGISTRY
from debc_ros.core.markdown import table
from debc_ros.core.model import DEFAULT_EFFORT_LIMITS, PlantLimits, UNLIMITED
from debc_ros.core.reproduction import TRACKS_WELL
from debc_ros.core.simulator import SimResult, simulate
import numpy as np

#: The limit settings compared: the paper's unlimited arm, the default drives, and drives below
#: the steady need of the disturbed case (about 240 A and 315 A), which saturate throughout.
SETTINGS = (
    ('unlimited', UNLIMITED),
    ('default', PlantLimits()),
    ('tight', PlantLimits(effort=(200.0, 250.0))),
)


def has_anti_windup(name: str) -> bool:
    """Return whether the law has an ``anti_windup`` switch (a law with integral state)."""
    return any(spec.name == 'anti_windup' for spec in REGISTRY[name].PARAMETERS)


def recovery_time(result: SimResult, band: tuple[float, float] = TRACKS_WELL) -> float | None:
    """
    Return the time (s) from which both errors stay inside band (rad, m) to the end of the run.

    None: the run failed or ends outside the band (tracking never re-acquired).
    """
    if result.failure is not None or len(result.t) == 0:
        return None
    return settled_from(result.t, result.x[:, [0, 2]] - result.q_d, band)


def settled_from(t: np.ndarray, error: np.ndarray,
                 band: tuple[float, float] = TRACKS_WELL) -> float | None:
    """Return the first time (s) after which |error| (N, 2) stays inside band; None if never."""
    outside = np.flatnonzero(np.any(np.abs(error) > np.asarray(band), axis=1))
    if not len(outside):
        return 0.0
    last = int(outside[-1])
    if last == len(t) - 1:
        return None
    return float(t[last + 1])


def time_at_limit(u: np.ndarray, effort: tuple[float, float] | None,
                  period: float) -> list[float]:
    """Return the time (s) each input (N, 2) spent at its limit; zeros without limits."""
    if effort is None or not len(u):
        return [0.0, 0.0]
    at_limit = np.abs(u) >= np.asarray(effort) * (1.0 - 1e-12)
    return (at_limit.sum(axis=0) * period).tolist()


def summarize(result: SimResult, limits: PlantLimits, transient: float = 1.0) -> dict[str, Any]:
    """Return the figures of one run: errors, inputs, time at the limit, recovery, estimates."""
    period = float(result.t[1] - result.t[0]) if len(result.t) > 1 else float('nan')
    u = np.abs(result.u)
    err = np.abs(result.x[:, [0, 2]] - result.q_d)
    out: dict[str, Any] = {'failure': result.failure}
    m = result.metrics
    out['rms_error_steady'] = list(m.rms_error_steady) if m is not None else None
    out['max_error'] = err.max(axis=0).tolist() if len(err) else None
    out['peak_input'] = u.max(axis=0).tolist() if len(u) else None
    out['time_saturated'] = time_at_limit(u, limits.effort, period)
    out['recovery_time'] = recovery_time(result)
    # The law's internal estimates (DEBC: w_hat; adaptive: theta_hat): their peak after the
    # start-up transient shows a wound-up state, their final value a drifted one.
    steady = np.abs(result.diagnostics[result.t >= transient])
    labels = result.diagnostic_labels
    out['steady_peak_diagnostics'] = ({label: float(steady[:, k].max())
                                       for k, label in enumerate(labels)} if len(steady) else {})
    out['final_diagnostics'] = ({label: float(result.diagnostics[-1, k])
                                 for k, label in enumerate(labels)} if len(steady) else {})
    return out


def compare(duration: float = 5.0, rate: float = 1000.0, delay_steps: int = 1,
            case: str = 'disturbed', laws=None, settings=SETTINGS) -> dict[str, Any]:
    """Run every law (default: all registered) at every limit, with and without anti-windup."""
    rows = []
    for name in laws or tuple(REGISTRY):
        for label, limits in settings:
            modes = (True, False) if limits.effort is not None and has_anti_windup(name) \
                else (True,)
            for anti_windup in modes:
                gains = {'anti_windup': anti_windup} if has_anti_windup(name) else {}
                r = simulate(name, case, duration=duration, rate=rate, delay_steps=delay_steps,
                             gains=gains, limits=limits)
                row = {'controller': name, 'limits': label, 'ell_limits': limits.ell,
                       'effort_limits': limits.effort,
                       'anti_windup': anti_windup if has_anti_windup(name) else None}
                row.update(summarize(r, limits))
                rows.append(row)
    return {'case': case, 'duration': duration, 'rate': rate, 'delay_steps': delay_steps,
            'recovery_band': list(TRACKS_WELL), 'default_effort_limits':
            list(DEFAULT_EFFORT_LIMITS), 'rows': rows}


def _fmt(pair, digits: int) -> str:
    if pair is None:
        return '-'
    return ' / '.join(f'{v:.{digits}f}' if math.isfinite(v) else str(v) for v in pair)


def markdown(report: dict[str, Any]) -> str:
    """Render the comparison as a markdown table."""
    rows = []
    for row in report['rows']:
        limits = 'none' if row['effort_limits'] is None else \
            f"{row['effort_limits'][0]:g} / {row['effort_limits'][1]:g}"
        aw = {None: 'n/a', True: 'on', False: 'off'}[row['anti_windup']]
        if row['effort_limits'] is None and row['anti_windup'] is not None:
            aw = 'inactive'
        rec = row['recovery_time']
        recovery = 'never' if rec is None else f'{rec:.3f}'
        if row['failure']:
            recovery = 'failed: ' + row['failure'].split(':')[0]
        diag = ', '.join([f'steady peak abs {k} {v:.3g}'
                          for k, v in row['steady_peak_diagnostics'].items()
                          if k.startswith('w_hat')]
                         + [f'final {k} {v:.3f}' for k, v in row['final_diagnostics'].items()
                            if k in ('alpha_m_hat', 'k_m_hat')])
        rows.append([row['controller'], limits, aw, _fmt(row['rms_error_steady'], 4),
                     _fmt(row['max_error'], 3), _fmt(row['peak_input'], 0),
                     _fmt(row['time_saturated'], 3), recovery, diag or '-'])
    lines = table(('controller', 'effort limits (A)', 'anti-windup', 'steady RMS e (rad / m)',
                   'max e (rad / m)', 'peak abs u (A)', 'time saturated (s)', 'recovery (s)',
                   'estimates'), rows)
    return '\n'.join(lines) + '\n'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='saturation',
        description='Every law at effort limits, with and without its anti-windup (JSON).')
    parser.add_argument('--duration', type=float, default=5.0, help='seconds per run')
    parser.add_argument('--rate', type=float, default=1000.0, help='control rate (Hz)')
    parser.add_argument('--delay-steps', type=int, default=1, help='samples of loop delay')
    parser.add_argument('--case', default='disturbed', choices=('nominal', 'disturbed'))
    parser.add_argument('--markdown', action='store_true', help='print the table instead')
    args = parser.parse_args(argv)
    report = compare(args.duration, args.rate, args.delay_steps, args.case)
    if args.markdown:
        sys.stdout.write(markdown(report))
    else:
        json.dump(report, sys.stdout, indent=1)
        sys.stdout.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
