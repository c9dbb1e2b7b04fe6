"""The player node: one robot's controller as a ROS 2 node, in its own namespace.

Run as ``/player_NN/player``: it hears the schedule and the light (both latched), the
world's state of every robot, and its own parameters (the fields of PlayerParams, as
ROS parameters); for each world step it publishes its command on ``cmd`` (so
``/player_NN/cmd``). It acts on step k only once it holds the doll's light for t_k, so
the light every command records is the one the doll published for that time.
"""

import time
import traceback
from dataclasses import fields

import rclpy
from rclpy.node import Node

from rlgl_doll import topics
from rlgl_doll.cdr import Codec
from rlgl_doll.doll_node import schedule_from_message
from rlgl_doll.entry import run_node, startup_parameter
from rlgl_doll.qos import qos
from rlgl_msgs.msg import Command, Light, PlayerFailure, WorldState
from rlgl_msgs.msg import Schedule as ScheduleMsg
from rlgl_player.controller import Crowd, Player
from rlgl_player.params import PlayerParams

# /world/state in and Command out as CDR bytes (rlgl_doll.cdr: the graph's main cost otherwise).
STATE_CODEC = Codec(WorldState)
COMMAND_CODEC = Codec(Command)
# Light's constants as plain ints: the generated class serves each through a metaclass property.
GREEN, RED = Light.GREEN, Light.RED

# A robot's own values have no default; their types, for the parameters that must be given.
REQUIRED = {
    'robot_id': rclpy.Parameter.Type.INTEGER,
    'accel_limit': rclpy.Parameter.Type.DOUBLE,
    'speed_limit': rclpy.Parameter.Type.DOUBLE,
    'eta': rclpy.Parameter.Type.DOUBLE,
}


class ParsedState:
    """One /world/state: its fields (``state``), the Crowd of every robot in it, each robot's
    index, and the ids of the robots that do not act (eliminated or faulted). Eliminated robots
    are obstacles, faulted ones moving obstacles; the finished ones are marked (they pick parking
    slots)."""

    __slots__ = ('state', 'crowd', 'index', 'not_acting')

    def __init__(self, data: bytes):
        """ValueError naming what is wrong for bytes that are not a well-formed WorldState."""
        self.state = state = STATE_CODEC.decode(data)
        status = state.status
        eliminated, faulted = status == WorldState.ELIMINATED, status == WorldState.FAULT
        try:
            self.crowd = Crowd(
                state.id.astype(int),
                state.x,
                state.y,
                state.vx,
                state.vy,
                state.accel_limit,
                eliminated,
                status == WorldState.FINISHED,
                faulted,
            )
        except ValueError as exc:
            raise ValueError(f'world state {state.step}: {exc}') from None
        ids = state.id.tolist()
        self.index = dict(zip(ids, range(len(ids))))
        self.not_acting = frozenset(state.id[eliminated | faulted].tolist())


_last_parsed: tuple[bytes, ParsedState] | None = None


def parse_state(data: bytes) -> ParsedState:
    """ParsedState(data), shared: every player node of a process hears the same bytes each step,
    and one parse serves them all (its arrays are read-only views of the bytes, so no player
    can change what another one reads)."""
    global _last_parsed
    if _last_parsed is None or _last_parsed[0] != data:
        _last_parsed = (data, ParsedState(data))
    return _last_parsed[1]


def command_fields(robot_id: int, state, light: Light, result, act_time: float) -> dict:
    """The fields of the Command answering state with a ControlResult of the core and its
    diagnostics (numpy scalars as they are: the codec packs them like Python's)."""
    u, u_nominal, qp = result.u, result.u_nominal, result.qp
    return {
        'id': robot_id,
        'game_id': state.game_id,
        'step': state.step,
        'time': state.time,
        'light': light.state,
        'phase': light.phase,
        'ux': u[0],
        'uy': u[1],
        'ux_nominal': u_nominal[0],
        'uy_nominal': u_nominal[1],
        'mode': result.mode,
        'qp_status': qp.status,
        'qp_iterations': qp.iterations,
        'solve_time': qp.solve_time,
        'act_time': act_time,
        'h1_x': result.h1[0],
        'h1_y': result.h1[1],
        'h3_x': result.h3[0],
        'h3_y': result.h3[1],
        'h2_min': result.h2_min,
        'h4_min': result.h4_min,
        'pair_ids': result.pair_ids,
        'pair_h': result.pair_h,
        'pair_is_obstacle': result.pair_obstacle,
    }


