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
Section 5's claims, measured: a table of metrics and a verdict per claim.

The same verdict rules judge offline simulations (``python -m debc_ros.core.reproduction``) and
the bags of a ROS comparison experiment, so both reports say the same thing for the same numbers.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
import sys
from typing import Mapping

from debc_ros.core.markdown import table
from debc_ros.core.simulator import simulate

# Thresholds of the verdicts, stated once. Errors in rad (phi) and m (ell).
TRACKS_WELL = (0.05, 0.02)      # steady RMS error below the SMC boundary layers phi_b, ell_b
FAILS_FACTOR = 5.0              # "fails": steady RMS error this many times the nominal one
CHATTER_FACTOR = 2.0            # "chatters": input variation per second this many times DEBC's
MARGIN = 0.01                   # "smaller": by more than 1 %

CONDITIONS = ((1000.0, 0), (1000.0, 1), (500.0, 1), (200.0, 1))
RUNS = (('debc', 'tuned'), ('debc', 'paper'), ('adaptive', None), ('smc', None),
        ('computed_torque', None))
CASES = ('nominal', 'disturbed')

Metrics = Mapping[str, float]


@dataclass(frozen=True)
class Verdict:
    """One claim at one condition: 'holds' or 'does not hold', with the numbers that decide."""

    claim: str
    holds: bool
    reason: str
    #: False when a run the claim compares was not made: the claim is then not judged.
    judged: bool = True

    @property
    def text(self) -> str:
        if not self.judged:
            return 'not judged'
        return 'holds' if self.holds else 'does not hold'


CLAIMS = {
    'a': 'adaptive control tracks well in the nominal case and fails under the disturbance',
    'b': 'SMC tracks adequately under the disturbance but its control chatters',
    'c1': 'DEBC gives a smaller tracking error than adaptive and SMC (disturbed case)',
    'c2': 'DEBC gives a smaller control signal than adaptive and SMC (disturbed case)',
    'c3': 'DEBC gives a smoother control signal than adaptive and SMC (disturbed case)',
}


# The runs, (controller, case), each claim compares.
NEEDS = {
    'a': (('adaptive', 'nominal'), ('adaptive', 'disturbed')),
    'b': (('smc', 'disturbed'), ('debc', 'disturbed')),
    **{claim: (('debc', 'disturbed'), ('adaptive', 'disturbed'), ('smc', 'disturbed'))
       for claim in ('c1', 'c2', 'c3')},
}


def _err(m: Metrics | None) -> tuple[float, float]:
    if m is None:
        return float('inf'), float('inf')
    return m['rms_error_steady_phi'], m['rms_error_steady_ell']


def _pair(m: Metrics | None, key: str) -> tuple[float, float]:
    if m is None:
        return float('inf'), float('inf')
    return m[f'{key}_phi'], m[f'{key}_ell']


def judge(results: Mapping[tuple[str, str], Metrics | None]) -> list[Verdict]:
    """
    Apply the claims to metrics keyed by (controller, case); None means the run failed.

    A claim that compares a run missing from results is not judged: a failed run counts as
    infinitely bad, a run that was not made as nothing.
    """
    return [v if all(k in results for k in NEEDS[v.claim]) else
            Verdict(v.claim, False, 'not judged: ' + ', '.join(
                f'{law} {case}' for law, case in NEEDS[v.claim] if (law, case) not in results)
                + ' not run', judged=False)
            for v in _judge_all(results)]


def _judge_all(results: Mapping[tuple[str, str], Metrics | None]) -> list[Verdict]:
    out = []
    an, ad = _err(results.get(('adaptive', 'nominal'))), _err(results.get(('adaptive',
                                                                           'disturbed')))
    well = all(e < t for e, t in zip(an, TRACKS_WELL))
    fails = all(d > FAILS_FACTOR * n for d, n in zip(ad, an))
    out.append(Verdict('a', well and fails,
                       f'nominal steady RMS error {an[0]:.4f} rad / {an[1]:.4f} m '
                       f'({"below" if well else "not below"} {TRACKS_WELL}); disturbed '
                       f'{ad[0]:.4f} rad / {ad[1]:.4f} m '
                       f'({"more" if fails else "less"} than {FAILS_FACTOR:g}x nominal)'))
    smc, debc = results.get(('smc', 'disturbed')), results.get(('debc', 'disturbed'))
    se = _err(smc)
    adequate = all(e < t for e, t in zip(se, TRACKS_WELL))
    sc, dc = _pair(smc, 'chattering_steady'), _pair(debc, 'chattering_steady')
    ratio = max(s / d if d > 0 else float('inf') for s, d in zip(sc, dc))
    chatters = ratio > CHATTER_FACTOR
    out.append(Verdict('b', adequate and chatters,
                       f'steady RMS error {se[0]:.4f} rad / {se[1]:.4f} m '
                       f'({"within" if adequate else "outside"} the boundary layers); input '
                       f'variation {sc[0]:.0f} / {sc[1]:.0f} A/s, {ratio:.2f}x that of DEBC '
                       f'(chatter means > {CHATTER_FACTOR:g}x)'))
    others = [('adaptive', results.get(('adaptive', 'disturbed'))), ('smc', smc)]
    for claim, key, unit in (('c1', 'rms_error_steady', 'rad, m'),
                             ('c2', 'rms_input_steady', 'A'),
                             ('c3', 'chattering_steady', 'A/s')):
        mine = _pair(debc, key)
        parts, ok = [], True
        for name, m in others:
            theirs = _pair(m, key)
            better = all(a < (1.0 - MARGIN) * b for a, b in zip(mine, theirs))
            ok = ok and better
            parts.append(f'{name} {theirs[0]:.4g} / {theirs[1]:.4g}')
        out.append(Verdict(claim, ok, f'DEBC {mine[0]:.4g} / {mine[1]:.4g} ({unit}, phi / ell) '
                                      f'vs {", ".join(parts)}; smaller means by > '
                                      f'{MARGIN:.0%} on both joints'))
    return out


