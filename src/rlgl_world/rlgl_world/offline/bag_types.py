"""Message types for reading and writing rlgl bags with rosbags (no rclpy needed).

Two ways to get a typestore that knows the rlgl_msgs types:

- `jazzy_typestore()`: the ROS 2 Jazzy types that ship with rosbags plus the rlgl_msgs
  types parsed from the installed .msg files (found through the ament index, or from an
  explicit directory). This is what the recorder writes with.
- `typestore_from_bag(path)`: only the message definitions the bag itself recorded (the
  MCAP schema records), so a bag can be analysed on a machine where nothing was built.
  It works for bags whose writer was killed too (no metadata.yaml, no MCAP footer).

`iter_raw_messages(path)` reads the messages of a complete bag or of a killed one (up to
the last complete chunk that reached the disk); `recover_bag(killed, out_dir)` rewrites a
killed one as a complete bag that every reader opens.

Reading never trusts the file: a cut off or damaged file is read up to its first unreadable
record, and how each file ended (`FileEnd`) says what was wrong; a file that is no MCAP file
at all, or no file, is a `BadBag` naming the path.
"""

from __future__ import annotations

import functools
import json
import os
import struct
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import NamedTuple

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

RLGL_PACKAGE = 'rlgl_msgs'
MCAP_MAGIC = b'\x89MCAP0\r\n'


class BadBag(Exception):
    """The input is not a readable rlgl bag or game recording (the message names the path)."""


class FileEnd(NamedTuple):
    """How the sequential reading of one .mcap file ended."""

    path: Path
    size: int  # bytes in the file
    read: int  # bytes read as whole records
    problem: str  # '' if the file ended with its footer and nothing after it


def find_msg_dir(package: str = RLGL_PACKAGE, prefix_path: str | None = None) -> Path:
    """The share/<package>/msg directory of the first AMENT_PREFIX_PATH entry that has one."""
    prefixes = os.environ.get('AMENT_PREFIX_PATH', '') if prefix_path is None else prefix_path
    for prefix in filter(None, prefixes.split(os.pathsep)):
        candidate = Path(prefix) / 'share' / package / 'msg'
        if candidate.is_dir() and any(candidate.glob('*.msg')):
            return candidate
    raise FileNotFoundError(
        f'no share/{package}/msg/*.msg under any AMENT_PREFIX_PATH entry '
        f'({prefixes or "AMENT_PREFIX_PATH is empty"}); build and source the workspace, '
        f'or pass the msg directory explicitly'
    )


def types_from_msg_dir(msg_dir: Path | str, package: str | None = None) -> dict:
    """Parse every <msg_dir>/*.msg into rosbags type definitions named <package>/msg/<Name>.

    package defaults to the name of msg_dir's parent (share/<package>/msg, src/<package>/msg).
    """
    msg_dir = Path(msg_dir)
    package = package or msg_dir.parent.name
    files = sorted(msg_dir.glob('*.msg'))
    if not files:
        raise FileNotFoundError(f'no .msg files in {msg_dir}')
    types: dict = {}
    for path in files:
        types.update(
            get_types_from_msg(path.read_text(encoding='utf-8'), f'{package}/msg/{path.stem}')
        )
    return types


def jazzy_typestore(msg_dir: Path | str | None = None, package: str = RLGL_PACKAGE) -> Typestore:
    """rosbags' ROS 2 Jazzy typestore with the rlgl_msgs types registered.

    msg_dir: the directory of the package's .msg files; by default found through the ament
    index (share/rlgl_msgs/msg under an AMENT_PREFIX_PATH entry).
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(
        types_from_msg_dir(msg_dir if msg_dir is not None else find_msg_dir(package), package)
    )
    return store


def rosidl_type_hashes(
    msg_dir: Path | str | None = None, package: str = RLGL_PACKAGE
) -> dict[str, str]:
    """The RIHS01 hash rosidl generated for each type, read from the installed <Name>.json "
    "files."""
    msg_dir = Path(msg_dir) if msg_dir is not None else find_msg_dir(package)
    hashes = {}
    for path in sorted(msg_dir.glob('*.json')):
        entry = json.loads(path.read_text(encoding='utf-8'))['type_hashes'][0]
        hashes[entry['type_name']] = entry['hash_string']
    return hashes


