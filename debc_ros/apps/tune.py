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
``tune --output DIR``: every law tuned by the same procedure, on a Dask cluster (docs/tuning.md).

The problem (objective, constraints, search spaces) is debc_ros.core.tuning's. The optimiser is
the same for every law: scipy's differential evolution (best1bin, seeded, no polishing) with one
absolute population size and one number of generations, so every law gets the same number of
evaluations. It runs vectorised: each generation's whole population is split into one task per
Dask worker, and a task steps all its candidates on all training arms in one batch. The result
is tested on held-out arms (another seed, the same box) and on the paper's arm, where ``simulate``
with the tuned gains gives the reported numbers exactly. Output: DIR/tuned.json. Ctrl-C stops
after writing the laws already finished, marked partial.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
import sys
import time
from typing import Any, Callable, Sequence

from debc_ros.apps.cli import dask_client, fail, hold_sigint, interrupted, Progress, shut_down
from debc_ros.core import tuning
from debc_ros.core.batch import COEFFICIENTS, simulate_batch
from debc_ros.core.controllers import DEFAULT_BOUNDS, tunable as tunable_laws
from debc_ros.core.simulator import simulate
import numpy as np

__all__ = ['main', 'run_tune', 'TuneSettings']

#: Defaults: measured to finish within 10 minutes on two cores (docs/tuning.md).
POPULATION = 30
GENERATIONS = 40
TRAIN = 16
TEST = 200
SEED = 0
#: The robustness asked of every tuned law (docs/tuning.md, "Margin", says why these).
MARGIN = 0.005
EXTRA_DELAY = 1


class OptionError(ValueError):
    """A command-line option is refused; the message names it and says why."""


class TuneSettings:
    """Validated options of one tune run."""

    def __init__(self, laws: Sequence[str] | None = None, seed: int = SEED,
                 population: int = POPULATION, generations: int = GENERATIONS, train: int = TRAIN,
                 test: int = TEST, effort_limits: Sequence[float] | None = None,
                 rate: float = tuning.RATE, margin: float = MARGIN,
                 extra_delay: int = EXTRA_DELAY) -> None:
        tunable, self.skipped = tunable_laws()
        laws = tunable if laws is None else tuple(laws)
        unknown = [law for law in laws if law not in tunable]
        if unknown or not laws or len(set(laws)) != len(laws):
            untuned = ''.join(f'; {n} is not: {why}' for n, why in self.skipped.items()
                              if n in unknown)
            raise OptionError(f'--controllers: must be distinct names among {", ".join(tunable)}'
                              f', got {",".join(laws)}{untuned}')
        self.default_laws = tunable
        for name, value, least in (('--seed', seed, 0), ('--population', population, 5),
                                   ('--generations', generations, 1), ('--train', train, 1),
                                   ('--test', test, 1)):
            if value < least:
                raise OptionError(f'{name}: must be >= {least}, got {value}')
        if not (math.isfinite(rate) and 1.0 <= rate <= 10000.0):
            raise OptionError(f'--rate: must be in [1, 10000] Hz, got {rate:g}')
        if not (math.isfinite(margin) and 0.0 <= margin < 1.0):
            raise OptionError(f'--margin: must be in [0, 1), got {margin:g}')
        if extra_delay < 0:
            raise OptionError(f'--extra-delay: must be >= 0, got {extra_delay}')
        self.rate, self.margin, self.extra_delay = float(rate), float(margin), int(extra_delay)
        if effort_limits is not None:
            if len(effort_limits) != 2 or not all(math.isfinite(v) and v > 0.0
                                                  for v in effort_limits):
                raise OptionError('--effort-limits: must be two finite values > 0 (A), got '
                                  f'{list(effort_limits)}')
            effort_limits = (float(effort_limits[0]), float(effort_limits[1]))
        self.laws, self.seed, self.population = tuple(laws), seed, population
        self.generations, self.train, self.test = generations, train, test
        self.effort_limits = effort_limits

    def problem(self) -> tuning.TuningProblem:
        """Give the tuning problem these settings pose: its training arms, rate and margin."""
        return tuning.TuningProblem(tuning.draw_plants(self.train_seed, self.train),
                                    tuning.ideal_variation(self.rate), self.effort_limits,
                                    self.rate, self.margin, self.extra_delay)

    @property
    def train_seed(self) -> int:
        return self.seed

    @property
    def test_seed(self) -> int:
        """Seed of the held-out arms: never the training seed."""
        return self.seed + 1

    @property
    def evaluations(self) -> int:
        """Count the candidates costed per law: the start, then one per member and generation."""
        return self.population * (self.generations + 1)

    @property
    def command(self) -> str:
        """Return the command line that repeats this run (options at their defaults left out)."""
        words = ['tune', '--output', 'DIR']
        if set(self.laws) != set(self.default_laws):
            words += ['--controllers', ','.join(self.laws)]
        for option, value, default in (('--seed', self.seed, SEED),
                                       ('--population', self.population, POPULATION),
                                       ('--generations', self.generations, GENERATIONS),
                                       ('--train', self.train, TRAIN),
                                       ('--test', self.test, TEST),
                                       ('--rate', self.rate, tuning.RATE),
                                       ('--margin', self.margin, MARGIN),
                                       ('--extra-delay', self.extra_delay, EXTRA_DELAY)):
            if value != default:
                words += [option, str(value) if isinstance(value, int) else f'{value:g}']
        if self.effort_limits:
            words += ['--effort-limits', *(f'{v:g}' for v in self.effort_limits)]
        return ' '.join(words)

    def as_dict(self) -> dict[str, Any]:
        return {
            'command': self.command, 'controllers': list(self.laws), 'seed': self.seed,
            'train_seed': self.train_seed,
            'test_seed': self.test_seed, 'train_plants': self.train, 'test_plants': self.test,
            'population': self.population, 'generations': self.generations,
            'evaluations_per_law': self.evaluations,
            'optimiser': 'scipy.optimize.differential_evolution, strategy best1bin, mutation '
                         '(0.5, 1), recombination 0.7, tol 0, polish False, vectorized, '
                         'Latin hypercube start with the default preset as first member',
            'case': tuning.CASE, 'rate': self.rate, 'delay_steps': tuning.DELAY_STEPS,
            'margin': self.margin, 'extra_delay': self.extra_delay,
            'checked_delays': list(tuning.checked_delays(self.extra_delay)),
            'duration': tuning.DURATION, 'transient': tuning.TRANSIENT,
            'error_scales': list(tuning.ERROR_SCALES), 'failure_cost': tuning.FAILURE_COST,
            'variation_factor': tuning.VARIATION_FACTOR,
            'effort_limits': list(self.effort_limits) if self.effort_limits else None,
            'bounds': {c: list(getattr(DEFAULT_BOUNDS, c)) for c in COEFFICIENTS},
            'ranges': {law: {k.name: {'low': k.low, 'high': k.high, 'unit': k.unit,
                                      'scale': 'log' if k.log else 'linear'}
                             for k in tuning.space(law).knobs} for law in self.laws},
            'not_tuned': self.skipped,
        }


