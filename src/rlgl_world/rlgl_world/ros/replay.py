"""Replays a recorded game onto its topics, like `ros2 bag play` (the recorded /clock included).

Every recorded message is republished as the raw bytes recorded, in timestamp order,
paced at `rate` times simulation time; /clock was recorded at every step, so nodes
with use_sim_time follow the replayed game. Each topic is offered with the QoS recorded
for it, so latched topics (light, schedule, verdicts, scenario) stay latched. Works on a
bag whose recorder was killed, up to its last message on disk.
"""

import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from rlgl_doll import topics as game_topics
from rlgl_world.ros.graph import domain
from rlgl_world.ros.launcher import StopSignals
from rlgl_world.ros.recorder import message_class


def qos_from_recorded(profiles) -> QoSProfile:
    """The rclpy QoS to offer a topic with, from the profile(s) its publishers offered when
    recorded."""
    if not profiles:
        return QoSProfile(depth=10)
    q = profiles[0]
    return QoSProfile(
        history=HistoryPolicy[q.history.name],
        depth=max(q.depth, 1),
        reliability=ReliabilityPolicy[q.reliability.name],
        durability=DurabilityPolicy[q.durability.name],
    )


WORLD_CHECK_PERIOD = 1.0  # wall seconds between two looks for a world on the domain


class GameOnDomain(RuntimeError):
    """A game's world is on the ROS domain (another host's, or one run alone): replaying there
    would drive its doll and players with the recorded /clock and light."""


def _refuse_a_world(node, own_state: bool) -> None:
    others = node.count_publishers(game_topics.STATE.name) - own_state
    if others > 0:
        raise GameOnDomain(
            f'a world is on ROS_DOMAIN_ID={domain()} ({others} other publisher(s) of '
            f"{game_topics.STATE.name}: a game's or another bag play's): play the bag on "
            f'another ROS_DOMAIN_ID'
        )


def replay(topics: dict, messages: list, rate: float, delay: float, on_publish=None) -> float:
    """Publish messages (RawMessage, in timestamp order) on topics ({name: (type, recorded QoS)}).

    rate: times simulation time (0: as fast as possible); delay: wall seconds given to
    subscribers before the first and after the last message; on_publish(topic, data,
    timestamp_ns): called with each message once published (the Foxglove view). Returns the
    simulation seconds replayed. GameOnDomain if discovery finds another publisher of the
    world's state: after the delay, before anything is published, and every
    WORLD_CHECK_PERIOD while playing (discovery can take seconds; the host's domain lock is
    what refuses a game on this host for sure).
    """
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('replay')
    try:
        publishers = {
            topic: node.create_publisher(
                message_class(msgtype), topic, qos_from_recorded(profiles)
            )
            for topic, (msgtype, profiles) in topics.items()
        }
        _wait_until(time.monotonic() + delay)
        own_state = game_topics.STATE.name in publishers
        _refuse_a_world(node, own_state)
        wall0, stamp0 = time.monotonic(), messages[0].timestamp
        checked = wall0
        for message in messages:
            if rate > 0:
                _wait_until(wall0 + (message.timestamp - stamp0) * 1e-9 / rate)
            if time.monotonic() - checked >= WORLD_CHECK_PERIOD:
                _refuse_a_world(node, own_state)
                checked = time.monotonic()
            publishers[message.topic].publish(message.data)
            if on_publish is not None:
                on_publish(message.topic, message.data, message.timestamp)
            StopSignals.check()
        # Give subscribers time to take the last messages before the publishers go away.
        _wait_until(time.monotonic() + delay)
        return (messages[-1].timestamp - stamp0) * 1e-9
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _wait_until(due: float) -> None:
    """Sleep until time.monotonic() reaches due (inf: until stopped), hearing a stop request
    (StopSignals) within 0.1 s: a slow rate's gap between two messages can be hours."""
    while (left := due - time.monotonic()) > 0:
        time.sleep(min(left, 0.1))
        StopSignals.check()
