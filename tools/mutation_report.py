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
Summarize a mutmut run: kill rate per module and the surviving mutants with their diffs.

Mutants listed as equivalent in docs/mutation-results.md (table rows that start with a mutant
name in backquotes) are left out of the rate and listed apart. So are mutants of lines that match
setup.cfg's do_not_mutate_patterns: mutmut generates none for such lines, but keeps the ones
it generated before a pattern was added. Usage, from the package root after `mutmut run`:
``python tools/mutation_report.py [-o runs/mutation/report.txt]``.

A full run takes hours on two cores; ``--sample N [--seed S] MODULE...`` prints a seeded random
sample of N mutants of each module (after a first ``mutmut run`` has generated them), to run
with ``make mutation MUTANTS="..."`` and read as an estimate of each module's kill rate.
"""

import argparse
from collections import Counter, defaultdict
from configparser import ConfigParser
import os
from pathlib import Path
import random
import re
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
KILLED = ('killed', 'timeout')
LEFT_OUT = ('equivalent', 'presentation', 'not checked')
LINE = re.compile(r'^\s*(\S+): (.+)$')
EQUIVALENT = re.compile(r'^\| `(debc_ros\.[^`]+)` \|')


def _diff(name: str) -> str:
    os.chdir(ROOT)  # mutmut reads its configuration from the working directory
    from mutmut.mutation.diff_apply import get_diff_for_mutant
    return get_diff_for_mutant(name)


def statuses() -> dict[str, str]:
    """Return {mutant name: status} for every mutant mutmut generated."""
    mutmut = Path(sys.executable).with_name('mutmut')
    out = subprocess.run([str(mutmut), 'results', '--all', 'true'], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    return {m[1]: m[2].strip() for m in map(LINE.match, out.splitlines()) if m}


def equivalent_mutants(doc: Path = ROOT / 'docs' / 'mutation-results.md') -> set[str]:
    """Return the mutant names docs/mutation-results.md lists as equivalent."""
    text = doc.read_text(encoding='utf-8') if doc.exists() else ''
    return {m[1] for m in map(EQUIVALENT.match, text.splitlines()) if m}


def module_of(name: str) -> str:
    """Return the module part of a mutant name such as debc_ros.core.metrics.x_f__mutmut_3."""
    return re.split(r'\.x[_ǁ]', name, maxsplit=1)[0]


def presentation_mutants(names: list[str]) -> set[str]:
    """Return the mutants that change a line matching setup.cfg's do_not_mutate_patterns."""
    config = ConfigParser()
    config.read(ROOT / 'setup.cfg')
    patterns = [re.compile(p) for p in
                config.get('mutmut', 'do_not_mutate_patterns', fallback='').splitlines() if p]
    out = set()
    for name in names:
        source = ROOT / (module_of(name).replace('.', '/') + '.py')
        if not source.is_file() or not any(p.search(source.read_text()) for p in patterns):
            continue
        removed = [line[1:] for line in _diff(name).splitlines()
                   if line.startswith('-') and not line.startswith('---')]
        if any(p.search(line) for p in patterns for line in removed):
            out.add(name)
    return out


def classify(results: dict[str, str]) -> dict[str, str]:
    """Return {mutant: outcome}, equivalent and presentation mutants marked as such."""
    equivalent = equivalent_mutants()
    presentation = presentation_mutants(sorted(results))
    return {name: 'equivalent' if name in equivalent else
            'presentation' if name in presentation else status
            for name, status in results.items()}


def _row(module: str, c: Counter) -> str:
    killed = sum(c[k] for k in KILLED)
    checked = sum(v for k, v in c.items() if k not in LEFT_OUT)
    rate = f'{100.0 * killed / checked:.1f} %' if checked else '-'
    return (f'{module:42s}{killed:7d}{checked - killed:9d}{c["equivalent"]:11d}'
            f'{c["presentation"]:13d}{c["not checked"]:12d}{rate:>10s}')


def summary(outcomes: dict[str, str]) -> str:
    """Return the table of outcomes per module and in total."""
    per_module: dict[str, Counter] = defaultdict(Counter)
    for name, outcome in outcomes.items():
        per_module[module_of(name)][outcome] += 1
    lines = [f'{"module":42s} killed survived equivalent presentation not checked kill rate']
    total = Counter()
    for module in sorted(per_module):
        total.update(per_module[module])
        lines.append(_row(module, per_module[module]))
    lines.append(_row('all', total))
    other = sorted(set(total) - {*KILLED, 'survived', *LEFT_OUT})
    if other:
        lines.append('of the survivors: ' + ', '.join(f'{total[k]} {k}' for k in other))
    return '\n'.join(lines)


def sample(names: list[str], per_module: int, seed: int) -> list[str]:
    """Return per_module mutants of each module, drawn at random but the same for one seed."""
    rng = random.Random(seed)
    by_module: dict[str, list[str]] = defaultdict(list)
    for name in sorted(names):
        by_module[module_of(name)].append(name)
    return sorted(name for module in sorted(by_module)
                  for name in rng.sample(by_module[module],
                                         min(per_module, len(by_module[module]))))


def main(argv: list[str] | None = None) -> int:
    """Write the report file and print its summary table, or print a sample of mutants."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('-o', '--output', default='runs/mutation/report.txt')
    parser.add_argument('--sample', type=int, metavar='N',
                        help='print N mutants of each module instead of reporting')
    parser.add_argument('--seed', type=int, default=2026)
    parser.add_argument('modules', nargs='*', help='with --sample: the modules to draw from')
    options = parser.parse_args(argv)
    if options.sample is not None:
        equivalent = equivalent_mutants()
        names = [n for n in statuses() if n not in equivalent and
                 (not options.modules or module_of(n) in options.modules)]
        if not names:
            print('no mutants to draw from: `make mutation MUTANTS=...` generates them first '
                  '(docs/testing.md)', file=sys.stderr)
            return 2
        print('\n'.join(sample(names, options.sample, options.seed)))
        return 0
    outcomes = classify(statuses())
    text = summary(outcomes)
    survivors = sorted(n for n, o in outcomes.items() if o not in (*KILLED, *LEFT_OUT))
    parts = [text, '', f'{len(survivors)} surviving mutants (not killed, not listed as '
             'equivalent in docs/mutation-results.md):', '']
    for name in survivors:
        parts += [f'## {name} ({outcomes[name]})', _diff(name).strip(), '']
    output = ROOT / options.output
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text('\n'.join(parts) + '\n', encoding='utf-8')
    print(text)
    print(f'{len(survivors)} surviving mutants; details in {output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