def evaluate_chunk(problem: tuning.TuningProblem, law: str, candidates: list[dict]
                   ) -> tuning.Evaluation:
    """One Dask task: cost a share of a generation's candidates."""
    return tuning.evaluate(problem, law, candidates)


def held_out_chunk(law: str, gains: dict, plants: dict[str, np.ndarray],
                   rate: float = tuning.RATE) -> dict[str, Any]:
    """One Dask task: the tuned law on a share of the held-out arms."""
    result = simulate_batch(tuning.training_run(law, gains, plants, rate))
    return {'metrics': result.metrics, 'failed': result.failed}


def _split(count: int, parts: int) -> list[np.ndarray]:
    """Split range(count) into at most parts interleaved shares, so unstable ones spread."""
    return [np.arange(start, count, parts) for start in range(min(parts, count))]


def _timed(fn: Callable, *args) -> tuple[Any, float, float]:
    """Run fn on a worker; return its result, CPU and wall time (s) there."""
    cpu, wall = time.process_time(), time.perf_counter()
    out = fn(*args)
    return out, time.process_time() - cpu, time.perf_counter() - wall


class _Engine:
    """Runs one task per share on the cluster; remembers them, so Ctrl-C can cancel them."""

    def __init__(self, client, workers: int) -> None:
        self.client, self.workers = client, workers
        self.pending: list = []
        self.cpu_s = self.task_wall_s = 0.0
        self.tasks = 0

    def run(self, fn: Callable, shares: list[tuple]) -> list:
        from distributed import as_completed
        self.pending = [self.client.submit(_timed, fn, *args, pure=False) for args in shares]
        # Waiting as the sweep does (results through as_completed's thread): Ctrl-C here
        # interrupts a plain wait, never a client round trip.
        results = dict(as_completed(self.pending, with_results=True))
        done = [results[f] for f in self.pending]
        self.pending = []
        self.cpu_s += sum(d[1] for d in done)
        self.task_wall_s += sum(d[2] for d in done)
        self.tasks += len(done)
        return [d[0] for d in done]


