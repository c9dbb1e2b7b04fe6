"""The game as visualization_msgs/MarkerArray, so RViz or Foxglove Studio shows a live or
recorded game: playground walls, the finish line coloured by the light, every robot as a
disk coloured by status. Frame `map`, metres, z up; the playground spans [0, Lx] x [0, Ly].
"""

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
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


class GameMarkers:
    """Walls, finish line and robots of one game, one MarkerArray per call.

    The message is built once and then updated in place: building 24 Markers cost the world
    about 0.7 ms each time at 22 robots, setting what changes about 0.1 ms."""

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

    def __call__(self, positions, status, green: bool, stamp) -> MarkerArray:
        """The game at one moment (positions (N, 2), status (N,)). The same message each call:
        serialize or publish it before the next."""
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