def typestore_from_definitions(
    definitions: Mapping[str, str], base: Stores = Stores.EMPTY
) -> Typestore:
    """A typestore from recorded message definitions {msgtype: ros2msg text with its dependencies}.

    The text is what rosbag2 and rosbags store per topic: the type's .msg followed by each
    dependency after a '====...\\nMSG: pkg/Name' separator. The same definitions give the same
    typestore, made once (typestore_from_bag parses a bag's 9 types 10 times, about 0.1 s, and
    the bags of a game all hold the same ones): read from it, register nothing more into it.
    """
    return _typestore(tuple(definitions.items()), base)


@functools.lru_cache(maxsize=16)
def _typestore(definitions: tuple[tuple[str, str], ...], base: Stores) -> Typestore:
    store = get_typestore(base)
    types: dict = {}
    for msgtype, text in definitions:
        if text.startswith('=' * 80 + '\nIDL: '):
            raise ValueError(f'{msgtype}: IDL message definitions are not supported here')
        types.update(get_types_from_msg(text, msgtype))
    store.register(types)
    return store


def _mcap_files(bag: Path) -> list[Path]:
    if bag.is_file():
        return [bag]
    if not bag.exists():
        raise BadBag(f'{bag}: no such file or directory')
    if not bag.is_dir():
        raise BadBag(f'{bag}: not a bag (neither a directory nor a regular file)')
    files = sorted(p for p in bag.glob('*.mcap') if p.is_file())
    if not files:
        raise BadBag(f'{bag}: not a bag (no .mcap file in the directory)')
    return files


def _mcap_records(path: Path, ends: list | None = None) -> Iterator[object]:
    """The records of an MCAP file in order, up to the first one that cannot be read: where a
    killed writer's file ends, or where it is damaged. If ends is a list, a FileEnd is appended
    to it once the file has been read to its end. BadBag if it is no MCAP file at all."""
    from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
    from mcap.stream_reader import StreamReader

    try:
        stream = path.open('rb')
    except OSError as exc:
        raise BadBag(f'{path}: {exc.strerror or exc}') from None
    with stream:
        size = os.fstat(stream.fileno()).st_size
        head = stream.read(len(MCAP_MAGIC))
        if not head:  # a recorder killed before its first flush
            if ends is not None:
                ends.append(FileEnd(path, 0, 0, 'is empty: nothing of the recording reached disk'))
            return
        if head != MCAP_MAGIC[: len(head)]:
            raise BadBag(f'{path}: not an MCAP file (it does not start with the MCAP magic)')
        stream.seek(0)
        read, problem = 0, ''
        try:
            # No record is longer than the file: a damaged length must not allocate gigabytes.
            for record in StreamReader(stream, record_size_limit=size).records:
                read = stream.tell()
                yield record
            read = stream.tell()
            if read < size:
                problem = f'{size - read} bytes after the end of its MCAP data, ignored'
        except Exception as exc:  # whatever a damaged record makes the reader raise
            if read == size:
                problem = f'ends after byte {size} without the MCAP footer: cut off'
            elif isinstance(exc, (EndOfFile, struct.error)) and stream.tell() >= size:
                problem = f'ends mid-record after byte {read} of {size}: cut off'
            elif isinstance(exc, RecordLengthLimitExceeded):
                # a record longer than the whole file: its writer was killed inside it
                problem = (
                    f'ends mid-record after byte {read} of {size} (the record there runs past '
                    f'the end of the file): cut off'
                )
            else:
                problem = (
                    f'unreadable after byte {read} of {size} ({type(exc).__name__}: '
                    f'{str(exc)[:80]}): damaged'
                )
        if ends is not None:
            ends.append(FileEnd(path, size, read, problem))


def recorded_definitions(bag: Path | str) -> dict[str, str]:
    """{msgtype: message definition} from the schema records of a bag (directory or .mcap file).

    Reads the file sequentially, so a bag whose writer was killed works too.
    """
    from mcap.records import Schema

    definitions = {}
    for path in _mcap_files(Path(bag)):
        for record in _mcap_records(path):
            if isinstance(record, Schema) and record.encoding == 'ros2msg':
                try:
                    definitions[record.name] = record.data.decode('utf-8')
                except UnicodeDecodeError:  # damaged: its messages cannot be decoded
                    continue
    return definitions


def typestore_from_bag(bag: Path | str, base: Stores = Stores.EMPTY) -> Typestore:
    """A typestore built only from the message definitions the bag recorded. A definition that
    does not parse (a damaged file) is left out: its messages then fail to decode."""
    definitions = recorded_definitions(bag)
    for msgtype, text in list(definitions.items()):
        try:
            typestore_from_definitions({msgtype: text})
        except Exception:
            del definitions[msgtype]
    return typestore_from_definitions(definitions, base)


