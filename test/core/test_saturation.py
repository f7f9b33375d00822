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

"""The laws are told the effort limits; anti-windup protects their integral states."""

import json
from pathlib import Path

from debc_ros.core import saturation
from debc_ros.core.controllers import make_controller, REGISTRY
from debc_ros.core.model import PlantLimits, UNLIMITED
from debc_ros.core.reference import ReferenceSample, SinusoidReference
from debc_ros.core.sampled import check_loop
from debc_ros.core.simulator import REST_AT_START, simulate
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

NAMES = sorted(REGISTRY)
LIMITS = PlantLimits()
WITH_STATE = ('debc', 'adaptive')


def _same(a, b):
    for field in ('x', 'u', 'w', 'diagnostics'):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert a.failure == b.failure


def test_limits_reach_the_law():
    ctl = make_controller('debc', 1e-3, None, limits=LIMITS, k1=40.0)
    assert ctl.limits == LIMITS and ctl.effort_limits == (400.0, 500.0)
    assert ctl.gains['k1'] == 40.0 and ctl.gains['anti_windup'] is True
    assert make_controller('smc', 1e-3).limits == UNLIMITED
    assert REGISTRY['adaptive'].from_preset('tuned', 1e-3, limits=LIMITS).limits == LIMITS
    ctl.set_limits(UNLIMITED)
    assert ctl.effort_limits is None
    with pytest.raises(TypeError, match='PlantLimits'):
        make_controller('debc', 1e-3, limits=(400.0, 500.0))
    assert simulate('debc', duration=0.01, limits=LIMITS).settings['effort_limits'] == \
        (400.0, 500.0)


@pytest.mark.parametrize('name', NAMES)
def test_unlimited_law_is_the_paper_law(name):
    # Without effort limits the anti-windup switch changes no bit, and a law told the limits
    # with its anti-windup off is the law told nothing, on the same limited plant.
    off = {'anti_windup': False} if name in WITH_STATE else {}
    plain = simulate(name, 'disturbed', duration=0.6, delay_steps=1)
    _same(plain, simulate(name, 'disturbed', duration=0.6, delay_steps=1, gains=off,
                          limits=UNLIMITED))
    told = simulate(name, 'disturbed', duration=0.6, delay_steps=1, gains=off, limits=LIMITS)
    blind = make_controller(name, 1e-3, **off)
    _same(told, simulate(blind, 'disturbed', duration=0.6, delay_steps=1, limits=LIMITS))


def test_debc_recovers_from_a_saturated_start_only_with_anti_windup():
    runs = {aw: simulate('debc', 'disturbed', duration=2.0, delay_steps=1, limits=LIMITS,
                         gains={'anti_windup': aw}) for aw in (True, False)}
    unlimited = simulate('debc', 'disturbed', duration=2.0, delay_steps=1)
    assert np.abs(unlimited.u[:, 0]).max() > 4000.0  # the start from rest saturates u1
    for aw, r in runs.items():
        assert r.failure is None and np.all(np.abs(r.u) <= np.array(LIMITS.effort))
    err = {aw: np.abs(r.x[:, [0, 2]] - r.q_d) for aw, r in runs.items()}
    late = runs[True].t >= 0.1
    # With anti-windup: back inside the steady band within 0.3 s, overshoot under 0.4 rad,
    # then the unlimited law's steady error; without: the arm spins, the estimate winds up.
    assert saturation.recovery_time(runs[True]) < 0.3
    assert saturation.recovery_time(runs[False]) is None
    assert err[True][late, 0].max() < 0.4 < 10.0 < err[False][late, 0].max()
    np.testing.assert_allclose(runs[True].metrics.rms_error_steady,
                               unlimited.metrics.rms_error_steady, rtol=0.05)
    steady = runs[True].t >= 1.0
    assert np.abs(runs[True].diagnostics[steady]).max() < 400.0
    assert np.abs(runs[False].diagnostics[steady]).max() > 1.0e5
    # w_hat follows the lumped disturbance of the applied input once the initial error is gone.
    after = runs[True].t >= 0.05
    assert np.abs(runs[True].diagnostics[after] - runs[True].w[after]).max() < 30.0
    assert np.abs(runs[False].diagnostics[after] - runs[False].w[after]).max() > 1.0e5


def test_debc_integrator_settles_while_saturated():
    # A held error that saturates u1 in the negative direction: without anti-windup w_hat_o
    # ramps at gamma p21 e per second without end; with it w_hat_o settles where the
    # back-calculation balances the error term, and the command stays a fixed step beyond.
    ref = ReferenceSample((0.0, 1.0), (0.0, 0.0), (0.0, 0.0))
    x = (0.5, 0.0, 1.0, 0.0)
    history = {}
    for aw in (True, False):
        ctl = make_controller('debc', 1e-3, limits=LIMITS, anti_windup=aw)
        w_o, u = [], []
        for k in range(2000):
            u.append(ctl.update(k * 1e-3, x, ref)[0])
            w_o.append(ctl.state.w_o[0])
        history[aw] = (np.array(w_o), np.array(u))
    w_on, u_on = history[True]
    w_off, u_off = history[False]
    assert np.all(u_on[1:] < -LIMITS.effort[0]) and np.all(np.diff(w_on) >= -1e-9)
    assert np.abs(w_on).max() <= 400.0 + 1e-9
    assert abs(w_on[-1] - w_on[999]) < 1e-6 and abs(u_on[-1] - u_on[999]) < 1e-6
    assert w_off[-1] > 2.0 * w_off[999] > 1.0e5 and u_off[-1] < -1.0e5


