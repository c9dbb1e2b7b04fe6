"""Replays a recorded game onto its topics, like `ros2 bag play --clock`.

Every recorded message is republished as the raw bytes recorded, in timestamp order,
paced at `--rate` times simulation time; /clock was recorded at every step, so nodes
with use_sim_time follow the replayed game. Each topic is offered with the QoS recorded
for it, so latched topics (light, schedule, verdicts, scenario) stay latched. Works on a
bag whose recorder was killed, up to its last message on disk.
"""
import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rlgl_world.bag_types import iter_raw_messages, recorded_topics
from rlgl_world.launcher import handle_stop_signals
from rlgl_world.recorder import message_class


def qos_from_recorded(profiles) -> QoSProfile:
    """The rclpy QoS to offer a topic with, from the profile(s) its publishers offered when recorded."""
    if not profiles:
        return QoSProfile(depth=10)
    q = profiles[0]
    return QoSProfile(history=HistoryPolicy[q.history.name], depth=max(q.depth, 1),
                      reliability=ReliabilityPolicy[q.reliability.name],
                      durability=DurabilityPolicy[q.durability.name])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='rlgl replay', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', help='bag directory (or its .mcap file)')
    parser.add_argument('--rate', type=float, default=1.0, help='times simulation time (default 1; 0: as fast as possible)')
    parser.add_argument('--delay', type=float, default=1.0, help='wall seconds to wait for subscribers first (default 1)')
    args = parser.parse_args(argv)
    handle_stop_signals()
    bag = Path(args.bag)
    for name in ('rate', 'delay'):
        if getattr(args, name) < 0:
            print(f'rlgl replay: --{name} {getattr(args, name)}: must be >= 0', file=sys.stderr)
            return 2
    try:
        topics = recorded_topics(bag)
        messages = sorted(iter_raw_messages(bag), key=lambda m: m.timestamp)
    except (FileNotFoundError, NotADirectoryError) as exc:
        print(f'rlgl replay: {exc}', file=sys.stderr)
        return 2
    if not messages:
        print(f'rlgl replay: {bag}: no messages', file=sys.stderr)
        return 2

    rclpy.init()
    node = rclpy.create_node('replay')
    try:
        publishers = {topic: node.create_publisher(message_class(msgtype), topic, qos_from_recorded(profiles))
                      for topic, (msgtype, profiles) in topics.items()}
        time.sleep(args.delay)
        wall0, stamp0 = time.monotonic(), messages[0].timestamp
        for message in messages:
            if args.rate > 0:
                wait = wall0 + (message.timestamp - stamp0) * 1e-9 / args.rate - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            publishers[message.topic].publish(message.data)
        print(f'replayed {len(messages)} messages on {len(publishers)} topics, '
              f'{(messages[-1].timestamp - stamp0) * 1e-9:.2f} s of simulation time')
        # Give subscribers time to take the last messages before the publishers go away.
        time.sleep(args.delay)
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
