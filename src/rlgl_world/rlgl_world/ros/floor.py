"""The floor of the node graph's speed: the lock-step of a game with no computation.

A world node publishes /clock and a WorldState of N robots each step; N player nodes each
answer it with a Command (no QP); the world steps on when every answer is in. Same topics,
message types, QoS, executor, process and CDR codec as a game, no doll, no recorder, no
computation: what the graph itself costs, measured beside a real game in ./rlgl bench.
"""

from __future__ import annotations

import time

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from rlgl_doll import topics
from rlgl_doll.cdr import Codec
from rlgl_doll.qos import qos
from rlgl_msgs.msg import Command, WorldState
from rlgl_world.ros.spinner import Spinner


class _World(Node):
    def __init__(self, n: int, context):
        super().__init__('floor_world', context=context)
        self.n, self.step, self.answers = n, 0, 0
        self._clock = self.create_publisher(Clock, topics.CLOCK.name, qos(topics.CLOCK))
        self._state = self.create_publisher(WorldState, topics.STATE.name, qos(topics.STATE))
        self.codec = Codec(WorldState)
        zeros = np.zeros(n)
        self.msg = {
            'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': ''},
            'game_id': 1,
            'step': 0,
            'time': 0.0,
            'game_over': False,
            'id': np.arange(1, n + 1, dtype=np.uint16),
            'x': zeros,
            'y': zeros,
            'vx': zeros,
            'vy': zeros,
            'status': np.zeros(n, np.uint8),
            'accel_limit': zeros,
            'speed_limit': zeros,
            'radius': zeros,
        }
        self._command = Codec(Command)
        self._subs = [
            self.create_subscription(
                Command,
                topics.command_topic(rid).name,
                self._on_command,
                qos(topics.command_topic(rid)),
                raw=True,
            )
            for rid in range(1, n + 1)
        ]

    def publish_step(self) -> None:
        self.answers = 0
        self.msg['step'] = self.step
        self._clock.publish(Clock())
        self._state.publish(self.codec.encode(self.msg))

    def _on_command(self, data: bytes) -> None:
        if self._command.decode(data).step == self.step:
            self.answers += 1
            if self.answers == self.n:
                self.step += 1
                self.publish_step()


class _Player(Node):
    # The game's players share one parse of each state per process (player_node.parse_state);
    # so do these, or the floor would pay for N decodes a step that a game does not make.
    _last_state = (None, None)  # (bytes, their step)

    def __init__(self, robot_id: int, context):
        super().__init__('player', namespace=topics.namespace_of(robot_id), context=context)
        self.cmd = {name: 0 for name in Command.get_fields_and_field_types()}
        self.cmd.update(id=robot_id, pair_ids=(), pair_h=(), pair_is_obstacle=())
        self._state, self._command = Codec(WorldState), Codec(Command)
        self._pub = self.create_publisher(
            Command, topics.COMMAND_NAME, qos(topics.command_topic(robot_id))
        )
        self.create_subscription(
            WorldState, topics.STATE.name, self._on_state, qos(topics.STATE), raw=True
        )

    def _on_state(self, data: bytes) -> None:
        last_data, step = _Player._last_state
        if data != last_data:
            step = self._state.decode(data).step
            _Player._last_state = (data, step)
        self.cmd['step'] = step
        self._pub.publish(self._command.encode(self.cmd))


def floor_steps_per_second(n: int, seconds: float = 5.0, connect_timeout: float = 30.0) -> float:
    """Lock-step rounds per second of the bare graph of n players, in this process."""
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = EventsExecutor(context=context)
    world = _World(n, context)
    players = [_Player(rid, context) for rid in range(1, n + 1)]
    nodes = [world, *players]
    for node in nodes:
        executor.add_node(node)
    try:
        deadline = time.monotonic() + connect_timeout
        while not (
            all(s.get_publisher_count() > 0 for s in world._subs)
            and world._state.get_subscription_count() >= n
        ):
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f'the floor graph of {n} players did not connect in {connect_timeout:g} s'
                )
            executor.spin_once(timeout_sec=0.05)
        spinner = Spinner(executor, world)  # as the game's processes spin
        world.publish_step()
        start_step, t0 = world.step, time.monotonic()
        while time.monotonic() - t0 < seconds:
            spinner.spin()
        return (world.step - start_step) / (time.monotonic() - t0)
    finally:
        for node in nodes:
            node.destroy_node()
        executor.shutdown()
        context.try_shutdown()
