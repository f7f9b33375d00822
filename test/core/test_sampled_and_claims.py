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

"""The sampled-data check against the simulator, and the paper's claims that hold."""

import json

from debc_ros.core.controllers import make_controller
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.reproduction import CLAIMS, condition_name, CONDITIONS, judge, main, \
    markdown, RUNS, summarize
from debc_ros.core.sampled import check_loop
from debc_ros.core.simulator import REST_AT_START, simulate
import pytest

REF0 = SinusoidReference()(0.0)


def check(name, rate, delay):
    return check_loop(make_controller(name, 1.0 / rate), REST_AT_START, REF0, 1.0 / rate, delay)


@pytest.mark.parametrize('name', ['debc', 'adaptive', 'computed_torque'])
def test_design_rate_is_judged_stable(name):
    result = check(name, 1000.0, 1)
    assert result.stable, result.message
    assert result.spectral_radius < 1.0


def test_flagged_debc_rate_really_diverges():
    result = check('debc', 100.0, 1)
    assert not result.stable and 'UNSTABLE' in result.message
    run = simulate('debc', 'disturbed', duration=3.0, rate=100.0, delay_steps=1)
    assert run.failure is not None


def test_flagged_smc_rate_really_chatters():
    assert not check('smc', 200.0, 1).stable
    slow = simulate('smc', 'disturbed', duration=3.0, rate=200.0, delay_steps=1).metrics
    fast = simulate('smc', 'disturbed', duration=3.0, rate=1000.0, delay_steps=0).metrics
    assert slow.chattering_steady[1] > 10.0 * fast.chattering_steady[1]


def test_delay_only_hurts():
    a = check('debc', 500.0, 0).spectral_radius
    b = check('debc', 500.0, 2).spectral_radius
    assert b > a
    with pytest.raises(ValueError):
        check('debc', 500.0, -1)


def _results(rate, delay, duration=4.0):
    return {(n, c): simulate(n, c, duration=duration, rate=rate, delay_steps=delay)
            .metrics.as_dict() for n in ('debc', 'adaptive', 'smc')
            for c in ('nominal', 'disturbed')}


@pytest.fixture(scope='module')
def at_1khz():
    return {v.claim: v for v in judge(_results(1000.0, 1))}


@pytest.fixture(scope='module')
def at_500hz():
    return {v.claim: v for v in judge(_results(500.0, 1))}


def test_claim_a_adaptive_nominal_good_disturbed_fails(at_1khz):
    assert at_1khz['a'].holds, at_1khz['a'].reason


def test_claim_b_smc_chatters_only_when_sampled_slowly(at_1khz, at_500hz):
    assert not at_1khz['b'].holds, at_1khz['b'].reason
    assert at_500hz['b'].holds, at_500hz['b'].reason


def test_claim_c1_debc_tracks_best(at_1khz, at_500hz):
    assert at_1khz['c1'].holds, at_1khz['c1'].reason
    assert at_500hz['c1'].holds, at_500hz['c1'].reason


def test_claim_c2_does_not_hold_the_input_is_set_by_the_arm(at_1khz):
    # Every law that tracks must supply about the same current; DEBC's is not smaller.
    assert not at_1khz['c2'].holds, at_1khz['c2'].reason


def test_judge_treats_failed_runs_as_infinitely_bad():
    verdicts = {v.claim: v for v in judge({('adaptive', 'nominal'): None,
                                           ('adaptive', 'disturbed'): _m((1.0, 1.0))})}
    assert not verdicts['a'].holds and verdicts['a'].judged
    assert verdicts['a'].text == 'does not hold' and 'inf rad' in verdicts['a'].reason


def test_a_claim_whose_runs_were_not_all_made_is_not_judged():
    # experiment --controller debc --case disturbed runs one law: no claim compares it alone.
    verdicts = {v.claim: v for v in judge({('debc', 'disturbed'): _m()})}
    assert {c: v.text for c, v in verdicts.items()} == dict.fromkeys(verdicts, 'not judged')
    assert verdicts['a'].reason == 'not judged: adaptive nominal, adaptive disturbed not run'
    assert verdicts['b'].reason == 'not judged: smc disturbed not run'
    assert verdicts['c1'].reason == 'not judged: adaptive disturbed, smc disturbed not run'
    assert not any(v.holds for v in verdicts.values())
    # With every run a claim needs (one of them failed), it is judged.
    some = judge({('debc', 'disturbed'): _m(), ('smc', 'disturbed'): None})
    assert [v.judged for v in some] == [False, True, False, False, False]


def _m(err=(0.01, 0.01), rms_u=(100.0, 100.0), var=(500.0, 500.0)):
    return {'rms_error_steady_phi': err[0], 'rms_error_steady_ell': err[1],
            'rms_input_steady_phi': rms_u[0], 'rms_input_steady_ell': rms_u[1],
            'chattering_steady_phi': var[0], 'chattering_steady_ell': var[1]}


def _verdicts(results):
    return {v.claim: v for v in judge(results)}


def test_claim_a_thresholds_are_strict():
    # Tracks well: steady RMS error below (0.05 rad, 0.02 m); fails: more than 5x nominal.
    good, bad = _m((0.01, 0.004)), _m((0.0500001, 0.0200001))
    assert _verdicts({('adaptive', 'nominal'): good,
                      ('adaptive', 'disturbed'): bad})['a'].holds
    at_threshold = _m((0.05, 0.004))
    assert not _verdicts({('adaptive', 'nominal'): at_threshold,
                          ('adaptive', 'disturbed'): _m((1.0, 1.0))})['a'].holds
    five_times = _m((0.05, 0.02))
    v = _verdicts({('adaptive', 'nominal'): good, ('adaptive', 'disturbed'): five_times})['a']
    assert not v.holds
    assert v.reason.endswith('disturbed 0.0500 rad / 0.0200 m (less than 5x nominal)')
    v = _verdicts({('adaptive', 'nominal'): good, ('adaptive', 'disturbed'): bad})['a']
    assert v.reason == ('nominal steady RMS error 0.0100 rad / 0.0040 m (below (0.05, 0.02)); '
                        'disturbed 0.0500 rad / 0.0200 m (more than 5x nominal)')


