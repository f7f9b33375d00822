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
Streaming analysis: a bag read chunk by chunk gives the whole-run analysis exactly.

The oracle (whole_run.py) decodes every series at once, as analyze did before it streamed.
"""

import tracemalloc

from debc_ros.bag.analyze import analyze
from debc_ros.bag.streaming import Envelope, OnReference, Reorder, TrailingRms
from debc_ros.bag.synthetic import write_synthetic_run
from debc_ros.core.metrics import compute_metrics, MetricsAccumulator, RunningSum
import numpy as np
import pytest

from .conftest import ALL_TOPICS, WINDOWED_TOPICS
from .whole_run import whole_run

# Long enough for many chunks, and for the figures' series to be binned (past 20000 samples).
LONG = 30.0

BAGS = {
    'windowed': {'topics': WINDOWED_TOPICS, 'window': 10, 'switch_at': 12.0},
    'per_sample_split': {'topics': ALL_TOPICS, 'switch_at': 12.0, 'max_file_size': 4_000_000},
    'windowed_zstd_split': {'topics': WINDOWED_TOPICS, 'window': 50, 'switch_at': 7.5,
                            'compression': 'chunk', 'max_file_duration': 8.0},
}


@pytest.fixture(scope='module', params=sorted(BAGS))
def long_bag(request, tmp_path_factory):
    path = tmp_path_factory.mktemp('long') / request.param
    write_synthetic_run(path, LONG, **BAGS[request.param])
    return path


@pytest.mark.parametrize('end', [None, 20.0])
def test_streamed_analysis_equals_the_whole_run_exactly(long_bag, tmp_path, end):
    result = analyze(long_bag, tmp_path, figures=False, samples=True, end=end, transient=2.5)
    metrics, arrays, segments, rms = whole_run(long_bag, transient=2.5, end=end)
    assert result.metrics == metrics
    for ours, theirs in zip((result.t, result.q, result.q_d, result.u), arrays):
        np.testing.assert_array_equal(ours, theirs)
    assert result.segments == segments and len(segments) == 2
    assert 'u_jump' in result.segments[1]
    # The oracle's nanmean sums pairwise; the stream in sample order.
    assert result.disturbance == pytest.approx(rms, rel=1e-12)
    assert result.warnings == []


def test_the_figures_series_keep_every_extreme_at_display_resolution(long_bag, tmp_path):
    result = analyze(long_bag, tmp_path, figures=False, samples=True)
    e = result.q - result.q_d
    for i in range(2):
        for (t, shown), full in ((result.display.error[i], e[:, i]),
                                 (result.display.inputs[i], result.u[:, i])):
            assert 1000 < t.size <= 4002 and np.all(np.diff(t) >= 0)
            assert shown.min() == full.min() and shown.max() == full.max()
            assert np.isin(shown, full).all()


def test_memory_does_not_grow_with_the_run(tmp_path):
    peaks = []
    for seconds in (25.0, 100.0):
        path = tmp_path / f'run{seconds:g}'
        write_synthetic_run(path, seconds, topics=WINDOWED_TOPICS, window=10, switch_at=5.0)
        tracemalloc.start()
        result = analyze(path, tmp_path / f'out{seconds:g}', figures=False)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert result.metrics['samples'] == seconds * 1000 - 1
    # Four times the run: the same memory, give or take the display's bins.
    assert peaks[1] < 1.15 * peaks[0], peaks


def test_running_sums_in_pieces_are_the_whole_runs_sums():
    rng = np.random.default_rng(4)
    values = rng.normal(size=(5000, 2)) * np.exp(rng.uniform(-60, 60, size=(5000, 2)))
    pieces = RunningSum(2)
    for part in np.array_split(values, 17):
        pieces.add(part)
    pieces.add(values[:0])
    # As numpy sums a column of the whole run: row after row.
    assert pieces.result().tolist() == np.sum(values, axis=0).tolist()
    assert RunningSum(2).result().tolist() == [0.0, 0.0]


@pytest.mark.parametrize('transient', [0.0, 0.5, 2.0, 30.0])
def test_metrics_of_pieces_equal_the_metrics_of_the_whole(transient):
    rng = np.random.default_rng(5)
    n = 3001
    t = np.arange(n) * 1e-3
    q, q_d, u = (rng.normal(size=(n, 2)) for _ in range(3))
    expected = compute_metrics(t, q, q_d, u, transient=transient)
    cuts = np.sort(rng.choice(np.arange(1, n), 12, replace=False))
    metrics = MetricsAccumulator(transient)
    for rows in np.split(np.arange(n), sorted({*cuts.tolist(), 500, 501})):
        metrics.add(t[rows], q[rows], q_d[rows], u[rows])
    assert metrics.result() == expected


def test_reorder_sorts_within_the_horizon_and_counts_what_is_later():
    rng = np.random.default_rng(6)
    stamps = np.round(np.arange(0, 5, 1e-3) + rng.uniform(0, 0.3, 5000), 3)
    values = np.arange(5000.0)[:, None]
    reorder = Reorder(1, horizon=0.5)
    parts = [reorder.add(s, v) for s, v in zip(np.array_split(stamps, 40),
                                               np.array_split(values, 40))]
    parts.append(reorder.flush())
    got_t = np.concatenate([p[0] for p in parts])
    got_v = np.concatenate([p[1] for p in parts])
    order = np.argsort(stamps, kind='stable')
    keep = np.concatenate(([True], np.diff(stamps[order]) > 0))
    np.testing.assert_array_equal(got_t, stamps[order][keep])
    np.testing.assert_array_equal(got_v, values[order][keep])   # the first of equal stamps
    assert reorder.late == 0
    late = Reorder(1, horizon=0.5)
    late.add(np.array([0.0, 1.0, 2.0]), np.zeros((3, 1)))
    released, _ = late.add(np.array([0.5, 1.0]), np.zeros((2, 1)))
    assert released.size == 0 and late.late == 1   # 0.5 after 1.0 went out; 1.0 is a repeat
    np.testing.assert_array_equal(late.flush()[0], [2.0])


def test_on_reference_is_np_interp_of_the_whole_run():
    rng = np.random.default_rng(7)
    ref_t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 4000))
    ref = np.column_stack((np.sin(ref_t), np.cos(3 * ref_t)))
    ref[100] = np.nan   # a row that is left out
    t = np.sort(rng.uniform(-0.1, ref_t[-1] + 0.1, 3000))
    pairing = OnReference(1, 2)
    got = []
    for a, b in zip(np.array_split(np.arange(4000), 23), np.array_split(np.arange(3000), 23)):
        pairing.reference(ref_t[a], ref[a])
        got.append(pairing.samples(t[b], t[b, None]))
    got.append(pairing.samples(np.zeros(0), np.zeros((0, 1)), final=True))
    ok = np.all(np.isfinite(ref), axis=1)
    inside = (t >= ref_t[0]) & (t <= ref_t[-1])
    expected = np.column_stack([np.interp(t[inside], ref_t[ok], ref[ok, j]) for j in range(2)])
    np.testing.assert_array_equal(np.concatenate([g[0] for g in got]), t[inside])
    np.testing.assert_array_equal(np.concatenate([g[2] for g in got]), expected)
    assert pairing.outside == (~inside).sum() and pairing.references == 3999


def test_trailing_rms_in_pieces_is_the_windowed_rms():
    from debc_ros.bag.report import windowed_rms
    rng = np.random.default_rng(8)
    t = np.arange(2000) * 1e-3
    e = rng.normal(size=(2000, 2))
    rms = TrailingRms(2, 0.1)
    got = np.concatenate([rms.add(t[rows], e[rows]) for rows in
                          np.array_split(np.arange(2000), 9)])
    np.testing.assert_allclose(got, windowed_rms(t, e, 0.1), rtol=1e-9)


def test_an_envelope_keeps_every_sample_until_it_bins_them():
    t = np.arange(1000) * 1e-3
    values = np.column_stack((np.sin(t), t))
    envelope = Envelope(2, points=1000, bins=100)
    envelope.add(t[:400], values[:400])
    envelope.add(t[400:], values[400:])
    (t0, v0), (t1, v1) = envelope.columns()
    np.testing.assert_array_equal(t0, t)
    np.testing.assert_array_equal(v1, t)
    spike = np.sin(np.arange(100_000) * 1e-3)
    spike[54_321] = 7.0
    envelope = Envelope(1, points=1000, bins=100)
    for rows in np.array_split(np.arange(100_000), 37):
        envelope.add(rows * 1e-3, spike[rows, None])
    (ts, shown), = envelope.columns()
    assert ts.size <= 200 and np.all(np.diff(ts) >= 0)
    assert shown.max() == 7.0 and ts[shown.argmax()] == pytest.approx(54.321)
    assert shown.min() == spike.min()


def test_a_switch_at_the_second_sample_has_its_input_jump(tmp_path):
    path = tmp_path / 'early'
    write_synthetic_run(path, 2.0, topics=ALL_TOPICS, switch_at=0.001)
    result = analyze(path, tmp_path / 'out', figures=False, samples=True)
    _, _, segments, _ = whole_run(path)
    assert result.segments == segments and 'u_jump' in segments[1]


def test_states_take_the_plants_origin_even_when_the_controllers_came_first():
    from debc_ros.bag.analyze import _Origins
    from debc_ros.bag.reader import ArraySeries

    def status(topic, t, origin):
        return ArraySeries(topic, np.array([t]), np.array([t]), ('origin',),
                           np.array([[origin]]), np.zeros(1, dtype=np.int32), (('origin',),))
    origins = _Origins(['/plant_simulator/status', '/controller/status'])
    origins.status('/controller/status', status('/controller/status', 1.0, 5.0))
    assert origins.states(np.array([107.0]), np.array([2.0])) == []   # waits for the plant's
    origins.status('/plant_simulator/status', status('/plant_simulator/status', 2.5, 100.0))
    out = origins.states(np.array([108.0]), np.array([3.0]))
    assert [times.tolist() for times, in out] == [[7.0], [8.0]] and not origins.late_choice
