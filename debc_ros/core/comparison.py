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
Section 5's claims judged again with the ``fair`` presets, next to the reproduction's presets.

``python -m debc_ros.core.comparison --json docs/fair-comparison.json`` prints the tables of
docs/fair-comparison.md from "## Table" on. Two sets of presets: "today" (the reproduction's:
debc tuned, smc paper, adaptive tuned) and "fair" (every law tuned by one procedure,
debc_ros.core.controllers.fair). Each is run on the paper's arm with ``simulate`` and judged by
the reproduction's rules, and on the held-out arms of the tune (same seed and count as the
committed result), where the rules are applied arm by arm: the share of arms on which a claim
holds. The held-out runs of a law at one rate are one batch (both presets, both cases).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from debc_ros.core import tuning
from debc_ros.core.batch import simulate_batch
from debc_ros.core.controllers import fair_compared, REGISTRY
from debc_ros.core.controllers.fair import edge_result, fair_result, tuned_preset_for
from debc_ros.core.markdown import table
from debc_ros.core.reproduction import (CASES, CLAIMS, condition_name, judge, reason_lines,
                                        summarize)
from debc_ros.core.simulator import simulate
import numpy as np

PRESETS = ('today', 'edge', 'fair')
CONDITIONS = ((1000.0, 1), (500.0, 1))


def tuned_for(rate: float) -> str:
    """Name the tuned preset the comparison judges at this rate: the one tuned there."""
    name = tuned_preset_for(rate)
    if name is None:
        msg = f'no tuned preset for {rate:g} Hz: run tune --rate {rate:g} (docs/tuning.md)'
        raise ValueError(msg)
    return name


def preset_gains(law: str, preset: str, rate: float = tuning.RATE) -> dict[str, Any]:
    """
    Give every gain of a law under a preset set of the comparison.

    today: its default preset; edge: the edge-tuned result (fair_edge.json, tuned at 1 kHz);
    fair: the tuned preset of this rate, with its margin.
    """
    cls = REGISTRY[law]
    if preset == 'edge':
        return dict(edge_result()['controllers'][law]['gains'])
    name = cls.default_preset if preset == 'today' else tuned_for(rate)
    return {**{s.name: s.default for s in cls.PARAMETERS}, **cls.PRESETS[name]}


def _paper_arm(laws: tuple[str, ...], duration: float) -> tuple[list, dict]:
    """Simulate every law, preset, case and condition on the paper's arm; judge each set."""
    table, verdicts = [], {}
    for preset in PRESETS:
        for rate, delay in CONDITIONS:
            cond = condition_name(rate, delay)
            results = {}
            for law in laws:
                for case in CASES:
                    r = simulate(law, case, duration=duration, rate=rate, delay_steps=delay,
                                 gains=preset_gains(law, preset, rate),
                                 transient=tuning.TRANSIENT)
                    m = r.metrics.as_dict() if r.metrics is not None and r.failure is None \
                        else None
                    results[(law, case)] = m
                    table.append({'preset': preset, 'condition': cond, 'controller': law,
                                  'case': case, 'failure': r.failure, 'metrics': m})
            verdicts[f'{preset}, {cond}'] = judge(results)
    return table, verdicts


def _held_out(laws: tuple[str, ...], seed: int, count: int, duration: float
              ) -> tuple[list, dict]:
    """Run both presets on the held-out arms; summaries per law and the share where claims hold."""
    plants = tuning.draw_plants(seed, count)
    rows, shares = [], {}
    for rate, delay in CONDITIONS:
        cond = condition_name(rate, delay)
        per_arm: dict[str, list[dict]] = {p: [{} for _ in range(count)] for p in PRESETS}
        for law in laws:
            groups = [(p, c) for p in PRESETS for c in CASES]
            gain_sets = [preset_gains(law, p, rate) for p, _ in groups]
            result = simulate_batch(
                law, {k: np.tile(v, len(groups)) for k, v in plants.items()},
                [c for _, c in groups for _ in range(count)], duration=duration, rate=rate,
                delay_steps=delay, gains=tuning.stack_gains(gain_sets, count),
                transient=tuning.TRANSIENT)
            for g, (preset, case) in enumerate(groups):
                runs = slice(g * count, (g + 1) * count)
                metrics = {k: v[runs] for k, v in result.metrics.items()}
                failed = result.failed[runs]
                rows.append({'preset': preset, 'condition': cond, 'controller': law,
                             'case': case,
                             **tuning.summarize_test_set(metrics, failed)})
                for i in range(count):
                    per_arm[preset][i][(law, case)] = None if failed[i] else \
                        {k: float(v[i]) for k, v in metrics.items()}
        for preset in PRESETS:
            held = dict.fromkeys(CLAIMS, 0)
            for results in per_arm[preset]:
                for v in judge(results):
                    held[v.claim] += v.holds
            shares[f'{preset}, {cond}'] = {claim: n / count for claim, n in held.items()}
    return rows, shares


