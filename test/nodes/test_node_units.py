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
In-process checks of the node helpers: message layouts, the parameter schema, node set-up.

No other process and no graph traffic: nodes are built in a private rclpy context and never
spun, so these run in a fraction of a second.
"""

import json
import math
import os
from pathlib import Path
import struct
import time

from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.params import ParameterError, ParamSpec
from debc_ros.core.reference import SinusoidReference
from debc_ros.nodes import conversions as conv
from debc_ros.nodes import runtime
from debc_ros.nodes.controller import ControllerNode
from debc_ros.nodes.plant_simulator import PlantSimulator
from debc_ros.nodes.runtime import aligned_start_ns, wants_help
from debc_ros.nodes.schema import NodeParameters
from debc_ros.nodes.trajectory_generator import TrajectoryGenerator
import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def test_joint_state_round_trip():
    msg = conv.joint_state_msg(1_500_000_000, (3.0, 0.1, 1.2, -0.2), (0.5, -0.5))
    assert list(msg.name) == ['phi', 'ell']
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_000)
    assert list(msg.effort) == [0.5, -0.5]
    assert conv.state_from_joint_state(msg) == (1_500_000_000, (3.0, 0.1, 1.2, -0.2))
    msg.name = ['ell', 'phi']
    assert conv.state_from_joint_state(msg)[1] == (1.2, -0.2, 3.0, 0.1)
    msg.position = [math.nan, 3.0]
    with pytest.raises(ValueError, match='not finite'):
        conv.state_from_joint_state(msg)


def test_commands_are_checked():
    assert conv.command_from_msg(conv.command_msg(1.0, -2.0)) == (1.0, -2.0)
    for data, error in (([1.0], conv.CommandLengthError), ([], conv.CommandLengthError),
                        ([1.0, 2.0, 3.0], conv.CommandLengthError),
                        ([math.nan, 0.0], conv.CommandValueError),
                        ([0.0, -math.inf], conv.CommandValueError)):
        with pytest.raises(error):
            conv.command_from_msg(Float64MultiArray(data=data))


def test_reference_layout_follows_the_contract():
    sample = SinusoidReference()(0.1)
    msg = conv.reference_msg(0.1, sample)
    dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    assert dims == [('derivative', 3, 6), ('joint', 2, 2)]
    assert msg.layout.data_offset == 1 and len(msg.data) == 7
    # Element (i, j) is data[1 + 2 i + j]: derivative i of joint j.
    assert msg.data[1 + 2 * 2 + 1] == sample.q_ddot[1]
    t, back = conv.reference_from_msg(msg)
    assert t == 0.1 and back == sample
    msg.layout.dim.pop()
    with pytest.raises(ValueError, match='layout'):
        conv.reference_from_msg(msg)


def test_stamped_arrays_carry_their_labels():
    msg = conv.fill_stamped(conv.stamped_array_msg(('w_hat_phi', 'w_hat_ell')), 2.5, (1.0, 2.0))
    assert msg.layout.data_offset == 1
    assert msg.layout.dim[0].label == 'w_hat_phi,w_hat_ell'
    read = conv.stamped_from_msg(msg)
    assert read.stamp == 2.5 and read.as_dict() == {'w_hat_phi': 1.0, 'w_hat_ell': 2.0}


def test_sample_time_is_the_simulators_grid():
    period = 1.0 / 1000.0
    for k in (0, 1, 7, 999, 123456):
        assert conv.sample_time(k * 1_000_000, 1_000_000, period) == k * period
    assert conv.sample_time(1_500_000 + 1, 1_000_000, period) == 0.001500001
    assert conv.seconds_to_ns(conv.ns_to_seconds(123_456_789_000)) == 123_456_789_000


class _FakeClock:
    """time.time_ns and time.sleep on a clock that only moves when told; sleeps overshoot."""

    def __init__(self, now_ns: int, overshoot_ns: list[int]) -> None:
        self.now, self.overshoot, self.sleeps = now_ns, list(overshoot_ns), []

    def time_ns(self) -> int:
        self.now += 1_000       # every reading costs 1 us
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += round(seconds * 1e9) + (self.overshoot.pop(0) if self.overshoot else 0)


@pytest.mark.parametrize('overshoot, instant', [
    ([], 3_050_000),                    # the first instant, reached by spinning
    ([400_000], 4_050_000),             # a sleep 400 us late: the next instant, not a late start
    ([400_000, 900_000], 5_050_000),
])
def test_aligned_start_gives_up_an_instant_it_missed(monkeypatch, overshoot, instant):
    # A timer created late keeps the late phase for the whole run (rcl timers keep the phase
    # of their creation), so the start waits for the next instant instead.
    clock = _FakeClock(2_100_000, overshoot)
    monkeypatch.setattr(runtime.time, 'time_ns', clock.time_ns)
    monkeypatch.setattr(runtime.time, 'sleep', clock.sleep)
    assert aligned_start_ns(1_000_000, 50_000) == instant
    assert 0 <= clock.now - instant <= 50_000
    assert len(clock.sleeps) == len(overshoot) + 1
    assert all(s > 0 for s in clock.sleeps)


# expected: None (Fast DDS left alone), 'file' (FASTDDS_PROFILE itself) or 'localhost' (the
# file with rmw's localhost discovery, rmw itself at SYSTEM_DEFAULT).
@pytest.mark.parametrize('environ, expected', [
    ({}, 'file'),
    ({'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}, 'file'),
    ({'RMW_IMPLEMENTATION': ''}, 'file'),
    ({'RMW_IMPLEMENTATION': 'rmw_fastrtps_dynamic_cpp'}, 'file'),
    ({'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}, None),
    ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}, None),
    ({'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}, None),
    ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml', 'ROS_AUTOMATIC_DISCOVERY_RANGE':
      'LOCALHOST'}, None),
    # The user's file, though a debc_ros parent had chosen another.
    ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml', 'DEBC_ROS_FASTDDS_PROFILE': '/tmp/x.xml'},
     None),
    # The parent's choice is undone; the user's file (Fast DDS 3's variable) is left alone.
    ({'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/mine.xml', 'FASTRTPS_DEFAULT_PROFILES_FILE': '/a.xml',
      'DEBC_ROS_FASTDDS_PROFILE': '/a.xml'}, 'undone'),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}, 'file'),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'}, 'file'),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}, 'localhost'),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'localhost', 'ROS_STATIC_PEERS': '10.0.0.5; host-b'},
     'localhost'),
    ({'ROS_LOCALHOST_ONLY': '1'}, 'localhost'),
])
def test_the_fast_dds_profile_is_a_default_only(environ, expected, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    given = dict(environ)
    path = runtime.default_dds_profile(given)
    assert (path is not None) is (expected not in (None, 'undone'))
    if expected is None:
        assert given == environ
    elif expected == 'undone':
        assert given == {'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}
    elif expected == 'file':
        assert path == str(runtime.FASTDDS_PROFILE)
        assert given == {**environ, 'FASTRTPS_DEFAULT_PROFILES_FILE': path,
                         'DEBC_ROS_FASTDDS_PROFILE': path}
    else:
        peers = [p.strip() for p in environ.get('ROS_STATIC_PEERS', '').split(';') if p]
        assert Path(path).read_text() == runtime.dds_profile_text(peers)
        replaced = {name: environ.get(name)
                    for name in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY')}
        rest = {k: v for k, v in environ.items() if k not in replaced}
        assert given == {**rest, 'FASTRTPS_DEFAULT_PROFILES_FILE': path,
                         'DEBC_ROS_FASTDDS_PROFILE': path,
                         'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
                         'DEBC_ROS_DISCOVERY_RANGE': json.dumps(replaced)}
    # A profile in the working directory is Fast DDS's own default: it is left to apply.
    (tmp_path / 'DEFAULT_FASTRTPS_PROFILES.xml').write_text('<profiles/>')
    assert runtime.default_dds_profile({}) is None


_NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _seconds(element) -> float:
    return int(element.findtext('p:sec', namespaces=_NS)) + \
        int(element.findtext('p:nanosec', namespaces=_NS)) / 1e9


def test_the_fast_dds_profile_is_udp_only_with_faster_discovery():
    # No shared-memory transport: a participant without one never opens another process's
    # port, whose health check stalls every publisher (eProsima/Fast-DDS#6535). Fast DDS uses
    # only the user transports when the built-in ones are off.
    import xml.etree.ElementTree as ET
    root = ET.parse(runtime.FASTDDS_PROFILE).getroot()
    declared = [(d.findtext('p:transport_id', namespaces=_NS),
                 d.findtext('p:type', namespaces=_NS))
                for d in root.iterfind('p:transport_descriptors/p:transport_descriptor', _NS)]
    assert [kind for _, kind in declared] == ['UDPv4']
    (participant,) = root.iterfind('p:participant', _NS)
    assert participant.get('is_default_profile') == 'true'
    rtps = participant.find('p:rtps', _NS)
    assert rtps.findtext('p:useBuiltinTransports', namespaces=_NS) == 'false'
    used = [t.text for t in rtps.iterfind('p:userTransports/p:transport_id', _NS)]
    assert used == [name for name, _ in declared]
    # A node that starts late is announced every 1 s (Fast DDS: 3 s) and ten times at 100 ms,
    # and a reliable writer's heartbeat, which a new reader waits for, comes every 100 ms.
    discovery = rtps.find('p:builtin/p:discovery_config', _NS)
    assert _seconds(discovery.find('p:leaseAnnouncement', _NS)) == 1.0
    initial = discovery.find('p:initialAnnouncements', _NS)
    assert int(initial.findtext('p:count', namespaces=_NS)) == 10
    assert _seconds(initial.find('p:period', _NS)) == 0.1
    (writer,) = root.iterfind('p:data_writer', _NS)
    assert writer.get('is_default_profile') == 'true'
    assert _seconds(writer.find('p:times/p:heartbeatPeriod', _NS)) == 0.1


def test_the_localhost_profile_writes_out_rmws_localhost_discovery():
    # What rmw_fastrtps (Jazzy) sets under LOCALHOST, less its shared-memory transport.
    import xml.etree.ElementTree as ET
    whole = ET.parse(runtime.FASTDDS_PROFILE).getroot()
    root = ET.fromstring(runtime.dds_profile_text(['10.0.0.5']))
    builtin = root.find('p:participant/p:rtps/p:builtin', _NS)
    peers = [e.findtext('p:address', namespaces=_NS)
             for e in builtin.iterfind('p:initialPeersList/p:locator/p:udpv4', _NS)]
    assert peers == ['127.0.0.1', '10.0.0.5']
    (unicast,) = builtin.iterfind('p:metatrafficUnicastLocatorList/p:locator/*', _NS)
    assert unicast.tag.endswith('}udpv4') and list(unicast) == []   # any address, any port
    assert builtin.find('p:metatrafficMulticastLocatorList', _NS) is None   # no multicast
    (udp,) = root.iterfind('p:transport_descriptors/p:transport_descriptor', _NS)
    assert udp.findtext('p:type', namespaces=_NS) == 'UDPv4'
    assert udp.findtext('p:maxInitialPeersRange', namespaces=_NS) == '32'
    # Everything else is the file's: transports in use, discovery and the writers' heartbeat.
    for path in ('p:participant/p:rtps/p:userTransports',
                 'p:participant/p:rtps/p:useBuiltinTransports',
                 'p:participant/p:rtps/p:builtin/p:discovery_config', 'p:data_writer'):
        assert ET.tostring(root.find(path, _NS)) == ET.tostring(whole.find(path, _NS))


def test_a_generated_profile_is_written_once():
    first, second = {'ROS_LOCALHOST_ONLY': '1'}, {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    path = runtime.default_dds_profile(first)
    assert runtime.default_dds_profile(second) == path
    assert Path(path).read_text() == runtime.dds_profile_text()
    assert not list(Path(path).parent.glob(f'{Path(path).name}.*'))   # no partial file left


@pytest.mark.parametrize('localhost', [False, True])
def test_a_child_of_a_debc_ros_process_makes_its_own_choice(localhost, tmp_path, monkeypatch):
    # The experiment's monitor chooses its profile, then starts the nodes with its environment:
    # each node decides again from the user's settings, which the monitor's choice replaced.
    user = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'} if localhost else {}
    parent = dict(user)
    path = runtime.default_dds_profile(parent)
    child = dict(parent)
    assert runtime.default_dds_profile(child) == path
    assert child == parent
    grandchild = dict(child)
    assert runtime.default_dds_profile(grandchild) == path and grandchild == parent
    # A child that leaves Fast DDS alone (its own profile in its working directory) runs with
    # the user's settings, not the parent's choice.
    (tmp_path / 'DEFAULT_FASTRTPS_PROFILES.xml').write_text('<profiles/>')
    monkeypatch.chdir(tmp_path)
    assert runtime.default_dds_profile(child) is None
    assert child == user
    # And a user's file given in the child wins over the inherited choice.
    child = dict(parent, FASTRTPS_DEFAULT_PROFILES_FILE='/etc/mine.xml')
    assert runtime.default_dds_profile(child) is None
    assert child == parent | {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}


def test_without_a_writable_temporary_directory_fast_dds_keeps_its_defaults(tmp_path,
                                                                            monkeypatch):
    import tempfile
    blocker = tmp_path / 'not_a_directory'
    blocker.write_text('')
    monkeypatch.setattr(tempfile, 'tempdir', str(blocker))
    given = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    assert runtime.default_dds_profile(given) is None
    assert given == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    # Nor a parent's choice, which was not made for this process.
    given = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT', 'FASTRTPS_DEFAULT_PROFILES_FILE':
             '/a', 'DEBC_ROS_FASTDDS_PROFILE': '/a',
             'DEBC_ROS_DISCOVERY_RANGE': '{"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", '
                                         '"ROS_LOCALHOST_ONLY": null}'}
    assert runtime.default_dds_profile(given) is None
    assert given == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


def test_a_wake_up_latency_request_is_the_value_written_and_lasts_while_open(tmp_path):
    # The kernel reads one native 32-bit integer (us) per open file of /dev/cpu_dma_latency.
    device = tmp_path / 'cpu_dma_latency'
    device.write_bytes(b'')
    fd, error = runtime.hold_wakeup_latency(7, device)
    assert error is None and fd is not None
    try:
        assert device.read_bytes() == struct.pack('=i', 7)
        os.fstat(fd)   # still open: the request holds until the descriptor is closed
    finally:
        os.close(fd)
    fd, error = runtime.hold_wakeup_latency(0, tmp_path / 'missing' / 'cpu_dma_latency')
    assert fd is None and error.startswith('FileNotFoundError: ')


def test_help_flag_before_ros_args_only():
    assert wants_help(['--help'])
    assert wants_help(['-h', '--ros-args'])
    assert not wants_help(['--ros-args', '-p', 'x:=1', '--help'])


SPECS = (
    ParamSpec('gain', 2.0, 'a gain', 0.0, 10.0),
    ParamSpec('count', 3, 'a count', 1, 5),
    ParamSpec('name', 'a', 'a choice', choices=('a', 'b')),
    ParamSpec('fixed', 1.0, 'fixed at start', read_only=True),
    ParamSpec('values', [], 'a list', 0.0, None),
)


def test_schema_declares_ranges_and_guards_changes(context):
    node = Node('schema_test', context=context,
                parameter_overrides=[Parameter('ns.values', value=[1, 2])])
    try:
        params = NodeParameters(node)
        values = params.declare(SPECS, 'ns.')
        params.install()
        assert values['values'] == [1.0, 2.0]
        described = node.describe_parameter('ns.gain')
        assert described.description == 'a gain'
        assert described.floating_point_range[0].to_value == 10.0
        assert node.describe_parameter('ns.count').integer_range[0].from_value == 1
        assert node.describe_parameter('ns.fixed').read_only

        def refused(name, value):
            result = node.set_parameters([Parameter(name, value=value)])[0]
            return None if result.successful else result.reason
        assert refused('ns.gain', 11.0) and refused('ns.gain', -1.0)
        assert 'one of' in refused('ns.name', 'c')
        assert 'read-only' in refused('ns.fixed', 2.0)
        assert 'below' in refused('ns.values', [1.0, -1.0])
        assert refused('ns.count', 9)
        assert params['ns.gain'] == 2.0
        assert refused('ns.gain', 4) is None
        assert node.get_parameter('ns.gain').value == 4.0 and params['ns.gain'] == 4.0
        assert refused('ns.values', []) is None and params['ns.values'] == []
    finally:
        node.destroy_node()


def test_a_whole_request_check_can_refuse(context):
    node = Node('check_test', context=context)
    try:
        params = NodeParameters(node)
        params.declare(SPECS[:1])

        def check(changes):
            if changes.get('gain') == 3.0:
                raise ParameterError('three is unlucky')
        params.add_check(check)
        seen = []
        params.add_listener(seen.append)
        params.install()
        result = node.set_parameters([Parameter('gain', value=3.0)])[0]
        assert not result.successful and result.reason == 'three is unlucky'
        assert node.set_parameters([Parameter('gain', value=5.0)])[0].successful
        assert seen == [{'gain': 5.0}]
    finally:
        node.destroy_node()


def plant(context, mode='lockstep', **overrides):
    return PlantSimulator(context=context, parameter_overrides=[
        Parameter('mode', value=mode), *(Parameter(k, value=v) for k, v in overrides.items())])


def test_custom_disturbance_is_built_from_the_lists(context):
    node = plant(context, **{
        'case': 'custom',
        'disturbance.phi.amplitudes': [20.0, 25.0], 'disturbance.phi.frequencies': [0.5, 1.0],
        'disturbance.ell.amplitudes': [20.0, 25.0], 'disturbance.ell.frequencies': [0.5, 1.0],
        'disturbance.ell.constant': 1.5})
    try:
        paper = disturbance_case('disturbed')
        for t in (0.0, 0.1234, 1.7):
            d1, d2 = node.loop.disturbance(t)
            assert d1 == pytest.approx(paper(t)[0]) and d2 == pytest.approx(paper(t)[1] + 1.5)
    finally:
        node.destroy_node()


@pytest.mark.parametrize('overrides, fragment', [
    ({'x0': [3.0, 0.0, -1.0, 0.0]}, 'ell'),
    ({'x0': [3.0, 0.0, 1.0]}, 'x0 must have 4'),
    ({'case': 'custom', 'disturbance.phi.amplitudes': [1.0]}, 'differ in length'),
    ({'arm.mass': 0.0}, 'arm.mass'),
    ({'case': 'windy'}, 'one of'),
])
def test_invalid_start_parameters_stop_the_node(context, overrides, fragment):
    with pytest.raises(ParameterError, match=fragment):
        plant(context, **overrides)


def test_generator_and_controller_refuse_bad_start_values(context):
    with pytest.raises(ParameterError, match='length reference'):
        TrajectoryGenerator(context=context, parameter_overrides=[
            Parameter('ell.amplitude', value=2.0)])
    with pytest.raises(ParameterError):
        ControllerNode(context=context, parameter_overrides=[
            Parameter('mode', value='lockstep'), Parameter('debc.q11', value=-1.0)])


def test_controller_keeps_resent_references_it_missed(context):
    """A window re-sent at start-up fills in the samples its first copy lost, each once."""
    node = ControllerNode(context=context,
                          parameter_overrides=[Parameter('mode', value='lockstep')])
    try:
        ref = SinusoidReference()
        for k in [*range(20, 51), *range(0, 51), 60, 55]:
            node._on_reference(conv.reference_msg(k / 1000, ref(k / 1000)))
        stamps = [stamp for stamp, _ in node.loop.references]
        assert stamps == [k * 1_000_000 for k in [*range(51), 55, 60]]
    finally:
        node.destroy_node()


def test_wire_bytes_are_the_messages_rclpy_would_publish():
    """The per-sample topics are built and read as CDR bytes; they must mean the same."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    x, u, stamp = (3.1, 0.2, 1.05, -0.3), (12.5, -7.25), 1_234_567_890_123
    msg = deserialize_message(conv.joint_state_cdr(stamp, x, u), JointState)
    assert conv.time_to_ns(msg.header.stamp) == stamp and list(msg.name) == ['phi', 'ell']
    assert list(msg.position) == [x[0], x[2]] and list(msg.velocity) == [x[1], x[3]]
    assert list(msg.effort) == list(u)
    assert len(conv.joint_state_cdr(stamp, x, u)) == conv.JOINT_STATE_SIZE
    assert conv.state_from_cdr(conv.joint_state_cdr(stamp, x, u)) == (stamp, x)
    # Another publisher's layout (names swapped, a frame id) is read by name.
    other = JointState(name=['ell', 'phi'], position=[x[2], x[0]], velocity=[x[3], x[1]])
    other.header.frame_id = 'base'
    other.header.stamp = conv.ns_to_time(stamp)
    assert conv.state_from_cdr(serialize_message(other)) == (stamp, x)
    with pytest.raises(ValueError, match='not finite'):
        conv.state_from_cdr(conv.joint_state_cdr(stamp, (math.nan, 0.0, 1.0, 0.0), u))
    command = deserialize_message(conv.command_cdr(*u), Float64MultiArray)
    assert list(command.data) == list(u) and not command.layout.dim
    assert conv.command_from_cdr(conv.command_cdr(*u)) == u
    three = Float64MultiArray(data=[1.0, 2.0, 3.0])
    with pytest.raises(conv.CommandLengthError):
        conv.command_from_cdr(serialize_message(three))
    with pytest.raises(conv.CommandValueError):
        conv.command_from_cdr(conv.command_cdr(math.inf, 0.0))


