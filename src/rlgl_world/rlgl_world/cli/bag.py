"""./rlgl bag info|play BAG: the `ros2 bag` verbs a game needs, for an install without ros2cli
(rosbag2 is not on PyPI). `./rlgl replay BAG` is `./rlgl bag play BAG`.

    ./rlgl bag info BAG
    ./rlgl bag play BAG [--rate R] [--delay S] [--foxglove [HOST:PORT]]

Exit codes: 0 done, 1 a game or another bag play is on the ROS domain, 2 bad arguments or not
a readable bag, 130 play ended by Ctrl-C.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from rlgl_world.cli.options import MAX_WAIT_S, add_foxglove_argument, number

VERBS = ('info', 'play')


def info_main(argv=None, prog: str = 'rlgl bag info') -> int:
    parser = argparse.ArgumentParser(
        prog=prog,
        description='Duration, start and end, and per topic the type, count and QoS of a bag.',
    )
    parser.add_argument('bag', help='bag directory (or its .mcap file)')
    args = parser.parse_args(argv)
    from rlgl_world.offline.bag_info import NotABag, bag_info, format_bag_info

    try:
        info = bag_info(args.bag)
    except NotABag as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    print(format_bag_info(info))
    return 0


def play_main(argv=None, prog: str = 'rlgl bag play') -> int:
    parser = argparse.ArgumentParser(
        prog=prog,
        description='Republish a recorded game, its /clock included, like ros2 bag play.',
    )
    parser.add_argument('bag', help='bag directory (or its .mcap file)')
    parser.add_argument(
        '--rate',
        type=number(),
        default=1.0,
        help='times simulation time (default 1; 0: as fast as possible)',
    )
    parser.add_argument(
        '--delay',
        type=number(hi=MAX_WAIT_S),
        default=1.0,
        help='wall seconds to wait for subscribers first (default 1)',
    )
    add_foxglove_argument(parser, 'serve what is replayed to Foxglove too')
    args = parser.parse_args(argv)

    from rlgl_world.offline.bag_types import (
        BadBag,
        changed_definitions,
        iter_raw_messages,
        recorded_topics,
    )
    from rlgl_world.ros.foxglove_bridge import FoxgloveBridge, bag_channels, parse_address
    from rlgl_world.ros.launcher import StopRequested, StopSignals, domain_lock
    from rlgl_world.ros.recorder import message_class
    from rlgl_world.ros.replay import GameOnDomain, replay

    StopSignals.install()
    bag = Path(args.bag)
    try:
        foxglove = parse_address(args.foxglove) if args.foxglove is not None else None
    except ValueError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    ends = []
    try:
        topics = recorded_topics(bag)
        messages = sorted(iter_raw_messages(bag, ends), key=lambda m: m.timestamp)
        for topic, (msgtype, _) in topics.items():
            try:
                message_class(msgtype)
            except ValueError as exc:
                raise BadBag(f'{bag}: topic {topic}: {exc}') from None
        changed = changed_definitions(bag, [msgtype for msgtype, _ in topics.values()])
        if changed:
            raise BadBag(
                f'{bag}: recorded with other definitions of {", ".join(changed)} than the '
                f'installed ones: their bytes would be read as other fields (./rlgl analyze '
                f'reads the bag with its own definitions)'
            )
    except BadBag as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    problems = [f'{end.path.name} {end.problem}' for end in ends if end.problem]
    if not messages:
        print(
            f'{prog}: {bag}: no messages' + (f' ({"; ".join(problems)})' if problems else ''),
            file=sys.stderr,
        )
        return 2
    if problems:
        print(
            f'warning: {bag}: {"; ".join(problems)}; replaying the {len(messages)} messages '
            f'read before',
            file=sys.stderr,
        )

    with contextlib.ExitStack() as stack:
        try:  # the recorded /clock and light would drive a game's doll and players
            stack.enter_context(domain_lock('a bag play'))
        except (RuntimeError, OSError) as exc:  # OSError: its lock file cannot be opened
            print(f'{prog}: {exc}', file=sys.stderr)
            return 1
        on_publish = None
        if foxglove is not None:
            try:
                bridge = stack.enter_context(
                    FoxgloveBridge(bag_channels(bag), foxglove, name=f'rlgl bag play {bag.name}')
                )
            except OSError as exc:
                print(f'{prog}: {exc}', file=sys.stderr)
                return 2
            print(
                f'{prog}: Foxglove WebSocket server on {bridge.url}', file=sys.stderr, flush=True
            )
            on_publish = bridge.log
        try:
            sim_seconds = replay(topics, messages, args.rate, args.delay, on_publish)
        except StopRequested:
            return 130
        except GameOnDomain as exc:
            print(f'{prog}: {exc}', file=sys.stderr)
            return 1
    print(
        f'replayed {len(messages)} messages on {len(topics)} topics, {sim_seconds:.2f} s of '
        f'simulation time'
    )
    return 0


def main(argv=None) -> int:
    if argv is None:
        from rclpy.utilities import remove_ros_args

        argv = remove_ros_args(sys.argv)[1:]
    if not argv or argv[0] not in VERBS:
        given = repr(argv[0]) if argv else 'none'
        print(
            f'usage: rlgl bag {{{",".join(VERBS)}}} BAG ...\nrlgl bag: no such verb {given} '
            f'(verbs: {", ".join(VERBS)})',
            file=sys.stderr,
        )
        return 2
    return {'info': info_main, 'play': play_main}[argv[0]](argv[1:])


if __name__ == '__main__':
    sys.exit(main())