def test_claim_b_needs_adequate_tracking_and_twice_the_variation():
    debc = _m(var=(500.0, 500.0))
    chatters = _m((0.01, 0.01), var=(500.0, 1000.001))
    assert _verdicts({('smc', 'disturbed'): chatters, ('debc', 'disturbed'): debc})['b'].holds
    twice = _m((0.01, 0.01), var=(1000.0, 1000.0))
    assert not _verdicts({('smc', 'disturbed'): twice, ('debc', 'disturbed'): debc})['b'].holds
    outside = _m((0.01, 0.02), var=(5000.0, 5000.0))
    v = _verdicts({('smc', 'disturbed'): outside, ('debc', 'disturbed'): debc})['b']
    assert not v.holds
    assert v.reason == ('steady RMS error 0.0100 rad / 0.0200 m (outside the boundary layers); '
                        'input variation 5000 / 5000 A/s, 10.00x that of DEBC (chatter means '
                        '> 2x)')
    slow_debc = _m(var=(0.5, 500.0))
    v = _verdicts({('smc', 'disturbed'): _m((0.01, 0.01), var=(0.9, 900.0)),
                   ('debc', 'disturbed'): slow_debc})['b']
    assert not v.holds and '1.80x that of DEBC' in v.reason
    smooth_debc = _m(var=(0.0, 500.0))
    assert _verdicts({('smc', 'disturbed'): _m((0.01, 0.01), var=(1.0, 1.0)),
                      ('debc', 'disturbed'): smooth_debc})['b'].holds


def test_claims_c_need_a_margin_on_both_joints_against_both_laws():
    others = {('adaptive', 'disturbed'): _m((0.1, 0.1), (100.0, 100.0), (500.0, 500.0)),
              ('smc', 'disturbed'): _m((0.1, 0.1), (100.0, 100.0), (500.0, 500.0))}
    just_better = _m((0.0989, 0.0989), (98.99, 98.99), (494.9, 494.9))
    vs = _verdicts({**others, ('debc', 'disturbed'): just_better})
    assert vs['c1'].holds and vs['c2'].holds and vs['c3'].holds
    assert vs['c1'].reason == ('DEBC 0.0989 / 0.0989 (rad, m, phi / ell) vs adaptive 0.1 / 0.1, '
                               'smc 0.1 / 0.1; smaller means by > 1% on both joints')
    within_margin = _m((0.099, 0.05), (99.0, 50.0), (495.0, 100.0))
    vs = _verdicts({**others, ('debc', 'disturbed'): within_margin})
    assert not (vs['c1'].holds or vs['c2'].holds or vs['c3'].holds)
    worse_than_one = dict(others)
    worse_than_one[('smc', 'disturbed')] = _m((0.01, 0.2), (10.0, 200.0), (50.0, 900.0))
    vs = _verdicts({**worse_than_one, ('debc', 'disturbed'): just_better})
    assert not (vs['c1'].holds or vs['c2'].holds or vs['c3'].holds)


def test_summary_over_conditions():
    held = _verdicts({('adaptive', 'nominal'): _m((0.01, 0.004)),
                      ('adaptive', 'disturbed'): _m((1.0, 1.0))})
    not_held = _verdicts({})
    summary = summarize({'1000 Hz, delay 0': list(held.values()),
                         '500 Hz, delay 1': list(not_held.values()),
                         '200 Hz, delay 1': list(held.values())})
    assert summary['a'] == 'holds only at 1000 Hz, delay 0, 200 Hz, delay 1'
    assert summary['c2'] == 'does not hold'
    assert summarize({'x': list(held.values())})['a'] == 'holds'
    assert set(summary) == set(CLAIMS)
    assert condition_name(1000.0, 1) == '1000 Hz, delay 1'
    assert condition_name(62.5, 0) == '62.5 Hz, delay 0'


def test_reproduction_command_line(tmp_path, capsys):
    path = tmp_path / 'r.json'
    assert main(['--duration', '1.5', '--json', str(path)]) == 0
    printed = capsys.readouterr().out
    report = json.loads(path.read_text())
    assert report['duration'] == 1.5
    assert printed == markdown(report)
    assert path.read_text() == json.dumps(report, indent=1)
    assert len(report['table']) == len(CONDITIONS) * len(RUNS) * 2
    first = report['table'][0]
    assert (first['condition'], first['controller'], first['case']) == (
        '1000 Hz, delay 0', 'debc', 'nominal')
    expected = simulate('debc', 'nominal', duration=1.5, rate=1000.0, delay_steps=0,
                        preset='tuned').metrics.as_dict()
    assert first['metrics'] == expected
    labels = {row['controller'] for row in report['table']}
    assert labels == {'debc', 'debc[paper]', 'adaptive', 'smc', 'computed_torque'}
    assert set(report['verdicts']) == {condition_name(r, d) for r, d in CONDITIONS}


def test_reproduction_usage(capsys):
    with pytest.raises(SystemExit):
        main(['--help'])
    out = capsys.readouterr().out
    assert out.startswith('usage: reproduction [-h]')
    assert 'Reproduce section 5 offline and judge its claims.' in out.splitlines()