class PlayerNode(Node):
    def __init__(self, **kwargs):
        # No parameter services: its parameters are read-only and fixed at start-up (the
        # launcher's parameters file), and 6 services a player made node creation 4 times slower
        # (27 against 6.4 ms of CPU each, measured) and added 6 N endpoints to discover.
        kwargs.setdefault('start_parameter_services', False)
        super().__init__('player', **kwargs)
        values = {
            f.name: startup_parameter(self, f.name, REQUIRED.get(f.name, f.default))
            for f in fields(PlayerParams)
        }
        missing = [name for name in REQUIRED if values[name] is None]
        if missing:
            raise ValueError(
                f'{self.get_fully_qualified_name()}: parameter(s) {missing} must be set'
            )
        self.params = PlayerParams(**values)
        # The game to play (WorldState.game_id); 0: the first one heard.
        self.game_id = startup_parameter(self, 'game_id', 0)
        self.robot_id = self.params.robot_id
        self.controller = None
        self.game_over = False
        self.in_play = False  # the latest state of its game has its robot acting
        self.failure = None  # why this player acts no more (a callback raised), or None
        self._failure_pub = None  # made on failure only: a game without one has no such endpoint
        self._lights = {}  # (phase k, Light.state) -> Light, every light heard
        self._pending = None  # the latest WorldState not yet answered
        self._cmd_pub = self.create_publisher(
            Command, topics.COMMAND_NAME, qos(topics.command_topic(self.robot_id))
        )
        self.create_subscription(
            ScheduleMsg,
            topics.SCHEDULE.name,
            self._reporting_failure(self._on_schedule),
            qos(topics.SCHEDULE),
        )
        # Depth 10: lights that arrive before the state they belong to are all kept.
        self.create_subscription(
            Light,
            topics.LIGHT.name,
            self._reporting_failure(self._on_light),
            qos(topics.LIGHT, depth=10),
        )
        self.create_subscription(
            WorldState,
            topics.STATE.name,
            self._reporting_failure(self._on_state),
            qos(topics.STATE),
            raw=True,
        )

    def _reporting_failure(self, callback):
        """callback, with an exception it raises reported as this robot's failure: left to the
        executor, it would end the spin of every node in the process, and the world would learn
        of it only at the step timeout, without the message."""

        def reported(msg):
            try:
                callback(msg)
            except Exception as exc:
                self._fail(f'player raised {type(exc).__name__}: {exc}')

        return reported

    def _fail(self, reason: str) -> None:
        self.get_logger().error(f'{reason}; acting no more\n{traceback.format_exc()}')
        self.failure, self._pending = reason, None
        if self._failure_pub is None:
            self._failure_pub = self.create_publisher(
                PlayerFailure, topics.PLAYER_FAILURES.name, qos(topics.PLAYER_FAILURES)
            )
            self._failure_pub.publish(
                PlayerFailure(game_id=self.game_id, id=self.robot_id, reason=reason)
            )

    def _on_schedule(self, msg: ScheduleMsg) -> None:
        if self.controller is None:
            self.controller = Player(self.params, schedule_from_message(msg))
            self._try_act()

    def _on_light(self, msg: Light) -> None:
        self._lights[(msg.phase, msg.state)] = msg
        self._try_act()

    def _on_state(self, data: bytes) -> None:
        try:
            parsed = parse_state(data)
        except ValueError as exc:
            self.get_logger().error(f'ignoring a malformed world state: {exc}')
            return
        if self.game_id == 0:
            self.game_id = parsed.state.game_id
        if parsed.state.game_id != self.game_id:
            return  # another game on the same ROS domain
        self.in_play = not parsed.state.game_over and (
            self.robot_id in parsed.index and self.robot_id not in parsed.not_acting
        )
        self._pending = parsed
        self._try_act()

    def _try_act(self) -> None:
        parsed = self._pending
        if parsed is None:
            return
        state = parsed.state
        if state.game_over:  # heard also by a player that failed before it had a controller
            self._pending = None
            self.game_over = True
            return
        if self.failure is not None:
            self._pending = None
            return
        if self.controller is None:
            return  # the schedule has not come yet: wait for it
        own = parsed.index.get(self.robot_id)
        if own is None or self.robot_id in parsed.not_acting:
            self._pending = None
            return
        phase = self.controller.schedule.phase_at(state.time)
        light = self._lights.get((phase.k, GREEN if phase.green else RED))
        if light is None:
            return  # the doll has not announced this light yet: wait for it
        self._pending = None
        start = time.perf_counter()
        result = self.controller.act(state.time, parsed.crowd, own)
        act_time = time.perf_counter() - start
        self._cmd_pub.publish(
            COMMAND_CODEC.encode(command_fields(self.robot_id, state, light, result, act_time))
        )


def main(args=None):
    return run_node(PlayerNode, args)
