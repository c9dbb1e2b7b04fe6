"""./rlgl topic list|echo|hz: the `ros2 topic` verbs a game needs, for an install without
ros2cli (ros2cli is not on PyPI). `./rlgl echo` is `./rlgl topic echo`.

    ./rlgl topic list [-t] [-c] [--include-hidden-topics] [--spin-time S]
    ./rlgl topic echo TOPIC [--once] [--count N] [--timeout S] [--qos-durability D] [--full-length]
    ./rlgl topic hz TOPIC [--window N] [--count N] [--timeout S]

Exit codes: 0 done (Ctrl-C included), 1 the topic is not on the graph or its type is unusable,
2 bad arguments.
"""

from __future__ import annotations

import argparse
import sys
import time

from rlgl_world.cli.options import MAX_WAIT_S, number
from rlgl_world.ros.echo import TRUNCATE_LENGTH

VERBS = ('list', 'echo', 'hz')


def _ros_free_argv(argv):
    """The command line without ROS arguments (`ros2 run rlgl_world topic ... --ros-args ...`)."""
    if argv is not None:
        return argv
    from rclpy.utilities import remove_ros_args

    return remove_ros_args(sys.argv)[1:]


def _topic_argument(parser) -> None:
    parser.add_argument('topic', help="absolute topic name, e.g. '/doll/light'")
    parser.add_argument(
        '--timeout',
        type=number(hi=MAX_WAIT_S),
        default=5.0,
        metavar='S',
        help='seconds to wait for the topic to appear on the graph (default 5)',
    )


def _check_topic(parser, args) -> None:
    if not args.topic.startswith('/'):
        parser.error(f'topic {args.topic!r} must be absolute (start with "/")')


def _find_type(probe, prog: str, topic: str, timeout: float):
    """The message class of topic on the graph, or None (the reason printed)."""
    from rlgl_world.ros.graph import domain
    from rlgl_world.ros.recorder import message_class

    types = probe.wait_for_publishers(topic, timeout)
    if not types:
        print(
            f'{prog}: topic {topic!r} not found on the ROS graph within {timeout:g} s '
            f'(ROS_DOMAIN_ID={domain()})',
            file=sys.stderr,
        )
        return None
    if len(types) > 1:
        print(
            f'{prog}: topic {topic!r} has more than one type: {", ".join(types)}', file=sys.stderr
        )
        return None
    try:
        return message_class(types[0])
    except ValueError as error:
        print(f'{prog}: cannot use topic {topic!r}: {error}', file=sys.stderr)
        return None


# ------------------------------------------------------------------------ list
def list_main(argv=None, prog: str = 'rlgl topic list') -> int:
    parser = argparse.ArgumentParser(prog=prog, description='List the topics on the ROS graph.')
    parser.add_argument('-t', '--show-types', action='store_true', help='show each type too')
    parser.add_argument('-c', '--count-topics', action='store_true', help='print the count only')
    parser.add_argument(
        '--include-hidden-topics', action='store_true', help='also topics starting with _'
    )
    parser.add_argument(
        '--spin-time',
        type=number(hi=MAX_WAIT_S),
        default=3.0,
        metavar='S',
        help='longest wait for discovery to settle, in seconds (default 3)',
    )
    args = parser.parse_args(argv)
    from rlgl_world.ros.graph import GraphProbe

    with GraphProbe('topic_list') as probe:
        found = probe.topics(args.spin_time)
    if not args.include_hidden_topics:
        found = [(n, t) for n, t in found if not any(p.startswith('_') for p in n.split('/'))]
    if args.count_topics:
        print(len(found))
    for name, types in [] if args.count_topics else found:
        print(f'{name} [{", ".join(types)}]' if args.show_types else name)
    return 0


