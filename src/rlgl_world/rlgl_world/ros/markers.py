"""The game as visualization_msgs/MarkerArray, so RViz or Foxglove Studio shows a live or
recorded game: playground walls, the finish line coloured by the light, every robot as a
disk coloured by status. Frame `map`, metres, z up; the playground spans [0, Lx] x [0, Ly].
"""

import struct

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from rclpy.serialization import serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from rlgl_world.core.referee import Status

FRAME = 'map'
WALL_GRAY = ColorRGBA(r=0.5, g=0.5, b=0.5, a=1.0)
LIGHT_COLOURS = {
    True: ColorRGBA(r=0.1, g=0.75, b=0.2, a=1.0),
    False: ColorRGBA(r=0.9, g=0.1, b=0.1, a=1.0),
}
STATUS_COLOURS = {
    Status.ELIMINATED: ColorRGBA(r=0.35, g=0.35, b=0.35, a=1.0),
    Status.FINISHED: ColorRGBA(r=0.2, g=0.4, b=0.9, a=1.0),
}
PLAYING_COLOUR = ColorRGBA(r=1.0, g=0.6, b=0.0, a=1.0)


def _line(marker_id: int, ns: str, points, colour: ColorRGBA, width: float, stamp) -> Marker:
    m = Marker(ns=ns, id=marker_id, type=Marker.LINE_STRIP, action=Marker.ADD, color=colour)
    m.header.frame_id, m.header.stamp = FRAME, stamp
    m.pose.orientation.w = 1.0
    m.scale.x = width
    m.points = [Point(x=float(x), y=float(y)) for x, y in points]
    return m


def _rgba(colour: ColorRGBA) -> tuple:
    return (colour.r, colour.g, colour.b, colour.a)


def _offsets(data: bytes, patterns, what: str) -> np.ndarray:
    """Where each pattern (bytes) is in data, each found exactly once."""
    found = []
    for pattern in patterns:
        at = data.find(pattern)
        if at < 0 or data.find(pattern, at + 1) >= 0:
            raise RuntimeError(f'markers: the {what} sentinel is not in the bytes exactly once')
        found.append(at)
    return np.array(found, dtype=np.intp)