def test_realtime_controller_withholds_a_command_past_the_plants_deadline(context):
    """A state whose command the plant would take too late is not answered: no law step."""
    from debc_ros.contract import PLANT_STATUS_LABELS, PlantState
    node = ControllerNode(context=context)
    sent = []
    node._cmd_pub.publish = sent.append
    try:
        period = 1_000_000
        now = node.wall.now().nanoseconds // period * period
        origin = now - 500 * period
        status = dict.fromkeys(PLANT_STATUS_LABELS, 0.0)
        status.update(state=float(PlantState.RUNNING), origin=origin / 1e9, latch_delay=9e-4)
        node._on_status(conv.fill_stamped(conv.stamped_array_msg(PLANT_STATUS_LABELS),
                                          now / 1e9, [status[k] for k in PLANT_STATUS_LABELS]))
        ref = SinusoidReference()
        node._on_reference(conv.reference_window_msg(
            [(k / 1000, ref(k / 1000)) for k in range(495, 2000)]))
        x = (0.1, 0.0, 1.0, 0.0)
        # 3 periods old: its deadline (stamp + 1.9 periods) has passed.
        node._on_state(conv.joint_state_cdr(now - 3 * period, x, (0.0, 0.0)))
        assert sent == [] and node.loop.counts['withheld'] == 1 and node.loop.samples == 0
        assert node.law is None   # not even started: the first law step is a state in time
        # A reference arriving again does not make it answered (or counted) twice.
        node._on_reference(conv.reference_window_msg([(0.4971, ref(0.4971))]))
        assert sent == [] and node.loop.counts['withheld'] == 1
        # Its successor, stamped 1 s ahead, is in time.
        node._on_state(conv.joint_state_cdr(now + 1000 * period, x, (0.0, 0.0)))
        assert len(sent) == 1 and node.loop.counts['withheld'] == 1 and node.loop.samples == 1
        # A plant that does not say when it stops waiting gets every command.
        del status['latch_delay']
        labels = tuple(status)
        node._on_status(conv.fill_stamped(conv.stamped_array_msg(labels), now / 1e9,
                                          [status[k] for k in labels]))
        node._on_state(conv.joint_state_cdr(now + 1001 * period, x, (0.0, 0.0)))
        assert len(sent) == 2 and node.loop.counts['withheld'] == 1
    finally:
        # The first sample started the sampled-data check in a thread: let it finish first.
        deadline = time.monotonic() + 30.0
        while node._check is None and time.monotonic() < deadline:
            time.sleep(0.01)
        node.destroy_node()