def _tune_law(engine: _Engine, problem: tuning.TuningProblem, law: str, settings: TuneSettings,
              on_generation: Callable[[int], None]) -> dict[str, Any]:
    """Run the optimiser for one law and return its entry of tuned.json."""
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc
    wall = time.perf_counter()
    space = tuning.space(law)
    bounds = np.array(space.bounds)
    start = qmc.LatinHypercube(d=len(bounds), rng=np.random.default_rng([settings.seed, 1]))
    init = bounds[:, 0] + (bounds[:, 1] - bounds[:, 0]) * start.random(settings.population)
    init[0] = space.coordinates(space.preset_point)
    evaluated = [0]

    def cost(population: np.ndarray) -> np.ndarray:
        candidates = [space.gains(space.values(population[:, j]))
                      for j in range(population.shape[1])]
        shares = _split(len(candidates), engine.workers)
        parts = engine.run(evaluate_chunk, [(problem, law, [candidates[i] for i in share])
                                            for share in shares])
        out = np.empty(len(candidates))
        for share, part in zip(shares, parts):
            out[share] = part.cost
        evaluated[0] += len(candidates)
        on_generation(len(candidates))
        return out

    result = differential_evolution(
        cost, space.bounds, strategy='best1bin', maxiter=settings.generations, tol=0.0,
        atol=0.0, mutation=(0.5, 1.0), recombination=0.7, rng=np.random.default_rng(
            [settings.seed, 2]), polish=False, init=init, updating='deferred', vectorized=True)
    values = space.values(result.x)
    gains = space.gains(values)
    best = tuning.evaluate(problem, law, [gains]).row(0)
    robust = problem.robust(best['robust_spectral_radius'])
    true = simulate(tuning.training_run(law, gains, rate=problem.rate))
    feasible = best['cost'] < tuning.INFEASIBLE
    return {'gains': gains, 'knobs': values, 'robust_stable': bool(robust),
            'feasible': bool(feasible), 'objective': best['objective'],
            'constraints': {k: best[k] for k in ('robust_spectral_radius', 'variation_ratio',
                                                 'peak_input_steady')},
            'robust_radius_by_delay': {str(d): tuning.robust_radius(law, gains, problem.rate, d)
                                       for d in range(tuning.DELAY_STEPS,
                                                      tuning.DELAY_STEPS + 2)},
            'true_plant': dict(true.metrics.as_dict() if true.metrics else {},
                               failure=true.failure),
            'evaluations': int(evaluated[0]), 'generations': int(result.nit),
            'wall_s': time.perf_counter() - wall}


def _test_law(engine: _Engine, law: str, gains: dict, settings: TuneSettings) -> dict[str, Any]:
    plants = tuning.draw_plants(settings.test_seed, settings.test)
    shares = _split(settings.test, engine.workers)
    parts = engine.run(held_out_chunk, [(law, gains, {c: plants[c][s] for c in COEFFICIENTS},
                                         settings.rate) for s in shares])
    metrics = {name: np.empty(settings.test) for name in parts[0]['metrics']}
    failed = np.empty(settings.test, dtype=bool)
    for share, part in zip(shares, parts):
        failed[share] = part['failed']
        for name, values in part['metrics'].items():
            metrics[name][share] = values
    return dict(tuning.summarize_test_set(metrics, failed), seed=settings.test_seed)


def run_tune(settings: TuneSettings, output: Path | str, scheduler: str | None = None,
             workers: int | None = None, progress: bool = True) -> dict[str, Any]:
    """Tune every law of settings and write output/tuned.json; returns what it wrote."""
    problem = settings.problem()

    def work(engine: _Engine, tick: Callable[[int, str], None], laws: dict) -> None:
        for law in settings.laws:
            entry = _tune_law(engine, problem, law, settings, lambda n, law=law: tick(n, law))
            entry['test_set'] = _test_law(engine, law, entry['gains'], settings)
            laws[law] = entry

    def write(report: dict[str, Any]) -> None:
        report['controllers'] = report.pop('results')
        report['ideal_variation'] = list(problem.ideal_variation)
        (Path(output) / 'tuned.json').write_text(json.dumps(report, indent=1) + '\n')

    return _on_cluster(settings, Path(output), scheduler, workers, progress,
                       settings.evaluations * len(settings.laws), work, write)


