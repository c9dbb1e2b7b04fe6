"""Print the messages of a live topic the way `ros2 topic echo` does (ros2cli is not on PyPI).

    python -m rlgl_world.echo TOPIC [--once] [--count N] [--timeout S]
                              [--qos-durability transient_local|volatile] [--full-length]

The type comes from the ROS graph. The subscription QoS adapts to the publishers as
ros2 topic echo does: reliable if every publisher is reliable (else best effort),
transient_local if every publisher is (so a latched topic's stored message arrives),
else volatile. Output is block-style YAML as rosidl_runtime_py's message_to_yaml prints
it (nested fields indented, sequences as '- item'), each message followed by '---';
arrays and strings longer than 128 are truncated with '...' unless --full-length.
"""
from __future__ import annotations

import argparse
import array
import importlib
import os
import sys
import time
from collections import OrderedDict

import yaml

TRUNCATE_LENGTH = 128


class _Dumper(yaml.SafeDumper):
    """Keeps field order (as ros2 topic echo's OrderedDict representer does)."""


_Dumper.add_representer(
    OrderedDict, lambda dumper, data: dumper.represent_mapping('tag:yaml.org,2002:map', data.items()))


def to_ordereddict(msg, truncate_length: int | None = TRUNCATE_LENGTH) -> OrderedDict:
    """The message's fields in .msg order, values converted to plain YAML-able Python."""
    return OrderedDict((name, _convert(getattr(msg, name), truncate_length))
                       for name in msg.get_fields_and_field_types())


def _convert(value, truncate_length):
    import numpy

    too_long = truncate_length is not None and hasattr(value, '__len__') and len(value) > truncate_length
    if isinstance(value, bytes):
        text = ''.join(chr(c) for c in value[:truncate_length])
        return text + '...' if too_long else text
    if isinstance(value, str):
        return value[:truncate_length] + '...' if too_long else value
    if isinstance(value, (list, tuple, array.array, numpy.ndarray)):
        items = [_convert(v, truncate_length) for v in value[:truncate_length]]
        return items + ['...'] if too_long else items
    if isinstance(value, numpy.generic):
        return value.item()
    if isinstance(value, (bool, int, float)):
        return value
    return to_ordereddict(value, truncate_length)


def message_to_yaml(msg, truncate_length: int | None = TRUNCATE_LENGTH) -> str:
    """Block-style YAML of a message, as `ros2 topic echo` prints it (without the '---')."""
    return yaml.dump(to_ordereddict(msg, truncate_length), Dumper=_Dumper, allow_unicode=True,
                     width=sys.maxsize, default_flow_style=False)


def import_message_class(type_name: str):
    """'pkg/msg/Name' -> the generated class."""
    package, _, name = type_name.partition('/msg/')
    if not package or not name:
        raise RuntimeError(f'cannot echo type {type_name!r}: not of the form pkg/msg/Name')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def adapted_qos(node, topic: str, durability: str | None = None):
    """The QoS ros2 topic echo would pick for the publishers of topic now on the graph."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    publishers = node.get_publishers_info_by_topic(topic)
    all_reliable = bool(publishers) and all(
        p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    all_latched = bool(publishers) and all(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    if durability is None:
        durability = 'transient_local' if all_latched else 'volatile'
    depth = max([10] + [p.qos_profile.depth for p in publishers])
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if all_reliable or not publishers else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if durability == 'transient_local' else DurabilityPolicy.VOLATILE)


def _parse(argv):
    parser = argparse.ArgumentParser(prog='rlgl echo', description='Print the messages of a live topic as YAML.')
    parser.add_argument('topic', help="absolute topic name, e.g. '/doll/light'")
    parser.add_argument('--once', action='store_true', help='print the first message and exit')
    parser.add_argument('--count', type=int, metavar='N', help='exit after N messages')
    parser.add_argument('--timeout', type=float, default=5.0, metavar='S',
                        help='seconds to wait for the topic to appear on the graph (default 5)')
    parser.add_argument('--qos-durability', choices=['transient_local', 'volatile'],
                        help='override the durability adapted to the publishers')
    parser.add_argument('--full-length', action='store_true',
                        help=f'do not truncate arrays and strings longer than {TRUNCATE_LENGTH}')
    args = parser.parse_args(argv)
    if not args.topic.startswith('/'):
        parser.error(f'topic {args.topic!r} must be absolute (start with "/")')
    if args.count is not None and args.count < 1:
        parser.error('--count must be at least 1')
    if args.once:
        args.count = 1
    return args


def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 1 topic not found or its type unusable)."""
    args = _parse(argv)
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    context = Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node(f'_rlgl_echo_{os.getpid()}', context=context, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + args.timeout
        types = None
        while True:
            types = dict(node.get_topic_names_and_types()).get(args.topic)
            # Publishers and their QoS may show up a moment after the topic's name.
            if types and node.get_publishers_info_by_topic(args.topic):
                break
            if time.monotonic() >= deadline:
                break
            executor.spin_once(timeout_sec=0.05)
        if not types:
            print(f'rlgl echo: topic {args.topic!r} not found on the ROS graph within {args.timeout:g} s '
                  f'(ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")})', file=sys.stderr)
            return 1
        if len(types) > 1:
            print(f'rlgl echo: topic {args.topic!r} has more than one type: {", ".join(types)}', file=sys.stderr)
            return 1
        try:
            message_class = import_message_class(types[0])
        except (ImportError, AttributeError, RuntimeError) as error:
            print(f'rlgl echo: cannot import type {types[0]!r} of topic {args.topic!r}: {error}', file=sys.stderr)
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

        node.create_subscription(message_class, args.topic, on_message,
                                 adapted_qos(node, args.topic, args.qos_durability))
        while args.count is None or printed < args.count:
            executor.spin_once(timeout_sec=0.1)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except BrokenPipeError:  # e.g. piped into head
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