def test_lockstep_controller_resends_a_first_command_the_plant_never_got(context, monkeypatch):
    """x_0 still re-sent a second after its command went out: the same bytes again, once."""
    from debc_ros.nodes import controller
    node = ControllerNode(context=context,
                          parameter_overrides=[Parameter('mode', value='lockstep')])
    sent = []
    node._cmd_pub.publish = sent.append
    node._cmd_pub.get_subscription_count = lambda: 1
    clock = [100.0]
    monkeypatch.setattr(controller.time, 'perf_counter', lambda: clock[0])
    try:
        ref = SinusoidReference()
        node._on_reference(conv.reference_window_msg([(k / 1000, ref(k / 1000))
                                                      for k in range(20)]))
        x0 = conv.joint_state_cdr(0, (math.pi, 0.0, 1.0, 0.0), (0.0, 0.0))
        node._on_state(x0)
        assert len(sent) == 1 and node.loop.samples == 1
        # The plant re-sends x_0 every 50 ms until a command comes: in flight, not lost.
        for _ in range(19):
            clock[0] += 0.05
            node._on_state(x0)
        assert len(sent) == 1 and node.loop.counts['resent'] == 0
        clock[0] += 0.06   # over 1 s after the command: lost
        node._on_state(x0)
        assert sent == [sent[0], sent[0]] and node.loop.counts['resent'] == 1
        assert node.loop.samples == 1   # the law ran once
        clock[0] += 0.05
        node._on_state(x0)
        assert len(sent) == 2   # the next re-send waits another second
        node._on_state(conv.joint_state_cdr(1_000_000, (math.pi, 0.0, 1.0, 0.0), (0.0, 0.0)))
        assert len(sent) == 3 and node.loop.samples == 2 and node.loop.counts['resent'] == 1
    finally:
        deadline = time.monotonic() + 30.0
        while node._check is None and time.monotonic() < deadline:
            time.sleep(0.01)
        node.destroy_node()