#: Levels of the fronts' constraints: margins (with the extra delay) and variation factors.
FRONT_MARGINS = (0.0, 0.0025, 0.005, 0.0075, 0.01, 0.015)
FRONT_VARIATIONS = (1.05, 1.25, 1.5, 2.0, 3.0)


def run_front(settings: TuneSettings, output: Path | str, margins: Sequence[float] = FRONT_MARGINS,
              variations: Sequence[float] = FRONT_VARIATIONS, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True) -> dict[str, Any]:
    """
    Trace each law's Pareto fronts by the epsilon-constraint method; write output/front.json.

    For every level of one constraint (the margin, then the variation factor, the other at the
    settings' value) the law is tuned again with the same budget and training arms; the fronts
    are the non-dominated points: steady tracking error (the objective) against the margin
    reached (1 - robust radius) and against the input variation reached (the larger ratio).
    """
    def work(engine: _Engine, tick: Callable[[int, str], None], fronts: dict) -> None:
        base = settings.problem()
        for kind, levels in (('margin', margins), ('variation', variations)):
            for law in settings.laws:
                points = fronts.setdefault(kind, {}).setdefault(law, [])
                for level in levels:
                    problem = (dataclasses.replace(base, margin=float(level)) if kind == 'margin'
                               else dataclasses.replace(base, variation_factor=float(level)))
                    entry = _tune_law(engine, problem, law, settings,
                                      lambda n, law=law: tick(n, law))
                    points.append(_front_point(float(level), entry))
                mark_front(points, kind)

    def write(report: dict[str, Any]) -> None:
        report['fronts'] = report.pop('results')
        report['levels'] = {'margin': list(margins), 'variation': list(variations)}
        report['settings']['command'] = front_command(settings, margins, variations)
        (Path(output) / 'front.json').write_text(json.dumps(report, indent=1) + '\n')
        report['figures'] = [str(p) for p in front_figures(report, Path(output))]

    count = settings.evaluations * len(settings.laws) * (len(margins) + len(variations))
    return _on_cluster(settings, Path(output), scheduler, workers, progress, count, work, write)


def front_command(settings: TuneSettings, margins: Sequence[float],
                  variations: Sequence[float]) -> str:
    """Give the command line that repeats a front (levels at their defaults left out)."""
    words = [settings.command, '--front']
    for option, levels, default in (('--front-margins', margins, FRONT_MARGINS),
                                    ('--front-variations', variations, FRONT_VARIATIONS)):
        if tuple(levels) != default:
            words += [option, ','.join(f'{v:g}' for v in levels) or "''"]
    return ' '.join(words)


def _front_point(level: float, entry: dict[str, Any]) -> dict[str, Any]:
    radius = entry['constraints']['robust_spectral_radius']
    return {'level': level, 'feasible': entry['feasible'], 'objective': entry['objective'],
            'margin': 1.0 - radius, 'radius_by_delay': entry['robust_radius_by_delay'],
            'variation': max(entry['constraints']['variation_ratio']),
            'true_plant_rms_error_steady': [entry['true_plant'].get('rms_error_steady_phi'),
                                            entry['true_plant'].get('rms_error_steady_ell')],
            'gains': entry['gains'], 'knobs': entry['knobs']}


def mark_front(points: list[dict[str, Any]], kind: str) -> None:
    """
    Set each point's ``on_front``: feasible and not dominated by another feasible point.

    Dominated: another is no worse in the objective and in the trade-off (a larger margin, or
    a smaller variation) and better in one of them.
    """
    def better(a: dict, b: dict) -> bool:
        trade_a, trade_b = (a['margin'], b['margin']) if kind == 'margin' else \
            (-a['variation'], -b['variation'])
        return (a['objective'] <= b['objective'] and trade_a >= trade_b
                and (a['objective'] < b['objective'] or trade_a > trade_b))
    for p in points:
        p['on_front'] = bool(p['feasible']) and not any(
            q['feasible'] and better(q, p) for q in points if q is not p)