def test_debc_anti_windup_works_on_arrays():
    from debc_ros.core.ops import ARRAY
    ctl = make_controller('debc', 1e-3, limits=LIMITS)
    ref = ReferenceSample((0.0, 1.0), (0.0, 0.0), (0.0, 0.0))
    xs = [(0.5, 0.0, 1.0, 0.0), (0.0, 0.0, 1.0, 0.0), (-2.0, 1.0, 0.7, -3.0)]
    state = ctl.restart(ctl.initial_state(), xs[0], ref)
    arrays = tuple(np.array(v) for v in zip(*xs))
    batch_state = ctl.restart(ctl.initial_state(), arrays, ref, None, ARRAY)
    batch_state = batch_state._replace(w_o=tuple(np.full(3, v) for v in batch_state.w_o))
    out = ctl.step(batch_state, 0.0, arrays, ref, ARRAY)
    for i, x in enumerate(xs):
        one = ctl.step(state, 0.0, x, ref)
        assert one.u1 == out.u1[i] and one.u2 == out.u2[i]
        assert one.state.w_o == (out.state.w_o[0][i], out.state.w_o[1][i])


def test_adaptive_estimates_do_not_drift_while_saturated():
    # Drives below the need of the nominal case: with the commanded input in its regressor the
    # observer blames the arm for the missing response and the estimates run to the box; with
    # the applied input they stay near those of the unlimited law.
    tight = PlantLimits(None, (150.0, 200.0))
    final = {}
    for label, limits, aw in (('free', UNLIMITED, True), ('on', tight, True),
                              ('off', tight, False)):
        r = simulate('adaptive', 'nominal', duration=5.0, delay_steps=1, limits=limits,
                     gains={'anti_windup': aw})
        assert r.failure is None
        final[label] = r.diagnostics[-1]
    assert np.abs(final['on'] - final['free']).max() < 0.1
    assert np.abs(final['off'] - final['free']).max() > 0.3


def test_sampled_check_reports_the_limits():
    ref = SinusoidReference()
    ctl = make_controller('debc', 1e-3, limits=LIMITS)
    ctl.reset(0.0, REST_AT_START, ref(0.0))
    check = check_loop(ctl, REST_AT_START, ref(0.0), 1e-3, 1, reference=ref)
    assert check.effort_limits == (400.0, 500.0)
    assert check.command[0] > 4000.0 and check.input_fits is False
    assert 300.0 < check.feedforward_peak[0] < 400.0 and check.fits_limits is True
    assert 'saturates' in check.message and 'fits' in check.message
    tight = check_loop(ctl, REST_AT_START, ref(0.0), 1e-3, 1,
                       limits=PlantLimits(effort=(200.0, 250.0)), reference=ref)
    assert tight.fits_limits is False and 'SATURATES in steady tracking' in tight.message
    plain = make_controller('debc', 1e-3)
    plain.reset(0.0, REST_AT_START, ref(0.0))
    free = check_loop(plain, REST_AT_START, ref(0.0), 1e-3, 1)
    assert free.effort_limits is None and free.fits_limits is None and free.command is None
    assert 'effort' not in free.message and free.spectral_radius == check.spectral_radius


def test_comparison_report():
    report = saturation.compare(duration=1.2, laws=('debc', 'smc'),
                                settings=saturation.SETTINGS[:2])
    rows = {(r['controller'], r['limits'], r['anti_windup']): r for r in report['rows']}
    assert set(rows) == {('debc', 'unlimited', True), ('debc', 'default', True),
                         ('debc', 'default', False), ('smc', 'unlimited', None),
                         ('smc', 'default', None)}
    assert rows[('debc', 'default', True)]['time_saturated'][0] > 0.05
    assert rows[('debc', 'default', False)]['recovery_time'] is None
    json.dumps(report)
    assert saturation.markdown(report).count('\n') == 2 + len(rows)


def _section_6_tables() -> list[list[str]]:
    """Return the tables of docs/derivation.md section 6, as lists of lines."""
    text = (ROOT / 'docs' / 'derivation.md').read_text().split('## 6. Saturation', 1)[1]
    tables, current = [], []
    for line in text.splitlines():
        if line.startswith('|'):
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    return tables


def test_docs_tables_are_what_the_command_prints(capsys):
    disturbed, nominal = _section_6_tables()[:2]
    assert saturation.main(['--markdown']) == 0
    assert capsys.readouterr().out.splitlines() == disturbed
    saturation.main(['--markdown', '--case', 'nominal'])
    printed = capsys.readouterr().out.splitlines()
    assert printed[:2] == nominal[:2]
    assert [line for line in printed if line.startswith('| adaptive ')] == nominal[2:]


def test_the_command_prints_json_with_its_options(capsys):
    assert saturation.main(['--duration', '0.3', '--rate', '500', '--delay-steps', '2',
                            '--case', 'nominal']) == 0
    out = capsys.readouterr().out
    assert out.endswith('}\n') and out.startswith('{\n "case": "nominal",\n')
    report = json.loads(out)
    assert (report['case'], report['duration'], report['rate'], report['delay_steps']) == (
        'nominal', 0.3, 500.0, 2)
    assert report == json.loads(json.dumps(saturation.compare(0.3, 500.0, 2, 'nominal')))
    with pytest.raises(SystemExit):
        saturation.main(['--case', 'windy'])


def test_the_command_names_itself_and_takes_both_cases(capsys):
    with pytest.raises(SystemExit) as exit_:
        saturation.main(['--help'])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith('usage: saturation ')
    assert 'Every law at effort limits, with and without its anti-windup (JSON).' in out
    assert saturation.main(['--case', 'disturbed', '--duration', '0.05']) == 0
    assert json.loads(capsys.readouterr().out)['case'] == 'disturbed'
