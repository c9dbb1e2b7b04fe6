"""Every rlgl message type crosses DDS through rclpy unchanged; latched topics reach late
subscribers."""

import array
import importlib
import itertools
import math
from enum import Enum

import pytest
from hypothesis import given
from hypothesis import strategies as st
from ros_support import latched, reliable

from rlgl_msgs import msg as rlgl_msg

MESSAGE_TYPES = [
    'Light',
    'Schedule',
    'WorldState',
    'Command',
    'Verdict',
    'GameStats',
    'PlayerFailure',
]

_counter = itertools.count(1)


def filled(message_class):
    """An instance of message_class whose every field (nested ones too) differs from its "
    "default."""
    message = message_class()
    for name, type_name in message_class.get_fields_and_field_types().items():
        setattr(message, name, _value_for(type_name))
    return message


def _value_for(type_name):
    n = next(_counter)
    if type_name.startswith('sequence<'):
        element = type_name[len('sequence<') : -1]
        values = [_value_for(element) for _ in range(3)]
        typecode = {'double': 'd', 'float': 'f', 'uint16': 'H', 'uint32': 'I', 'uint64': 'Q'}.get(
            element
        )
        return array.array(typecode, values) if typecode else values
    if type_name in ('double', 'float'):
        return n + 0.25
    if type_name.startswith(('uint', 'int')) or type_name in ('octet', 'byte'):
        return n % 200 + 1
    if type_name == 'boolean':
        return True
    if type_name == 'string':
        return f'value {n}'
    if '/' in type_name:  # a nested message, e.g. 'geometry_msgs/Point'
        package, name = type_name.split('/')
        return filled(getattr(importlib.import_module(f'{package}.msg'), name))
    raise AssertionError(f'no test value for field type {type_name!r}')


@pytest.mark.parametrize('type_name', MESSAGE_TYPES)
def test_message_round_trip_over_dds(ros, type_name):
    message_class = getattr(rlgl_msg, type_name)
    sent = filled(message_class)
    if type_name == 'Light':
        sent.state, sent.next_change = rlgl_msg.Light.RED, math.inf
    received = []
    pub_node, sub_node = ros.node('round_trip_pub'), ros.node('round_trip_sub')
    publisher = pub_node.create_publisher(message_class, f'/test/{type_name.lower()}', reliable())
    sub_node.create_subscription(
        message_class, f'/test/{type_name.lower()}', received.append, reliable()
    )
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0), (
        'subscriber never matched'
    )
    publisher.publish(sent)
    assert ros.spin_until(lambda: received), f'no {type_name} received'
    assert received[0] is not sent
    assert received[0] == sent
    assert received[0] != message_class(), 'the test message must not be the default one'


def test_world_state_carries_every_robot(ros):
    n = 22
    sent = rlgl_msg.WorldState(
        step=42,
        time=0.42,
        id=list(range(1, n + 1)),
        x=[0.1 * i for i in range(n)],
        y=[25.0 - i for i in range(n)],
        vx=[-0.5 + 0.05 * i for i in range(n)],
        vy=[2.0 - 0.1 * i for i in range(n)],
        status=[
            rlgl_msg.WorldState.ELIMINATED if i % 5 == 0 else rlgl_msg.WorldState.PLAYING
            for i in range(n)
        ],
        accel_limit=[0.2 + 0.01 * i for i in range(n)],
        speed_limit=[1.5] * n,
        radius=[0.3] * n,
    )
    sent.header.stamp.nanosec = 420_000_000
    received = []
    publisher = ros.node('state_pub').create_publisher(
        rlgl_msg.WorldState, '/test/world_state', reliable()
    )
    ros.node('state_sub').create_subscription(
        rlgl_msg.WorldState, '/test/world_state', received.append, reliable()
    )
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    publisher.publish(sent)
    assert ros.spin_until(lambda: received)
    assert list(received[0].id) == list(range(1, n + 1))
    assert list(received[0].status)[:6] == [1, 0, 0, 0, 0, 1]
    assert received[0] == sent


def test_latched_schedule_reaches_a_late_subscriber(ros):
    schedule = rlgl_msg.Schedule(green_times=[0.0, 8.0, 16.0], red_times=[7.0, 15.0, math.inf])
    publisher = ros.node('doll_like').create_publisher(
        rlgl_msg.Schedule, '/test/schedule', latched()
    )
    publisher.publish(schedule)
    ros.spin_until(lambda: False, timeout=0.3)  # the publisher has been alone for a while
    received = []
    ros.node('late_player').create_subscription(
        rlgl_msg.Schedule, '/test/schedule', received.append, latched()
    )
    assert ros.spin_until(lambda: received), 'the late subscriber did not get the latched schedule'
    assert received[0] == schedule
    assert math.isinf(received[0].red_times[-1])


def test_volatile_late_subscriber_misses_the_schedule(ros):
    """The other half of the latching contract: transient_local is needed on both ends."""
    publisher = ros.node('doll_like').create_publisher(
        rlgl_msg.Schedule, '/test/schedule_volatile', latched()
    )
    publisher.publish(rlgl_msg.Schedule(green_times=[0.0], red_times=[math.inf]))
    ros.spin_until(lambda: False, timeout=0.3)
    received = []
    ros.node('late_volatile').create_subscription(
        rlgl_msg.Schedule, '/test/schedule_volatile', received.append, reliable()
    )
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    ros.spin_until(lambda: received, timeout=1.0)
    assert received == []


@pytest.mark.parametrize(
    'enum, message, prefix',
    [
        ('rlgl_player.nominal.Mode', 'Command', 'MODE_'),
        ('rlgl_player.qp.QPStatus', 'Command', 'QP_'),
        ('rlgl_world.core.referee.Status', 'WorldState', ''),
        ('rlgl_world.core.referee.VerdictKind', 'Verdict', ''),
        ('rlgl_doll.schedule.LightState', 'Light', ''),
    ],
)
def test_the_cores_codes_are_the_message_constants(enum, message, prefix):
    """Every code of the pure core is its message's constant, name for name and value for value."""
    module, _, name = enum.rpartition('.')
    codes = getattr(importlib.import_module(module), name)
    cls = getattr(rlgl_msg, message)
    constants = getattr(type(cls), f'_Metaclass_{message}__constants')
    if isinstance(codes, type) and issubclass(codes, Enum):
        members = {member.name: member.value for member in codes}
    else:  # a class of plain int constants (referee.Status)
        members = {k: v for k, v in vars(codes).items() if k.isupper() and type(v) is int}
    assert {
        key[len(prefix) :]: value for key, value in constants.items() if key.startswith(prefix)
    } == members


@given(st.floats(min_value=0.0, max_value=1e7, allow_nan=False))
def test_stamp_of_is_rclpys_time_of_the_seconds(seconds):
    """The doll's and world's stamps: what rclpy.time.Time(nanoseconds=...).to_msg() makes."""
    import rclpy.time

    from rlgl_doll.doll_node import stamp_of

    assert stamp_of(seconds) == rclpy.time.Time(nanoseconds=round(seconds * 1e9)).to_msg()
