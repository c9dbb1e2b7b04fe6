"""Records topics to a rosbag2 bag (MCAP storage, metadata version 9) with rosbags.

    rec = BagRecorder(node, out_dir, [topics.LIGHT, ...])
    ...  # the executor spins node
    rec.close()  # idempotent; BagRecorder is also a context manager

Messages are written as received (raw CDR bytes, never deserialized). Each message's bag
timestamp is the simulation time it refers to: for types whose first field is a
std_msgs/Header or a builtin_interfaces/Time (Light, Schedule, WorldState, Command,
Verdict, rosgraph_msgs/Clock) it is read straight from the CDR bytes; other types get the
latest simulation time seen so far on any stamped topic (0 before the first one).

The bag is written by a process of its own (offline/bag_file.py): the recorder stamps each
message and hands it over in batches of BATCH, so the game's thread pays about a list append a
message instead of rosbags' writing. A game process that dies leaves a finished bag: the
writer process writes what it got and closes it (what the recorder still held, fewer than
BATCH messages since the last flush, is lost).

Incremental writing: rosbags' MCAP writer keeps messages in an in-memory chunk and writes
it only when it exceeds 1 MiB or on close; a killed writer would lose everything. So the
recorder has the pending chunk written and the file flushed every `flush_period` seconds (wall
time). A bag whose writer was killed has no metadata.yaml and no MCAP footer: rosbags'
readers refuse it, but mcap's sequential reader (and
rlgl_world.offline.bag_types.iter_raw_messages) reads every chunk that reached the disk.

Storage faults: the bag directory is checked before anything is recorded (`check_out_dir`: it
must be new or empty, and a file must be creatable and writable there). A write that fails
later (disk full, a file-size limit, an I/O error) stops the recording where it is, never
raising inside an rclpy callback: the file keeps every chunk flushed before, and is closed
without its footer and metadata.yaml, as a killed writer's would be, so `./rlgl analyze`
reads it up to the last flushed message. The recorder learns of it at the next flush;
`failure` holds the error and `check()` raises it as RecordingFailed, which the launcher does
between spins. A writer process that dies is such a failure too, and so is one that does not
answer a flush within bag_file.REPLY_TIMEOUT (a hung disk): check() then closes the bag first,
so a writer that catches up still finishes it.
"""

from __future__ import annotations

import importlib
import struct
import tempfile
import threading
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.qos import QoSProfile
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.typesys.store import Typestore

from rlgl_doll.qos import qos
from rlgl_doll.topics import Topic
from rlgl_world.offline.bag_file import BagWriterProcess, ConnectionSpec, WriterStalled
from rlgl_world.offline.bag_types import jazzy_typestore

BATCH = 256  # messages handed to the writer process at a time (and at every flush)
TIME_TYPE = 'builtin_interfaces/msg/Time'


def message_class(type_name: str):
    """The generated Python class of 'pkg/msg/Name'; ValueError naming type_name if there is "
    "none."""
    parts = type_name.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise ValueError(f"message type {type_name!r} is not of the form 'pkg/msg/Name'")
    try:
        return getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(
            f'unknown message type {type_name!r}: no class {parts[2]} in {parts[0]}.msg'
        ) from None


def starts_with_time(typestore: Typestore, type_name: str) -> bool:
    """Whether the CDR of type_name starts with a builtin_interfaces/Time (directly or as
    Header.stamp)."""
    seen = set()
    while type_name != TIME_TYPE:
        if type_name in seen or type_name not in typestore.fielddefs:
            return False
        seen.add(type_name)
        fields = typestore.fielddefs[type_name][1]
        if not fields:
            return False
        kind, detail = fields[0][1]
        if kind.name != 'NAME':  # a base type, array or sequence first: no time at offset 0
            return False
        type_name = detail
    return True


def stamp_ns(data: bytes) -> int:
    """sec/nanosec of a Time at the start of a CDR payload (after the 4-byte encapsulation header),
    in ns."""
    # Encapsulation kind is big-endian uint16; its low bit is set for little-endian payloads.
    little = data[1] & 1
    sec, nanosec = struct.unpack_from('<iI' if little else '>iI', data, 4)
    return max(0, sec * 1_000_000_000 + nanosec)


