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
The analysis of a whole run at once, as debc_ros.bag.analyze did before it streamed.

The oracle of test_streaming.py: every series decoded (read_run), sorted and unique by stamp,
the reference interpolated at the states' plant times inside its range, non-finite states
left out, each state paired with the next one's effort; compute_metrics of the whole arrays.
"""

from __future__ import annotations

from debc_ros.bag.reader import ArraySeries, read_run
from debc_ros.core.metrics import compute_metrics
import numpy as np

JOINTS = ('phi', 'ell')


def _monotonic(x, *arrays):
    order = np.argsort(x, kind='stable')
    x = x[order]
    keep = np.concatenate(([True], np.diff(x) > 0))
    return (x[keep], *(a[order][keep] for a in arrays))


def _interp(x, xp, fp):
    return np.column_stack([np.interp(x, xp, fp[:, j]) for j in range(fp.shape[1])])


def _stamps(series):
    stamp = np.asarray(series.stamp, dtype=float)
    return np.where(np.isfinite(stamp), stamp, series.t)


def whole_run(path, transient=1.0, end=None, namespace=None):
    """Return metrics, (t, q, q_d, u), segments and disturbance RMS of the run at path."""
    run = read_run(path, required=('/joint_states', '/reference'), namespace=namespace)
    js, ref = run.get('/joint_states'), run.get('/reference')
    assert isinstance(ref, ArraySeries)
    cols = [js.names.index(name) for name in JOINTS]
    need = ('phi_d', 'ell_d')
    ts, q, u = _monotonic(run.plant_time(_stamps(js), js.t), js.position[:, cols],
                          js.effort[:, cols])
    tr, qr = _monotonic(_stamps(ref), np.column_stack([ref.column(n) for n in need]))
    ok = np.all(np.isfinite(qr), axis=1)
    tr, qr = tr[ok], qr[ok]
    inside = (ts >= tr[0]) & (ts <= tr[-1])
    ts, q, u = ts[inside], q[inside], u[inside]
    finite = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(u), axis=1)
    ts, q, u = ts[finite], q[finite], u[finite]
    ts, q, u = ts[:-1], q[:-1], u[1:]
    q_d = _interp(ts, tr, qr)
    t0 = float(ts[0])
    t = ts - t0
    if end is not None:
        keep = t <= end + 1e-9
        t, q, q_d, u = t[keep], q[keep], q_d[keep], u[keep]
    metrics = compute_metrics(t, q, q_d, u, transient=transient).as_dict()
    segments = []
    diag = run.diagnostics
    if diag is not None:
        stamps = _stamps(diag)
        for a, b, names in diag.segments():
            segment = {'start': float(stamps[a] - t0), 'stop': float(stamps[b - 1] - t0),
                       'messages': b - a, 'labels': list(names)}
            k = int(np.searchsorted(t, segment['start'] - 1e-9))
            if segments and 0 < k < len(u):
                segment['u_jump'] = [float(v) for v in u[k] - u[k - 1]]
            segments.append(segment)
    rms = None
    true = run.disturbance
    if diag is not None and true is not None and 'w_hat_phi' in diag.names:
        te, we = _monotonic(_stamps(diag), np.column_stack([diag.column(n) for n in
                                                            ('w_hat_phi', 'w_hat_ell')]))
        tt, wt = _monotonic(_stamps(true), np.column_stack([true.column(n) for n in
                                                            ('w_phi', 'w_ell')]))
        ok = np.all(np.isfinite(we), axis=1)
        inside = (tt >= te[ok][0]) & (tt <= te[ok][-1]) if ok.sum() >= 2 else tt < tt[0]
        if inside.sum() >= 2:
            gap = _interp(tt[inside], te[ok], we[ok]) - wt[inside]
            rms = {j: float(np.sqrt(np.nanmean(gap[:, i] ** 2))) for i, j in enumerate(JOINTS)}
    return metrics, (t, q, q_d, u), segments, rms