class GameMarkers:
    """Walls, finish line and robots of one game.

    ``message(...)`` builds the MarkerArray of a moment; ``__call__(...)`` gives its CDR bytes.
    Those are serialized once: what changes from call to call (stamps, the finish line's colour,
    each robot's position, shape and colour) is written into them at offsets found when the
    GameMarkers is made (the strings and sequences never change length, so neither does the
    layout). Serializing the MarkerArray cost the world 270 us at 22 robots and 4.8 ms at 456
    each time, the writes a few microseconds (tests/test_markers.py: the same bytes)."""

    def __init__(self, scenario):
        lx, ly, gy = scenario.width, scenario.length, scenario.finish_y
        stamp = Time()
        self._walls = _line(
            0, 'walls', [(0, 0), (lx, 0), (lx, ly), (0, ly), (0, 0)], WALL_GRAY, 0.1, stamp
        )
        self._finish = _line(1, 'finish_line', [(0, gy), (lx, gy)], PLAYING_COLOUR, 0.15, stamp)
        self._robots = []
        for i in range(scenario.n_robots):
            robot = Marker(ns='robots', id=10 + i, action=Marker.ADD)
            robot.header.frame_id = FRAME
            robot.pose.position.z = 0.05
            robot.pose.orientation.w = 1.0
            robot.scale.x = robot.scale.y = 2 * scenario.radius
            robot.scale.z = 0.1
            self._robots.append(robot)
        self._message = MarkerArray(markers=[self._walls, self._finish, *self._robots])
        self._find_offsets()
        # colour of each status value (a row each; PLAYING and FAULT: PLAYING_COLOUR)
        self._status_rgba = np.array(
            [_rgba(STATUS_COLOURS.get(s, PLAYING_COLOUR)) for s in range(max(Status.ALL) + 1)],
            dtype='<f4',
        )
        self._light_rgba = {g: np.array(_rgba(c), dtype='<f4') for g, c in LIGHT_COLOURS.items()}

    def _find_offsets(self) -> None:
        """Serialize the message once with a distinct sentinel in every field that changes, and
        find where each one went."""
        markers = self._message.markers
        n = len(self._robots)
        for m, marker in enumerate(markers):
            marker.header.stamp = Time(sec=1_000_000_000 + m, nanosec=999_000_000 - m)
        self._finish.color = ColorRGBA(r=-1.0, g=-2.0, b=-3.0, a=-4.0)
        for i, robot in enumerate(self._robots):
            robot.type = 1_000_000 + i
            robot.color = ColorRGBA(r=1e6 + i, g=2e6 + i, b=3e6 + i, a=4e6 + i)
            robot.pose.position.x, robot.pose.position.y = 1e12 + i, 2e12 + i
        data = serialize_message(self._message)
        self._stamp_at = _offsets(
            data,
            [struct.pack('<iI', 1_000_000_000 + m, 999_000_000 - m) for m in range(len(markers))],
            'stamp',
        )
        self._finish_colour_at = _offsets(data, [struct.pack('<4f', -1, -2, -3, -4)], 'colour')
        ids = [robot.id for robot in self._robots]
        self._type_at = 4 + _offsets(
            data,
            [struct.pack('<iii', ids[i], 1_000_000 + i, Marker.ADD) for i in range(n)],
            'type',
        )
        self._x_at = _offsets(data, [struct.pack('<d', 1e12 + i) for i in range(n)], 'x')
        self._y_at = _offsets(data, [struct.pack('<d', 2e12 + i) for i in range(n)], 'y')
        self._colour_at = _offsets(
            data,
            [struct.pack('<4f', 1e6 + i, 2e6 + i, 3e6 + i, 4e6 + i) for i in range(n)],
            'colour',
        )
        self._bytes = np.frombuffer(bytearray(data), dtype=np.uint8)

    def message(self, positions, status, green: bool, stamp) -> MarkerArray:
        """The game at one moment (positions (N, 2), status (N,)). The same object each call."""
        self._walls.header.stamp = self._finish.header.stamp = stamp
        self._finish.color = LIGHT_COLOURS[bool(green)]
        for robot, (x, y), s in zip(
            self._robots, positions.tolist(), status.tolist(), strict=True
        ):
            robot.header.stamp = stamp
            robot.type = Marker.CUBE if s == Status.ELIMINATED else Marker.CYLINDER
            robot.color = STATUS_COLOURS.get(s, PLAYING_COLOUR)
            robot.pose.position.x, robot.pose.position.y = x, y
        return self._message

    def __call__(self, positions, status, green: bool, stamp) -> bytes:
        """The CDR bytes of ``message(positions, status, green, stamp)``."""
        out = self._bytes
        status = np.asarray(status, dtype=np.intp)
        stamp_bytes = np.frombuffer(struct.pack('<iI', stamp.sec, stamp.nanosec), np.uint8)
        _put(out, self._stamp_at, stamp_bytes)
        _put(out, self._finish_colour_at, self._light_rgba[bool(green)].view(np.uint8))
        shapes = np.where(status == Status.ELIMINATED, Marker.CUBE, Marker.CYLINDER)
        _put(out, self._type_at, shapes.astype('<i4').view(np.uint8).reshape(-1, 4))
        _put(out, self._colour_at, self._status_rgba[status].view(np.uint8))
        positions = np.asarray(positions, dtype='<f8')
        _put(out, self._x_at, np.ascontiguousarray(positions[:, 0]).view(np.uint8).reshape(-1, 8))
        _put(out, self._y_at, np.ascontiguousarray(positions[:, 1]).view(np.uint8).reshape(-1, 8))
        return out.tobytes()


def _put(out: np.ndarray, offsets: np.ndarray, values: np.ndarray) -> None:
    """out[offsets[k] : offsets[k] + w] = values[k] (values (K, w), or (w,) for every k)."""
    width = values.shape[-1]
    out[offsets[:, None] + np.arange(width)] = values
