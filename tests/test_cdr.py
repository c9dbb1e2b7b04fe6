"""rlgl_doll.cdr against rclpy's own serialization, both ways, and on bytes that are not a
message."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from rlgl_doll.cdr import Codec
from rlgl_msgs.msg import Command, GameStats, Verdict, WorldState

floats = st.floats(allow_nan=True, allow_infinity=True)
uint = {bits: st.integers(0, 2**bits - 1) for bits in (8, 16, 32, 64)}
# A CDR string ends at its first NUL (rclpy's own round trip drops the rest): none inside.
text = st.text(st.characters(exclude_characters='\x00'), max_size=12)


def fields_of(msg) -> dict:
    """Every field of a message (or of a decoded namedtuple) as plain Python, NaN as a string,
    so that two of them compare equal exactly when the messages are the same."""

    def plain(value):
        if hasattr(value, 'get_fields_and_field_types'):
            return fields_of(value)
        if hasattr(value, '_asdict'):
            return {k: plain(v) for k, v in value._asdict().items()}
        if isinstance(value, (list, tuple, np.ndarray)) or type(value).__name__ == 'array':
            return [plain(v) for v in list(value)]
        if isinstance(value, (float, np.floating)):
            return 'nan' if math.isnan(value) else float(value)
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        if isinstance(value, (int, np.integer)):
            return int(value)
        return value

    if hasattr(msg, 'get_fields_and_field_types'):
        return {name: plain(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    return plain(msg)


@st.composite
def world_states(draw):
    n = draw(st.integers(0, 30))
    arrays = {
        name: draw(st.lists(floats, min_size=n, max_size=n))
        for name in ('x', 'y', 'vx', 'vy', 'accel_limit', 'speed_limit', 'radius')
    }
    msg = WorldState(
        game_id=draw(uint[32]),
        step=draw(uint[64]),
        time=draw(floats),
        game_over=draw(st.booleans()),
        id=draw(st.lists(uint[16], min_size=n, max_size=n)),
        status=draw(st.lists(uint[8], min_size=n, max_size=n)),
        **arrays,
    )
    msg.header.stamp.sec = draw(st.integers(-(2**31), 2**31 - 1))
    msg.header.stamp.nanosec = draw(uint[32])
    msg.header.frame_id = draw(text)
    return msg


@st.composite
def commands(draw):
    n = draw(st.integers(0, 12))
    msg = Command(
        id=draw(uint[16]),
        game_id=draw(uint[32]),
        step=draw(uint[64]),
        light=draw(uint[8]),
        phase=draw(uint[32]),
        mode=draw(uint[8]),
        qp_status=draw(uint[8]),
        qp_iterations=draw(uint[32]),
        pair_ids=draw(st.lists(uint[16], min_size=n, max_size=n)),
        pair_h=draw(st.lists(floats, min_size=n, max_size=n)),
        pair_is_obstacle=draw(st.lists(st.booleans(), min_size=n, max_size=n)),
    )
    for name in (
        'time',
        'ux',
        'uy',
        'ux_nominal',
        'uy_nominal',
        'solve_time',
        'act_time',
        'h1_x',
        'h1_y',
        'h3_x',
        'h3_y',
        'h2_min',
        'h4_min',
    ):
        setattr(msg, name, draw(floats))
    return msg


MESSAGES = {WorldState: world_states(), Command: commands()}


@pytest.mark.parametrize('msg_class', [WorldState, Command])
def test_decode_reads_what_rclpy_wrote(msg_class):
    codec = Codec(msg_class)

    @given(MESSAGES[msg_class])
    def check(msg):
        assert fields_of(codec.decode(serialize_message(msg))) == fields_of(msg)

    check()


@pytest.mark.parametrize('msg_class', [WorldState, Command])
def test_rclpy_reads_what_encode_wrote(msg_class):
    codec = Codec(msg_class)

    @given(MESSAGES[msg_class])
    def check(msg):
        assert fields_of(deserialize_message(codec.encode(msg), msg_class)) == fields_of(msg)
        # and from a dict of the fields, as the nodes call it
        as_dict = {name: getattr(msg, name) for name in msg.get_fields_and_field_types()}
        as_dict['header'] = msg.header if msg_class is WorldState else None
        assert codec.encode(as_dict) == codec.encode(msg)

    check()


PAIR_FIELDS = ('pair_ids', 'pair_h', 'pair_is_obstacle')


def test_skipped_sequences_are_checked_not_read():
    """decode(data, skip): every other field as decode reads it, the skipped ones absent; bytes
    whose skipped sequence runs past the end are refused as without skip."""
    codec = Codec(Command)

    @given(commands())
    def check(msg):
        data = serialize_message(msg)
        read = fields_of(codec.decode(data, skip=frozenset(PAIR_FIELDS)))
        whole = fields_of(codec.decode(data))
        assert read == {k: v for k, v in whole.items() if k not in PAIR_FIELDS}

    check()
    msg = Command(id=1, pair_ids=[2, 3], pair_h=[0.5, 0.25], pair_is_obstacle=[True, False])
    end = len(codec.encode(msg))
    data = serialize_message(msg)
    for cut in range(end):
        with pytest.raises(ValueError, match='Command'):
            codec.decode(data[:cut], skip=frozenset(PAIR_FIELDS))


def test_other_flat_messages_round_trip():
    for msg in (
        Verdict(id=3, kind=1, step=40, speed=0.25, reason='moved on red'),
        GameStats(game_id=5, step=7, min_h2=-0.5, playing=20),
        Clock(),
    ):
        codec = Codec(type(msg))
        assert deserialize_message(codec.encode(msg), type(msg)) == msg
        assert fields_of(codec.decode(serialize_message(msg))) == fields_of(msg)


def test_a_message_with_fields_the_codec_does_not_cover_is_refused_when_made():
    with pytest.raises(TypeError, match=r'MarkerArray\.markers: field type .* not covered'):
        Codec(MarkerArray)


def sample(msg_class):
    if msg_class is WorldState:
        msg = WorldState(id=[1, 2], x=[0.0, 1.0], status=[0, 0])
        msg.header.frame_id = 'map'
        return msg
    return Command(id=1, pair_ids=[2], pair_h=[0.5])


@pytest.mark.parametrize('msg_class', [WorldState, Command])
def test_bytes_that_are_not_the_message_are_refused_by_type(msg_class):
    codec = Codec(msg_class)
    msg = sample(msg_class)
    data = serialize_message(msg)
    # every cut into the message (rclpy's bytes may run on past its end: padding); both
    # samples end in an empty sequence, i.e. its 4-byte length
    end = len(codec.encode(msg))
    for cut in range(end):
        with pytest.raises(ValueError, match=msg_class.__name__):
            codec.decode(data[:cut])
    with pytest.raises(ValueError, match='not little-endian CDR'):
        codec.decode(b'\x00\x00\x00\x00' + data[4:])
    # that sequence's length far past the end
    with pytest.raises(ValueError, match=msg_class.__name__):
        codec.decode(data[: end - 4] + b'\xff\xff\xff\x7f')