# ------------------------------------------------------------------------ echo
def echo_main(argv=None, prog: str = 'rlgl topic echo') -> int:
    """Print a live topic as YAML, the way `ros2 topic echo` does (see rlgl_world.ros.echo)."""
    parser = argparse.ArgumentParser(prog=prog, description='Print the messages of a live topic.')
    _topic_argument(parser)
    parser.add_argument('--once', action='store_true', help='print the first message and exit')
    parser.add_argument('--count', type=int, metavar='N', help='exit after N messages')
    parser.add_argument(
        '--qos-durability',
        choices=['transient_local', 'volatile'],
        help='override the durability adapted to the publishers',
    )
    parser.add_argument(
        '--full-length',
        action='store_true',
        help=f'do not truncate arrays and strings longer than {TRUNCATE_LENGTH}',
    )
    args = parser.parse_args(_ros_free_argv(argv))
    _check_topic(parser, args)
    if args.count is not None and args.count < 1:
        parser.error(f'--count {args.count}: must be at least 1')
    if args.once:
        args.count = 1

    from rclpy.executors import ExternalShutdownException

    from rlgl_world.ros.echo import adapted_qos, message_to_yaml
    from rlgl_world.ros.graph import GraphProbe

    with GraphProbe('topic_echo') as probe:
        message_class = _find_type(probe, prog, args.topic, args.timeout)
        if message_class is None:
            return 1
        truncate = None if args.full_length else TRUNCATE_LENGTH
        printed = 0

        def on_message(msg):
            nonlocal printed
            if args.count is not None and printed >= args.count:
                return
            sys.stdout.write(message_to_yaml(msg, truncate) + '---\n')
            sys.stdout.flush()
            printed += 1

        probe.node.create_subscription(
            message_class,
            args.topic,
            on_message,
            adapted_qos(probe.node, args.topic, args.qos_durability),
        )
        try:
            while args.count is None or printed < args.count:
                probe.executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException, BrokenPipeError):
            pass  # Ctrl-C, or piped into head
    return 0


# -------------------------------------------------------------------------- hz
def hz_main(argv=None, prog: str = 'rlgl topic hz') -> int:
    parser = argparse.ArgumentParser(
        prog=prog,
        description='Print the rate of a live topic once a second (wall-clock arrival times).',
    )
    _topic_argument(parser)
    parser.add_argument(
        '-w',
        '--window',
        type=int,
        default=10000,
        metavar='N',
        help='intervals the statistics are over (default 10000)',
    )
    parser.add_argument('--count', type=int, metavar='N', help='exit after N reports')
    args = parser.parse_args(_ros_free_argv(argv))
    _check_topic(parser, args)
    if args.count is not None and args.count < 1:
        parser.error(f'--count {args.count}: must be at least 1')
    from rlgl_world.ros.hz import RateMeter, format_rate

    try:
        meter = RateMeter(args.window)
    except ValueError as exc:
        parser.error(str(exc))

    from rclpy.executors import ExternalShutdownException

    from rlgl_world.ros.echo import adapted_qos
    from rlgl_world.ros.graph import GraphProbe

    with GraphProbe('topic_hz') as probe:
        message_class = _find_type(probe, prog, args.topic, args.timeout)
        if message_class is None:
            return 1
        # Raw: the rate needs arrival times only, not the messages decoded.
        arrived = 0

        def on_message(_data):
            nonlocal arrived
            meter.add(time.monotonic())
            arrived += 1

        probe.node.create_subscription(
            message_class, args.topic, on_message, adapted_qos(probe.node, args.topic), raw=True
        )
        reports, reported, next_report = 0, 0, time.monotonic() + 1.0
        try:
            while args.count is None or reports < args.count:
                probe.executor.spin_once(timeout_sec=0.05)
                if time.monotonic() < next_report:
                    continue
                next_report += 1.0
                rate = meter.rate()
                if rate is None:
                    continue  # as ros2 topic hz: nothing until two messages came
                print(format_rate(rate) if arrived > reported else 'no new messages', flush=True)
                reports, reported = reports + 1, arrived
        except (KeyboardInterrupt, ExternalShutdownException, BrokenPipeError):
            pass
    return 0


def main(argv=None) -> int:
    argv = _ros_free_argv(argv)
    if not argv or argv[0] not in VERBS:
        given = repr(argv[0]) if argv else 'none'
        print(
            f'usage: rlgl topic {{{",".join(VERBS)}}} ...\nrlgl topic: no such verb {given} '
            f'(verbs: {", ".join(VERBS)})',
            file=sys.stderr,
        )
        return 2
    verb = {'list': list_main, 'echo': echo_main, 'hz': hz_main}[argv[0]]
    return verb(argv[1:])


if __name__ == '__main__':
    sys.exit(main())
