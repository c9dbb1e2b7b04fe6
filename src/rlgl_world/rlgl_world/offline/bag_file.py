"""The bag on disk: a rosbag2 v9 MCAP bag written with rosbags, in a process of its own.

    writer = BagWriterProcess(out_dir, connections)  # python -m rlgl_world.offline.bag_file
    writer.write([(connection index, timestamp ns, CDR bytes), ...])  # sent, not waited for
    progress = writer.flush()  # pending chunk on disk; what the bag holds (BagProgress)
    progress = writer.close()  # MCAP summary and metadata.yaml written

Why a process of its own: rosbags writes a message in about 6 us of Python, which the game's one
thread paid for every message (0.14 ms a step of the paper game, about a sixth of its speed,
measured); and a bag whose game process is killed is still finished (MCAP footer,
metadata.yaml): the writer sees its pipe close, writes what it got and ends. Only when the
writer itself is killed (with the whole process group, say) is the bag left without them, and
then it holds every chunk flushed before (`iter_raw_messages` and `recover_bag` read it).

`BagFile` is the writer's own work (rosbags' Writer, chunk flushes, storage faults), usable in
any process. A write that fails (disk full, a file-size limit, an I/O error) stops the writing
where it is; the file keeps every chunk flushed before and is closed without footer and
metadata.yaml. The writer ignores SIGINT and SIGTERM (Ctrl-C reaches the whole process group;
the game stops it by closing the pipe, after its last messages) and SIGXFSZ (a file-size limit
is an OSError to report, not a death).
"""

from __future__ import annotations

import fcntl
import os
import pickle
import signal
import subprocess
import sys
import time
from contextlib import suppress
from multiprocessing.connection import Connection
from pathlib import Path
from typing import NamedTuple

from rosbags.interfaces import Qos
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

BAG_VERSION = 9
START_TIMEOUT = 60.0  # wall seconds for the writer process to open the bag
REPLY_TIMEOUT = 120.0  # wall seconds for a flush or close (it first writes what is queued)
PIPE_SIZE = 1 << 20  # bytes of the pipe to the writer (Linux's default limit for a user)


class ConnectionSpec(NamedTuple):
    """One topic of the bag, as rosbags' Writer.add_connection takes it."""

    topic: str
    msgtype: str
    msgdef: str  # the message definition (typestore.generate_msgdef)
    rihs01: str  # its type hash (typestore.hash_rihs01)
    qos: Qos  # the QoS offered on the topic


class BagProgress(NamedTuple):
    """What a bag holds, as of a flush or close."""

    counts: list  # messages written, per connection index
    flushed_ns: int | None  # the latest stamp on disk as of the last flush (None: nothing flushed)
    failure: OSError | None  # the write that failed, if one did


class BagFile:
    """A bag being written in this process (the writer process's work)."""

    def __init__(self, path: Path | str, connections: list[ConnectionSpec]):
        self.path = Path(path)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        # zstd inside each MCAP chunk, as rosbag2's MCAP presets do: a game's bag is about 6
        # times smaller for a few microseconds a step; readers decompress chunk by chunk.
        self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        try:
            self._connections = [
                self._writer.add_connection(
                    c.topic,
                    c.msgtype,
                    msgdef=c.msgdef,
                    rihs01=c.rihs01,
                    offered_qos_profiles=[c.qos],
                )
                for c in connections
            ]
        except BaseException:
            with suppress(Exception):
                self._writer.abort()
            raise
        # rosbags keeps a chunk in memory until it passes 1 MiB: flush() writes it out early,
        # through these internals of its MCAP writer.
        self.flushable = all(
            hasattr(self._writer.storage, a) for a in ('close_chunk', 'chunk', 'bio')
        )
        self.counts = [0] * len(connections)
        self.failure: OSError | None = None
        self.closed = False
        self._latest_ns = 0
        self._flushed_ns = None
        self._dirty = False

    def write(self, index: int, timestamp: int, data: bytes) -> None:
        """Message data on connection index, at bag time timestamp (ns)."""
        if self.failure is not None or self.closed:
            return
        try:  # the writer goes to disk when its chunk passes 1 MiB
            self._writer.write(self._connections[index], timestamp, data)
        except OSError as exc:
            self.failure = exc
            return
        self.counts[index] += 1
        self._latest_ns = max(self._latest_ns, timestamp)
        self._dirty = True

    def flush(self) -> None:
        """The pending chunk to the file, and the file flushed: a killed writer leaves it
        readable."""
        if self.closed or self.failure is not None or not self._dirty or not self.flushable:
            return
        storage = self._writer.storage
        try:
            if storage.chunk.msgs:
                storage.close_chunk()
            storage.bio.flush()
        except OSError as exc:
            self.failure = exc
            return
        self._flushed_ns = self._latest_ns
        self._dirty = False

    def close(self) -> None:
        """The MCAP summary and metadata.yaml written; after a failure, the file closed as it
        is (what reached the disk stays, as after a kill). Idempotent; never raises for a
        write that fails (see failure)."""
        if self.closed:
            return
        self.closed = True
        if self.failure is None:
            try:
                self._writer.close()
                return
            except OSError as exc:
                self.failure = exc
        # The buffered rest may fail to write again; the file is closed all the same.
        with suppress(OSError):
            self._writer.abort()

    def progress(self) -> BagProgress:
        return BagProgress(list(self.counts), self._flushed_ns, self.failure)