def run(duration: float = tuning.DURATION) -> dict[str, Any]:
    """Judge the claims with both presets on the paper's arm and on the held-out arms."""
    fair = fair_result()
    seed, count = fair['settings']['test_seed'], fair['settings']['test_plants']
    laws, skipped = fair_compared()
    table, verdicts = _paper_arm(laws, duration)
    rows, shares = _held_out(laws, seed, count, duration)
    summary = {}
    for preset in PRESETS:
        summary[preset] = summarize({k.split(', ', 1)[1]: v for k, v in verdicts.items()
                                     if k.startswith(preset + ',')})
    return {'duration': duration, 'test_seed': seed, 'test_plants': count,
            'skipped': skipped,
            'gains': {law: {f'{p}, {condition_name(r, d)}': preset_gains(law, p, r)
                            for p in PRESETS for r, d in CONDITIONS} for law in laws},
            'tuned_presets': {condition_name(r, d): tuned_for(r) for r, d in CONDITIONS},
            'table': table,
            'verdicts': {c: [v.__dict__ for v in vs] for c, vs in verdicts.items()},
            'summary': summary, 'held_out': rows, 'held_out_shares': shares}


def _pct(value: float | None) -> str:
    return '-' if value is None else f'{value:.0%}'


def _interval(stats: dict, digits: int) -> str:
    if stats['median'] is None:
        return '-'
    return (f'{stats["median"]:.{digits}f} [{stats["p2.5"]:.{digits}f}, '
            f'{stats["p97.5"]:.{digits}f}]')


def markdown(report: dict[str, Any]) -> str:
    """Render the comparison as the tables of docs/fair-comparison.md."""
    conds = [condition_name(r, d) for r, d in CONDITIONS]
    lines = ['### Verdicts', '',
             "On the paper's arm (today / edge / fair), and the share of the "
             f"{report['test_plants']} held-out arms on which the claim holds (today / edge / "
             'fair).',
             '', 'Laws compared: ' + ', '.join(report['gains']) + '; left out: '
             + ('; '.join(f'{n} ({why})' for n, why in report['skipped'].items()) or 'none')
             + '.', '']
    held = {(c, v['claim']): v['holds'] for c, vs in report['verdicts'].items() for v in vs}
    rows = []
    for claim, text in CLAIMS.items():
        cells = []
        for c in conds:
            cells.append(' / '.join('holds' if held[(f'{p}, {c}', claim)] else 'does not hold'
                                    for p in PRESETS))
        for c in conds:
            cells.append(' / '.join(_pct(report['held_out_shares'][f'{p}, {c}'][claim])
                                    for p in PRESETS))
        rows.append([f'({claim}) {text}', *cells])
    lines += table(('claim', *(f"paper's arm, {c}" for c in conds),
                    *(f'held-out arms, {c}' for c in conds)), rows)
    lines += ['']
    lines += table(('claim', *PRESETS),
                   ([f'({claim})', *(report['summary'][p][claim] for p in PRESETS)]
                    for claim in CLAIMS))
    lines += ['', "### The paper's arm", '']
    rows = []
    for row in report['table']:
        m = row['metrics']
        head = [row['preset'], row['condition'], row['controller'], row['case']]
        if m is None:
            rows.append([*head, f'failed: {row["failure"]}'])
            continue
        rows.append([*head, f"{m['rms_error_steady_phi']:.4f}", f"{m['rms_error_steady_ell']:.4f}",
                     f"{m['rms_input_steady_phi']:.1f}", f"{m['rms_input_steady_ell']:.1f}",
                     f"{m['chattering_steady_phi']:.0f}", f"{m['chattering_steady_ell']:.0f}"])
    lines += table(('preset', 'condition', 'controller', 'case', 'RMS e_phi (rad)',
                    'RMS e_ell (m)', 'RMS u1 (A)', 'RMS u2 (A)', 'var u1 (A/s)',
                    'var u2 (A/s)'), rows)
    lines += ['', '### Held-out arms', '',
              f"{report['test_plants']} arms drawn uniformly from ModelBounds (seed "
              f"{report['test_seed']}, the tune's test set). Median [2.5 %, 97.5 %] over the "
              'runs that did not fail; success: no failure and steady RMS error at most '
              '0.05 rad / 0.02 m.', '']
    lines += table(
        ('preset', 'condition', 'controller', 'case', 'success', 'failed', 'RMS e_phi (rad)',
         'RMS e_ell (m)', 'RMS u1 (A)', 'RMS u2 (A)', 'var u1 (A/s)', 'var u2 (A/s)'),
        ([row['preset'], row['condition'], row['controller'], row['case'],
          _pct(row['success_rate']), row['failures'],
          *(_interval(row['metrics'][key], digits) for key, digits in (
              ('rms_error_steady_phi', 4), ('rms_error_steady_ell', 4),
              ('rms_input_steady_phi', 0), ('rms_input_steady_ell', 0),
              ('chattering_steady_phi', 0), ('chattering_steady_ell', 0)))]
         for row in report['held_out']))
    lines += ['', "Why, per preset and condition (paper's arm):", '']
    lines += reason_lines(report['verdicts'])
    return '\n'.join(lines) + '\n'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='comparison', description="Judge section 5's claims with the fair presets.")
    parser.add_argument('--json', help='also write the full report as JSON here')
    args = parser.parse_args(argv)
    report = run()
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(report, f, indent=1)
            f.write('\n')
    sys.stdout.write(markdown(report))
    return 0


if __name__ == '__main__':
    sys.exit(main())