def changed_definitions(bag: Path | str, msgtypes) -> list[str]:
    """The types of msgtypes whose definition recorded in the bag is not the installed one (by
    their RIHS01 hashes): a bag of an older Command (before act_time) has other bytes for it."""
    recorded, installed = typestore_from_bag(bag), jazzy_typestore()
    changed = []
    for msgtype in sorted(set(msgtypes)):
        try:
            same = recorded.hash_rihs01(msgtype) == installed.hash_rihs01(msgtype)
        except Exception:  # a type either store lacks
            same = False
        if not same:
            changed.append(msgtype)
    return changed


def recorded_topics(bag: Path | str) -> dict[str, tuple[str, list]]:
    """{topic: (msgtype, offered QoS profiles as rosbags Qos)} from the bag's channel records."""
    from mcap.records import Channel, Schema
    from rosbags.rosbag2.metadata import parse_qos

    topics, schemas = {}, {}
    for path in _mcap_files(Path(bag)):
        for record in _mcap_records(path):
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                try:
                    offered = parse_qos(record.metadata.get('offered_qos_profiles', ''))
                except Exception:  # damaged: the topic is offered with the default QoS
                    offered = []
                topics[record.topic] = (schemas.get(record.schema_id, ''), offered)
    return topics


class RawMessage(NamedTuple):
    topic: str
    msgtype: str
    timestamp: int  # ns, the bag's log time
    data: bytes  # CDR as received


def iter_raw_messages(bag: Path | str, ends: list | None = None) -> Iterator[RawMessage]:
    """Every message of a bag in file order, complete or killed mid-recording.

    A killed writer leaves no footer and no metadata.yaml; rosbags' own readers refuse such a
    file, so this reads the MCAP records sequentially (mcap's StreamReader) and ends at the
    first record that cannot be read. Decode with
    typestore_from_bag(bag).deserialize_cdr(data, msgtype). ends: as for _mcap_records, one
    FileEnd per file read to its end (a message of a channel never announced counts as damage).
    """
    from mcap.records import Channel, Message, Schema

    for path in _mcap_files(Path(bag)):
        schemas: dict[int, str] = {}
        channels: dict[int, tuple[str, str]] = {}
        unknown = 0
        file_ends: list = []
        for record in _mcap_records(path, file_ends):
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic, schemas.get(record.schema_id, ''))
            elif isinstance(record, Message):
                if record.channel_id not in channels:
                    unknown += 1
                    continue
                topic, msgtype = channels[record.channel_id]
                yield RawMessage(topic, msgtype, record.log_time, record.data)
        if ends is not None:
            for end in file_ends:
                if unknown:
                    problem = f'{unknown} messages of no known channel skipped: damaged'
                    end = end._replace(problem='; '.join(filter(None, (end.problem, problem))))
                ends.append(end)


def recover_bag(killed: Path | str, out_dir: Path | str) -> dict[str, int]:
    """Rewrite what a killed recorder left (no metadata.yaml, no footer) as a complete bag in
    out_dir.

    The copy is a normal rosbag2 v9 MCAP bag (same topics, types, definitions, offered QoS,
    timestamps and raw bytes) that rosbags' Reader/AnyReader, mcap's make_reader and
    `ros2 bag` all open. Returns the message count per topic. out_dir must not exist.
    """
    from mcap.records import Channel, Message, Schema
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos

    counts: dict[str, int] = {}
    # (topic, type) -> connection: a channel comes again in a finished file's summary, and in
    # every file of a split bag (rosbags refuses a connection added twice)
    added: dict[tuple, object] = {}
    with Writer(Path(out_dir), version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for path in _mcap_files(Path(killed)):
            schemas: dict[int, Schema] = {}
            connections: dict[int, object] = {}
            for record in _mcap_records(path):
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    schema = schemas[record.schema_id]
                    key = (record.topic, schema.name)
                    if key not in added:
                        msgdef = schema.data.decode('utf-8')
                        store = typestore_from_definitions({schema.name: msgdef})
                        added[key] = writer.add_connection(
                            record.topic,
                            schema.name,
                            msgdef=msgdef,
                            rihs01=store.hash_rihs01(schema.name),
                            offered_qos_profiles=parse_qos(
                                record.metadata.get('offered_qos_profiles', '')
                            ),
                        )
                        counts.setdefault(record.topic, 0)
                    connections[record.id] = added[key]
                elif isinstance(record, Message):
                    connection = connections[record.channel_id]
                    writer.write(connection, record.log_time, record.data)
                    counts[connection.topic] += 1
    return counts
