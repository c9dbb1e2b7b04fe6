"""What `ros2 bag info` tells of a bag, read without rosbag2 (no rclpy, nothing built needed).

A complete bag is described by its metadata.yaml, as rosbag2 does; a bag whose recorder was
killed has none, and is described from the MCAP records that reached the disk (counted one
by one, so slower) with a note saying so. Times are the bag's timestamps: for an rlgl game,
simulation time from 0, not dates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import parse_qos

from rlgl_world.offline.bag_types import iter_raw_messages, recorded_topics


class NotABag(Exception):
    """The path is not a readable bag; the message names it."""


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type_name: str
    count: int
    serialization_format: str
    qos: str  # 'reliable, transient_local, keep_last 1' ('' if none recorded)


@dataclass(frozen=True)
class BagInfo:
    path: Path
    files: list[str]
    size: int  # bytes
    storage_id: str
    ros_distro: str
    start: int  # ns
    duration: int  # ns
    messages: int
    topics: list[TopicInfo] = field(default_factory=list)
    complete: bool = True  # False: no metadata.yaml (recorder killed)


def _qos_text(q: Qos) -> str:
    return f'{q.reliability.name}, {q.durability.name}, {q.history.name} {q.depth}'.lower()


def bag_info(bag: Path | str) -> BagInfo:
    """NotABag naming the path for anything that is not a readable bag directory or .mcap."""
    path = Path(bag)
    if not path.exists():
        raise NotABag(f'{path}: no such file or directory')
    directory = path if path.is_dir() else path.parent
    metadata = directory / 'metadata.yaml'
    try:
        if metadata.is_file():
            return _from_metadata(directory, metadata)
        if path.is_dir() and not any(path.glob('*.mcap')):
            raise NotABag(f'{path}: not a bag (no metadata.yaml, no .mcap file)')
        return _from_records(path)
    except NotABag:
        raise
    except Exception as exc:  # YAML, MCAP or key errors: a damaged or foreign file
        raise NotABag(f'{path}: cannot read it as a bag ({type(exc).__name__}: {exc})') from None


def _from_metadata(directory: Path, metadata: Path) -> BagInfo:
    info = yaml.safe_load(metadata.read_text())['rosbag2_bagfile_information']
    topics = []
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        # a list of names (version 9) or one YAML string of rmw enum numbers (before 9)
        profiles = parse_qos(meta.get('offered_qos_profiles') or [])
        topics.append(
            TopicInfo(
                meta['name'],
                meta['type'],
                int(entry['message_count']),
                meta.get('serialization_format', 'cdr'),
                _qos_text(profiles[0]) if profiles else '',
            )
        )
    files = list(info['relative_file_paths'])
    return BagInfo(
        directory,
        files,
        sum((directory / f).stat().st_size for f in files if (directory / f).exists()),
        info['storage_identifier'],
        info.get('ros_distro') or 'unknown',
        int(info['starting_time']['nanoseconds_since_epoch']),
        int(info['duration']['nanoseconds']),
        int(info['message_count']),
        topics,
    )


def _from_records(path: Path) -> BagInfo:
    recorded = recorded_topics(path)
    counts = dict.fromkeys(recorded, 0)
    first = last = None
    for raw in iter_raw_messages(path):
        counts[raw.topic] = counts.get(raw.topic, 0) + 1
        first = raw.timestamp if first is None else min(first, raw.timestamp)
        last = raw.timestamp if last is None else max(last, raw.timestamp)
    topics = []
    for name, (type_name, profiles) in recorded.items():
        topics.append(
            TopicInfo(
                name,
                type_name,
                counts[name],
                'cdr',
                _qos_text(profiles[0]) if profiles else '',
            )
        )
    files = [path] if path.is_file() else sorted(path.glob('*.mcap'))
    return BagInfo(
        path,
        [f.name for f in files],
        sum(f.stat().st_size for f in files),
        'mcap',
        'unknown',
        first or 0,
        (last - first) if first is not None else 0,
        sum(counts.values()),
        topics,
        complete=False,
    )


def _size(size: int) -> str:
    """As rosbag2 prints it: B, KiB, MiB, ... with one decimal above bytes."""
    value, units = float(size), ['B', 'KiB', 'MiB', 'GiB', 'TiB']
    unit = 0
    while value >= 1024 and unit < len(units) - 1:
        value /= 1024
        unit += 1
    return f'{value:.0f} {units[unit]}' if unit == 0 else f'{value:.1f} {units[unit]}'


def _seconds(ns: int) -> str:
    return f'{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}'


def format_bag_info(info: BagInfo) -> str:
    """The layout of `ros2 bag info` (fields padded to 19 columns), plus each topic's QoS."""
    pad = ' ' * 19
    lines = [
        f'Files:             {info.files[0] if info.files else ""}',
        *(pad + f for f in info.files[1:]),
        f'Bag size:          {_size(info.size)}',
        f'Storage id:        {info.storage_id}',
        f'ROS Distro:        {info.ros_distro}',
        f'Duration:          {_seconds(info.duration)}s',
        f"Start:             {_seconds(info.start)}s (the bag's clock: simulation time)",
        f'End:               {_seconds(info.start + info.duration)}s',
        f'Messages:          {info.messages}',
    ]
    for i, t in enumerate(info.topics):
        lines.append(
            ('Topic information: ' if i == 0 else pad)
            + f'Topic: {t.name} | Type: {t.type_name} | Count: {t.count} | '
            f'Serialization Format: {t.serialization_format}'
            + (f' | QoS: {t.qos}' if t.qos else '')
        )
    if not info.topics:
        lines.append('Topic information: ')
    if not info.complete:
        lines.append(
            'Note:              no metadata.yaml (the recorder was killed): counted from the '
            'records that reached the disk'
        )
    return '\n'.join(lines)