def front_figures(report: dict[str, Any], output: Path) -> list[Path]:
    """Draw front_margin.png and front_variation.png: every law's front, the objective log."""
    from matplotlib.figure import Figure  # Agg canvas; slow to import, so imported here
    paths = []
    axes_of = {'margin': ('margin reached: 1 - robust radius (one and two samples of delay)',
                          'margin'),
               'variation': ('input variation reached: steady total variation over the ideal',
                             'variation')}
    for kind, laws in report['fronts'].items():
        fig = Figure(figsize=(6.4, 4.2))
        ax = fig.add_subplot()
        for law, points in laws.items():
            front = sorted((p for p in points if p['on_front']), key=lambda p: p[kind])
            others = [p for p in points if p['feasible'] and not p['on_front']]
            line, = ax.plot([p[kind] for p in front], [p['objective'] for p in front], 'o-',
                            label=law)
            ax.plot([p[kind] for p in others], [p['objective'] for p in others], 'x',
                    color=line.get_color(), alpha=0.6)
        label, _ = axes_of[kind]
        ax.set_xlabel(label)
        ax.set_ylabel('objective: mean steady RMS e / amplitude')
        ax.set_yscale('log')
        ax.grid(True, which='both', alpha=0.3)
        ax.legend()
        ax.set_title(f'Pareto fronts at {report["settings"]["rate"]:g} Hz (x: not on the front)')
        fig.tight_layout()
        path = output / f'front_{kind}.png'
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths


def _on_cluster(settings: TuneSettings, output: Path, scheduler: str | None,
                workers: int | None, progress: bool, candidates: int,
                work: Callable[[_Engine, Callable[[int, str], None], dict], None],
                write: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    """Run work on a Dask session, then write; Ctrl-C keeps what finished (marked partial)."""
    output.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    client, cluster = dask_client(scheduler, workers)
    startup = time.perf_counter() - wall0
    engine = _Engine(client, 1)
    bar = Progress(candidates, label='tune', unit='candidates') if progress else None
    results: dict[str, Any] = {}
    partial = False
    done = [0]

    def tick(count: int, law: str) -> None:
        done[0] += count
        if bar:
            bar.update(done[0], law)

    try:
        engine.workers = max(1, len(client.scheduler_info(n_workers=-1)['workers']))
        work(engine, tick, results)
    except KeyboardInterrupt:
        partial = True
    except BaseException:
        shut_down(client, cluster, engine.pending)
        raise
    # A second Ctrl-C must not lose what finished: shut down and write with SIGINT ignored.
    restore = hold_sigint()
    try:
        if bar:
            bar.close()
        shut_down(client, cluster, engine.pending if partial else [])
        per_law = {k: v['wall_s'] for k, v in results.items()
                   if isinstance(v, dict) and 'wall_s' in v}
        report = {'partial': partial, 'results': results, 'settings': settings.as_dict(),
                  'engine': scheduler or 'embedded LocalCluster',
                  'timing': {'wall_s': time.perf_counter() - wall0, 'startup_s': startup,
                             'workers': engine.workers, 'tasks': engine.tasks,
                             'task_cpu_s': engine.cpu_s, 'task_wall_s': engine.task_wall_s,
                             'per_law_s': per_law}}
        write(report)
    finally:
        restore()
    return report


def _levels(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(',') if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f'want numbers separated by commas, got {text!r}') \
            from None


def _said_front(report: dict[str, Any], output: Path) -> int:
    path = output / 'front.json'
    if report['partial']:
        return interrupted(f'interrupted: the finished points written to {path} (partial)')
    for kind, laws in report['fronts'].items():
        for law, points in laws.items():
            front = [p for p in points if p['on_front']]
            print(f'{kind} front of {law}: ' + (', '.join(
                f'{p[kind]:.4g} -> {p["objective"]:.3g}' for p in front) or 'no feasible point'))
    print(f'wrote {path} and {", ".join(Path(f).name for f in report["figures"])} in '
          f'{report["timing"]["wall_s"]:.0f} s')
    return 0


class _Parser(argparse.ArgumentParser):
    """Bad options: one line on stderr and exit status 2."""

    def error(self, message: str) -> None:
        self.exit(2, f'error: {message}\n')


def _parser() -> _Parser:
    laws, skipped = tunable_laws()
    parser = _Parser(prog='tune', description=f'Tune {", ".join(laws)} by one procedure '
                                              '(docs/tuning.md) and write DIR/tuned.json.')
    parser.add_argument('--output', type=Path, required=True, help='output directory')
    parser.add_argument('--scheduler', help='address of a running Dask scheduler '
                                            '(tcp://host:8786); default: an embedded cluster')
    parser.add_argument('--workers', type=int, help='workers of the embedded cluster '
                                                    '(default: one per core)')
    parser.add_argument('--controllers', default=','.join(laws),
                        help=f'comma-separated laws (default {",".join(laws)}; not tunable: '
                             + (', '.join(f'{n}, {why}' for n, why in skipped.items()) or 'none')
                             + ')')
    parser.add_argument('--seed', type=int, default=SEED, help='seed of the optimiser and of '
                        'the training arms; the held-out arms use seed + 1')
    parser.add_argument('--population', type=int, default=POPULATION,
                        help=f'candidates per generation, every law (default {POPULATION})')
    parser.add_argument('--generations', type=int, default=GENERATIONS,
                        help=f'generations, every law (default {GENERATIONS})')
    parser.add_argument('--train', type=int, default=TRAIN,
                        help=f'training arms (default {TRAIN})')
    parser.add_argument('--test', type=int, default=TEST, help=f'held-out arms (default {TEST})')
    parser.add_argument('--effort-limits', type=float, nargs=2, metavar=('U1_MAX', 'U2_MAX'),
                        help='constrain the steady peak input on the true arm (A); default: '
                             "none, the paper's model")
    parser.add_argument('--rate', type=float, default=tuning.RATE,
                        help='controller rate (Hz) of every training run, held-out run and '
                             f'stability check (default {tuning.RATE:g}); one sample of delay')
    parser.add_argument('--margin', type=float, default=MARGIN,
                        help='robustness margin M: the robust spectral radius over ModelBounds '
                             'must be at most 1 - M, with one sample of delay and with each '
                             f'extra sample of --extra-delay (default {MARGIN:g}; 0 with '
                             '--extra-delay 0: stable at the edge, as the first fair presets)')
    parser.add_argument('--extra-delay', type=int, default=EXTRA_DELAY,
                        help='samples of delay beyond one that the margin must also hold for '
                             f'(default {EXTRA_DELAY}: a realtime loop that holds a command)')
    parser.add_argument('--front', action='store_true',
                        help='trace Pareto fronts instead (DIR/front.json, front_margin.png, '
                             'front_variation.png): each law tuned again at every level of '
                             '--front-margins and of --front-variations, same budget and arms')
    parser.add_argument('--front-margins', type=_levels,
                        default=FRONT_MARGINS, metavar='M[,M...]',
                        help='margins of the front (default '
                             f'{",".join(f"{m:g}" for m in FRONT_MARGINS)})')
    parser.add_argument('--front-variations', type=_levels,
                        default=FRONT_VARIATIONS, metavar='F[,F...]',
                        help='variation factors of the front (default '
                             f'{",".join(f"{v:g}" for v in FRONT_VARIATIONS)})')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.workers is not None and args.workers < 1:
            raise OptionError(f'--workers: must be >= 1, got {args.workers}')
        settings = TuneSettings([s.strip() for s in args.controllers.split(',')], args.seed,
                                args.population, args.generations, args.train, args.test,
                                args.effort_limits, args.rate, args.margin, args.extra_delay)
        if any(not 0.0 <= m < 1.0 for m in args.front_margins):
            raise OptionError('--front-margins: each must be in [0, 1)')
        if any(not v > 0.0 for v in args.front_variations):
            raise OptionError('--front-variations: each must be > 0')
    except OptionError as error:
        return fail(error)
    try:
        if args.front:
            report = run_front(settings, args.output, args.front_margins,
                               args.front_variations, args.scheduler, args.workers,
                               progress=not args.no_progress)
        else:
            report = run_tune(settings, args.output, args.scheduler, args.workers,
                              progress=not args.no_progress)
    except (OSError, TimeoutError) as error:
        return fail(error)
    except KeyboardInterrupt:
        return interrupted('interrupted before the cluster started; nothing written')
    if args.front:
        return _said_front(report, args.output)
    path = args.output / 'tuned.json'
    if report['partial']:
        return interrupted(f'interrupted: {len(report["controllers"])} of {len(settings.laws)} '
                           f'laws written to {path} (marked partial)')
    for law, entry in report['controllers'].items():
        t = entry['true_plant']
        print(f'{law}: objective {entry["objective"]:.5f}, robust_stable '
              f'{entry["robust_stable"]}, true arm {t["rms_error_steady_phi"]:.4f} rad / '
              f'{t["rms_error_steady_ell"]:.4f} m, test set success '
              f'{entry["test_set"]["success_rate"]:.1%}')
    print(f'wrote {path} in {report["timing"]["wall_s"]:.0f} s')
    infeasible = [law for law, e in report['controllers'].items() if not e['feasible']]
    if infeasible:
        print(f'warning: no candidate met every constraint for {", ".join(infeasible)}; '
              'raise --population or --generations', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
