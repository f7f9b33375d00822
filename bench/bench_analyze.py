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
Analysis of long runs: time and peak memory of ``analyze`` against the run's length.

Records two lockstep runs with the experiment (debc, disturbed case, the recorder splitting at
--max-bag-size bytes), --short and --long s, and runs ``analyze`` (figures included) on each in
its own process: wall time and peak RSS (wait4). The baseline, in the same run: decoding the
long bag whole with ``read_run``, what the analysis did before it streamed. Prints one JSON
object with the ratios long / short and streaming / whole.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys
import tempfile

from bench_nodes import ROOT
from common import claim_domain, peak_rss_run


def record(directory: Path, duration: float, max_bag_size: int) -> Path:
    run = peak_rss_run([sys.executable, '-m', 'debc_ros.apps.experiment', '--controller',
                        'debc', '--case', 'disturbed', '--duration', f'{duration:g}',
                        '--output', str(directory), '--max-bag-size', str(max_bag_size)], ROOT)
    if run['exit'] != 0:
        raise RuntimeError(f'experiment failed: {run["err"]}')
    return next(directory.glob('*/debc_disturbed/bag'))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--short', type=float, default=60.0, help='s of the short run')
    parser.add_argument('--long', type=float, default=600.0, help='s of the long run')
    parser.add_argument('--max-bag-size', type=int, default=50_000_000)
    args = parser.parse_args(argv)
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    runs = {}
    with tempfile.TemporaryDirectory(prefix='bench_analyze_') as tmp:
        for name, seconds in (('short', args.short), ('long', args.long)):
            bag = record(Path(tmp, name), seconds, args.max_bag_size)
            files = sorted(bag.glob('*.mcap'))
            runs[name] = {
                'duration_s': seconds, 'files': len(files),
                'megabytes': round(sum(f.stat().st_size for f in files) / 1e6, 1),
                'analyze': peak_rss_run([sys.executable, '-m', 'debc_ros.bag.analyze', str(bag),
                                         '-o', str(Path(tmp, f'{name}_analysis'))], ROOT)}
            if name == 'long':
                runs[name]['read_run_whole'] = peak_rss_run([
                    sys.executable, '-c', 'import sys; from debc_ros.bag import read_run; '
                    'run = read_run(sys.argv[1]); print(len(run.joint_states))', str(bag)], ROOT)
    short, long = runs['short']['analyze'], runs['long']['analyze']
    whole = runs['long']['read_run_whole']
    print(json.dumps({
        'max_bag_size': args.max_bag_size, 'cores': len(os.sched_getaffinity(0)),
        'runs': runs,
        'ratios': {'analyze_peak_rss_long_over_short': round(long['peak_rss_mb']
                                                             / short['peak_rss_mb'], 3),
                   'analyze_seconds_long_over_short': round(long['seconds'] / short['seconds'],
                                                            2),
                   'analyze_over_whole_read_peak_rss': round(long['peak_rss_mb']
                                                             / whole['peak_rss_mb'], 3)}},
        indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