def summarize(per_condition: Mapping[str, list[Verdict]]) -> dict[str, str]:
    """Turn verdicts at several conditions into holds / holds only under ... / does not hold."""
    summary = {}
    for claim in CLAIMS:
        held = [c for c, vs in per_condition.items() for v in vs if v.claim == claim and v.holds]
        if len(held) == len(per_condition):
            summary[claim] = 'holds'
        elif held:
            summary[claim] = 'holds only at ' + ', '.join(held)
        else:
            summary[claim] = 'does not hold'
    return summary


def condition_name(rate: float, delay: int) -> str:
    return f'{rate:g} Hz, delay {delay}'


def run(duration: float = 5.0, conditions=CONDITIONS) -> dict:
    """Simulate every run at every condition; returns metrics, verdicts and the summary."""
    table, verdicts = [], {}
    for rate, delay in conditions:
        cond = condition_name(rate, delay)
        results = {}
        for name, preset in RUNS:
            for case in CASES:
                r = simulate(name, case, duration=duration, rate=rate, delay_steps=delay,
                             preset=preset)
                label = name if preset in (None, 'tuned') else f'{name}[{preset}]'
                m = r.metrics.as_dict() if r.metrics is not None and r.failure is None else None
                if preset in (None, 'tuned'):
                    results[(name, case)] = m
                table.append({'condition': cond, 'controller': label, 'case': case,
                              'failure': r.failure, 'metrics': m})
        verdicts[cond] = judge(results)
    return {'duration': duration, 'table': table,
            'verdicts': {c: [v.__dict__ for v in vs] for c, vs in verdicts.items()},
            'summary': summarize(verdicts)}


def markdown(report: dict) -> str:
    """Render the reproduction as the tables of docs/reproduction.md."""
    rows = []
    for row in report['table']:
        m = row['metrics']
        head = [row['condition'], row['controller'], row['case']]
        if m is None:
            rows.append([*head, f"failed: {row['failure']}"])
            continue
        rows.append([*head, f"{m['rms_error_steady_phi']:.4f}", f"{m['rms_error_steady_ell']:.4f}",
                     f"{m['max_error_steady_phi']:.4f}", f"{m['max_error_steady_ell']:.4f}",
                     f"{m['rms_input_steady_phi']:.1f}", f"{m['rms_input_steady_ell']:.1f}",
                     f"{m['chattering_steady_phi']:.0f}", f"{m['chattering_steady_ell']:.0f}"])
    lines = table(('condition', 'controller', 'case', 'RMS e_phi (rad)', 'RMS e_ell (m)',
                   'max e_phi', 'max e_ell', 'RMS u1 (A)', 'RMS u2 (A)', 'var u1 (A/s)',
                   'var u2 (A/s)'), rows)
    lines += ['']
    lines += table(('claim', 'verdict'), ([f'({claim}) {text}', report['summary'][claim]]
                                          for claim, text in CLAIMS.items()))
    lines += ['', 'Why, per condition:', '']
    lines += reason_lines(report['verdicts'])
    return '\n'.join(lines) + '\n'


def reason_lines(verdicts: Mapping[str, list[dict]]) -> list[str]:
    """One markdown item per verdict, condition by condition, with its reason."""
    return [f"- {cond}, ({v['claim']}): {'holds' if v['holds'] else 'does not hold'}"
            f" - {v['reason']}" for cond, vs in verdicts.items() for v in vs]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='reproduction', description='Reproduce section 5 offline and judge its claims.')
    parser.add_argument('--duration', type=float, default=5.0, help='seconds per run')
    parser.add_argument('--json', help='also write the full report as JSON here')
    args = parser.parse_args(argv)
    report = run(args.duration)
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(report, f, indent=1)
    sys.stdout.write(markdown(report))
    return 0


if __name__ == '__main__':
    sys.exit(main())