def qos_to_rosbags(qos: QoSProfile) -> Qos:
    """An rclpy QoSProfile as rosbags' Qos (what metadata.yaml and the MCAP channel record "
    "store)."""

    def duration(d) -> QosTime:
        sec, nsec = divmod(d.nanoseconds, 1_000_000_000)
        return QosTime(sec, nsec)

    return Qos(
        history=QosHistory[qos.history.name],
        depth=qos.depth,
        reliability=QosReliability[qos.reliability.name],
        durability=QosDurability[qos.durability.name],
        deadline=duration(qos.deadline),
        lifespan=duration(qos.lifespan),
        liveliness=QosLiveliness[qos.liveliness.name],
        liveliness_lease_duration=duration(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
    )


class RecordingFailed(RuntimeError):
    """Writing the bag failed mid-game (disk full, file-size limit, I/O error)."""


def check_out_dir(out_dir: Path | str) -> None:
    """OSError naming out_dir unless a bag can be recorded there: it is new or an empty
    directory, and a file can be created and written in it (or, if it is new, in the nearest
    directory that exists, where it will be made).

    Tried, not predicted from permission bits: root may write where the bits say no, and no one
    can on a read-only file system, under /proc, or below a regular file.
    """
    out_dir = Path(out_dir)
    if out_dir.exists():
        if not out_dir.is_dir():
            raise FileExistsError(
                f'bag directory {out_dir} exists and is not a directory; not recording over it'
            )
        if any(out_dir.iterdir()):
            raise FileExistsError(
                f'bag directory {out_dir} exists and is not empty; refusing to overwrite a '
                f'recording'
            )
    where = out_dir.absolute()
    while not where.exists():
        where = where.parent
    if not where.is_dir():
        raise NotADirectoryError(f'bag directory {out_dir}: {where} is not a directory')
    try:
        with tempfile.TemporaryFile(dir=where) as probe:
            probe.write(b'rlgl')
            probe.flush()
    except OSError as exc:  # the same kind of OSError, with a message that says where
        raise type(exc)(
            f'bag directory {out_dir}: cannot write in {where} ({exc.strerror})'
        ) from None


class BagRecorder:
    """Records raw messages of the given topics to a rosbag2 v9 MCAP bag in out_dir.

    node: an rclpy node the caller owns and spins (it needs no use_sim_time: stamps come from
      the messages).
    out_dir: the bag directory (metadata.yaml and <out_dir.name>.mcap go in it); it must not
      exist or be empty.
    topics: what to record. Bad input raises ValueError naming the value, before anything
      is created.
    typestore: where message definitions come from (default: Jazzy + installed rlgl_msgs).
    flush_period: wall seconds between chunk flushes (None: only rosbags' 1 MiB chunks).
    tap: called as tap(topic, data, timestamp_ns) with every message once it is recorded (the
      live Foxglove view is fed this way, without subscriptions of its own). A tap that raises
      is logged and dropped; recording goes on.
    fed: names of topics among `topics` that the caller hands over with `record(topic, data)`
      rather than by a subscription: a node of this process that sends or hears every message
      of a topic (the world node: the state, the clock, the commands...) saves DDS a second
      delivery of each to this process.
    """

    def __init__(
        self,
        node,
        out_dir: Path | str,
        topics: list[Topic],
        *,
        typestore: Typestore | None = None,
        flush_period: float | None = 1.0,
        tap: Callable[[str, bytes, int], None] | None = None,
        fed=(),
    ):
        self.path = Path(out_dir)
        store = typestore if typestore is not None else jazzy_typestore()
        specs = list(topics)
        classes = {}
        for spec in specs:
            if not isinstance(spec.name, str) or not spec.name.startswith('/'):
                raise ValueError(f'topic name {spec.name!r} must be absolute (start with "/")')
            if spec.name in classes:
                raise ValueError(f'topic {spec.name!r} listed twice')
            classes[spec.name] = message_class(spec.type_name)
            if spec.type_name not in store.fielddefs:
                raise ValueError(f'unknown message type {spec.type_name!r}: not in the typestore')
        fed = set(fed)
        unknown = sorted(fed - set(classes))
        if unknown:
            raise ValueError(f'fed topic(s) {unknown} are not among the topics to record')
        check_out_dir(self.path)
        if self.path.exists():
            self.path.rmdir()  # empty; rosbags' Writer creates the directory itself

        self._node = node
        self._tap = tap
        self._lock = threading.Lock()
        self._closed = False
        self._latest_ns = 0
        self._flushed_ns = None  # the latest stamp on disk, as of the last flush
        self._finished = False  # the bag closed with its footer and metadata.yaml
        self.failure: OSError | None = None
        self._counts = {spec.name: 0 for spec in specs}
        self._pending = []  # (connection index, timestamp, data) not yet sent to the writer
        definitions = {
            name: (store.generate_msgdef(name, ros_version=2)[0], store.hash_rihs01(name))
            for name in {spec.type_name for spec in specs}
        }
        self._writer = BagWriterProcess(
            self.path,
            [
                ConnectionSpec(
                    spec.name,
                    spec.type_name,
                    *definitions[spec.type_name],
                    qos_to_rosbags(qos(spec)),
                )
                for spec in specs
            ],
        )
        self._subscriptions = []
        self._fed = {}  # topic name -> its writer callback, for record()
        self._timer = None
        try:
            for index, spec in enumerate(specs):
                stamped = starts_with_time(store, spec.type_name)
                callback = self._callback(spec.name, index, stamped)
                if spec.name in fed:
                    self._fed[spec.name] = callback
                    continue
                self._subscriptions.append(
                    node.create_subscription(
                        classes[spec.name], spec.name, callback, qos(spec), raw=True
                    )
                )
            if flush_period is not None:
                if not self._writer.flushable:
                    node.get_logger().warning(
                        'rosbags MCAP writer internals changed: no incremental flushing'
                    )
                else:
                    self._timer = node.create_timer(
                        flush_period, self.flush, clock=Clock(clock_type=ClockType.STEADY_TIME)
                    )
        except BaseException:
            self._teardown()
            with suppress(OSError):
                self._writer.close()
            raise

    def _callback(self, topic: str, index: int, stamped: bool):
        def on_message(data: bytes) -> None:
            with self._lock:
                if self._closed or self.failure is not None:
                    return
                if stamped and len(data) >= 12:
                    timestamp = stamp_ns(data)
                    self._latest_ns = max(self._latest_ns, timestamp)
                else:
                    timestamp = self._latest_ns
                self._pending.append((index, timestamp, data))
                self._counts[topic] += 1
                if len(self._pending) >= BATCH:
                    self._send_pending()
            if self._tap is not None:
                try:
                    self._tap(topic, data, timestamp)
                except Exception as exc:  # the bag matters more than the live view
                    self._tap = None
                    self._node.get_logger().error(
                        f'recorder tap failed on {topic} ({type(exc).__name__}: {exc}); '
                        f'recording goes on without it'
                    )

        return on_message

    def _send_pending(self) -> None:
        """(with the lock held) The pending messages to the writer process."""
        if not self._pending:
            return
        batch, self._pending = self._pending, []
        try:
            self._writer.write(batch)
        except OSError as exc:  # the writer process is gone
            self.failure = exc

    def record(self, topic: str, data: bytes) -> None:
        """Record one message of a fed topic (CDR bytes), as a subscription would have."""
        callback = self._fed.get(topic)
        if callback is None:
            raise ValueError(f'topic {topic!r} is not fed to this recorder')
        callback(data)

    @property
    def counts(self) -> dict[str, int]:
        """Messages recorded per topic so far (final after close: what the bag holds)."""
        with self._lock:
            return dict(self._counts)

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def writer_pid(self) -> int:
        """The process id of the bag's writer process."""
        return self._writer.pid

    def _update(self, progress) -> None:
        """(with the lock held) What the writer process says the bag holds."""
        self._flushed_ns = progress.flushed_ns
        if progress.failure is not None:
            self.failure = progress.failure

    def flush(self) -> None:
        """Have every message so far written and the pending chunk flushed to the file, so a
        killed writer leaves them readable; learn of a write that failed."""
        with self._lock:
            if self._closed or self.failure is not None:
                return
            self._send_pending()
            if self.failure is None:
                try:
                    self._update(self._writer.flush())
                except OSError as exc:
                    self.failure = exc

    def check(self) -> None:
        """RecordingFailed, saying what happened and what the bag holds, if a write failed.

        A writer that did not answer in time is given its close first (the game stops here):
        a disk that hung for a while still gets its bag finished."""
        if self.failure is None:
            return
        exc = self.failure
        if isinstance(exc, WriterStalled):
            self.close()
        failed = f'recording to {self.path} failed: {exc.strerror or exc}; the game was stopped. '
        if self.failure is not exc:  # the stalled writer's close failed too
            failed += f'Then: {self.failure.strerror or self.failure}. '
        if self._finished:
            raise RecordingFailed(
                failed + f'The writer then finished the bag: it holds every message recorded, '
                f'up to sim time t = {self._latest_ns * 1e-9:.2f} s, and its metadata.yaml'
            )
        if self._flushed_ns is None:
            raise RecordingFailed(failed + 'No message was flushed before: the bag holds none')
        raise RecordingFailed(
            failed + f'The bag holds every message up to sim time t = '
            f'{self._flushed_ns * 1e-9:.2f} s (flushed before the failure, no metadata.yaml): '
            f'./rlgl analyze {self.path} reads it'
        )

    def _teardown(self) -> None:
        for subscription in self._subscriptions:
            with suppress(Exception):
                self._node.destroy_subscription(subscription)
        self._subscriptions = []
        if self._timer is not None:
            with suppress(Exception):
                self._node.destroy_timer(self._timer)
            self._timer = None

    def close(self) -> None:
        """Stop recording and finish the bag (MCAP summary and metadata.yaml). Idempotent; never
        raises for a write that fails (see failure): the file is then closed as it is."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._teardown()
        with self._lock:
            if self.failure is None:
                self._send_pending()
            try:
                progress = self._writer.close()
            except OSError as exc:
                self.failure = self.failure or exc
                # a writer that answered too late may still have finished the bag
                self._finished = (self.path / 'metadata.yaml').exists()
                return
            self._update(progress)
            self._finished = progress.failure is None
            names = list(self._counts)
            self._counts = dict(zip(names, progress.counts, strict=True))

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def __repr__(self) -> str:
        return (
            f'BagRecorder({str(self.path)!r}, topics={list(self._counts)}, closed={self._closed})'
        )


__all__ = [
    'BagRecorder',
    'RecordingFailed',
    'check_out_dir',
    'message_class',
    'qos_to_rosbags',
    'stamp_ns',
    'starts_with_time',
]
