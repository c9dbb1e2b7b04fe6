"""GameMarkers' bytes, written in place, against the MarkerArray they stand for (read back by
rclpy; compared as messages, since rclpy leaves its padding bytes unset)."""

import numpy as np
from builtin_interfaces.msg import Time
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from rlgl_world.core.referee import Status
from rlgl_world.core.scenario_file import load_scenario
from rlgl_world.ros.markers import GameMarkers

SCENARIOS = {n: load_scenario(robots=n) for n in (1, 22, 100)}
coordinates = st.floats(allow_nan=False, allow_infinity=True)  # NaN: no message equals itself


@st.composite
def moments(draw):
    n = draw(st.sampled_from(sorted(SCENARIOS)))
    positions = np.array(draw(st.lists(coordinates, min_size=2 * n, max_size=2 * n))).reshape(n, 2)
    status = np.array(
        draw(st.lists(st.sampled_from(Status.ALL), min_size=n, max_size=n)),
        dtype=np.int8,
    )
    stamp = Time(sec=draw(st.integers(0, 2**31 - 1)), nanosec=draw(st.integers(0, 999_999_999)))
    return n, positions, status, draw(st.booleans()), stamp


MARKERS = {n: GameMarkers(scenario) for n, scenario in SCENARIOS.items()}


@settings(max_examples=60, deadline=None)
@given(st.lists(moments(), min_size=1, max_size=3))
def test_the_bytes_are_those_of_the_message(sequence):
    """Call after call (each writes over the last one's bytes), the MarkerArray of that moment,
    as rclpy serializes it (as many bytes, the same message read back)."""
    for n, positions, status, green, stamp in sequence:
        markers = MARKERS[n]
        data = markers(positions, status, green, stamp)
        expected = serialize_message(markers.message(positions, status, green, stamp))
        assert len(data) == len(expected)
        # read back, both: colours are float32 on the wire, a message holds Python floats
        assert deserialize_message(data, MarkerArray) == deserialize_message(expected, MarkerArray)


def test_what_a_viewer_reads():
    markers = GameMarkers(SCENARIOS[22])
    positions = np.column_stack([np.arange(22.0), np.full(22, 3.5)])
    status = np.zeros(22, dtype=np.int8)
    status[4] = Status.ELIMINATED
    msg = deserialize_message(markers(positions, status, False, Time(sec=12)), MarkerArray)
    robots = [m for m in msg.markers if m.ns == 'robots']
    assert len(msg.markers) == 24 and {m.header.stamp.sec for m in msg.markers} == {12}
    assert [[m.pose.position.x, m.pose.position.y] for m in robots] == positions.tolist()
    assert [m.type for m in robots] == [
        Marker.CUBE if i == 4 else Marker.CYLINDER for i in range(22)
    ]
    assert robots[4].color.r == np.float32(0.35) and robots[0].color.g == np.float32(0.6)
    finish = next(m for m in msg.markers if m.ns == 'finish_line')
    assert finish.color.r == np.float32(0.9)  # red light
