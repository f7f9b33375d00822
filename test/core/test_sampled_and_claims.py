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

from debc_ros.core.controllers import make_controller
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.reproduction import judge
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
    verdicts = {v.claim: v for v in judge({('adaptive', 'nominal'): None})}
    assert not verdicts['a'].holds