class WriterGone(OSError):
    """The writer process ended before the bag was closed."""


class WriterStalled(WriterGone):
    """The writer process did not answer in time (a disk that hangs): it may still catch up."""


class BagWriterProcess:
    """A BagFile in a writer process of its own, fed through a pipe (see the module docstring).

    The bag must not exist yet. An error opening it (rosbags' WriterError, an OSError) is raised
    here, as the writer met it. Should the writer process end early, every call from then on
    raises WriterGone (an OSError) saying how it ended.
    """

    def __init__(self, path: Path | str, connections: list[ConnectionSpec]):
        self.path = Path(path)
        to_writer, from_game = os.pipe()
        from_writer, to_game = os.pipe()
        with suppress(OSError):  # room for several batches: the game rarely waits for the writer
            fcntl.fcntl(from_game, fcntl.F_SETPIPE_SZ, PIPE_SIZE)
        try:
            self.process = subprocess.Popen(
                [sys.executable, '-m', __name__, str(to_writer), str(to_game)],
                pass_fds=(to_writer, to_game),
            )
        except BaseException:
            os.close(from_game)
            os.close(from_writer)
            raise
        finally:
            os.close(to_writer)
            os.close(to_game)
        self._requests = Connection(from_game, readable=False)
        self._replies = Connection(from_writer, writable=False)
        # Flushes and closes are numbered, and so are their answers: the late answer to one
        # given up on (WriterStalled) is not taken for the next one's.
        self._asked = 0
        try:
            self._send((str(self.path), list(connections)))
            kind, detail = self._reply(START_TIMEOUT)
            if kind == 'error':
                raise detail
            self.flushable = detail
        except BaseException:
            self._end()
            raise

    @property
    def pid(self) -> int:
        return self.process.pid

    def write(self, batch: list) -> None:
        """[(connection index, timestamp ns, data)]: sent to the writer, not waited for."""
        self._send(('write', batch))

    def flush(self) -> BagProgress:
        """Once every message sent so far is written, the pending chunk to disk."""
        return self._ask('flush')

    def close(self) -> BagProgress:
        """Write what is queued, finish the bag and end the writer process."""
        try:
            return self._ask('close')
        finally:
            self._end()

    def _ask(self, kind: str) -> BagProgress:
        self._asked += 1
        self._send((kind, self._asked))
        return self._reply(REPLY_TIMEOUT)[1]

    def _send(self, message) -> None:
        try:
            self._requests.send(message)
        except OSError:  # BrokenPipeError: the writer is gone
            raise self._gone() from None

    def _reply(self, timeout: float):
        """(kind, detail) of the answer to the latest request, within timeout seconds."""
        deadline = time.monotonic() + timeout
        try:
            while self._replies.poll(max(0.0, deadline - time.monotonic())):
                kind, number, detail = self._replies.recv()
                if number == self._asked:
                    return kind, detail
        except (EOFError, OSError):
            raise self._gone() from None
        if self.process.poll() is not None:
            raise self._gone()
        raise WriterStalled(f'the bag writer process {self.pid} did not answer in {timeout:g} s')

    def _gone(self) -> WriterGone:
        with suppress(subprocess.TimeoutExpired):
            self.process.wait(timeout=5)
        code = self.process.returncode
        if code is None:
            how = 'stopped answering'
        elif code < 0:
            try:
                how = f'was killed by {signal.Signals(-code).name}'
            except ValueError:  # a signal without a name (a real-time one)
                how = f'was killed by signal {-code}'
        else:
            how = f'exited with code {code}'
        return WriterGone(f'the bag writer process {self.pid} {how}')

    def _end(self) -> None:
        """Close the pipes (the writer ends on their end) and reap the process."""
        for connection in (self._requests, self._replies):
            with suppress(OSError):
                connection.close()
        try:
            self.process.wait(timeout=REPLY_TIMEOUT)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def serve(requests: Connection, replies: Connection) -> None:
    """The writer process: open the bag, then write, flush and close as asked. When the pipe
    closes without a close request (the game's process died), the bag is finished with what
    came."""

    def reply(message) -> None:
        with suppress(OSError):  # the game is gone: the bag is finished all the same
            replies.send(message)

    path, connections = requests.recv()
    try:
        bag = BagFile(path, connections)
    except Exception as exc:
        try:
            pickle.dumps(exc)
        except Exception:
            exc = RuntimeError(f'{type(exc).__name__}: {exc}')
        reply(('error', 0, exc))
        return
    reply(('ready', 0, bag.flushable))
    try:
        while True:
            try:
                kind, detail = requests.recv()
            except (EOFError, OSError):  # OSError: the game died in the middle of a message
                return
            if kind == 'write':
                for index, timestamp, data in detail:
                    bag.write(index, timestamp, data)
            elif kind == 'flush':  # detail: the request's number, which its answer carries
                bag.flush()
                reply(('flushed', detail, bag.progress()))
            else:  # close
                bag.close()
                reply(('closed', detail, bag.progress()))
                return
    finally:
        bag.close()


def main() -> None:
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGXFSZ):
        signal.signal(signum, signal.SIG_IGN)
    to_writer, to_game = (int(fd) for fd in sys.argv[1:3])
    serve(Connection(to_writer, writable=False), Connection(to_game, readable=False))


if __name__ == '__main__':
    # Run as the module's own name, so that what it sends unpickles as rlgl_world's classes.
    from rlgl_world.offline.bag_file import main as module_main

    module_main()
