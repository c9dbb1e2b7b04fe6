"""Storage faults: a bag folder no one can write is refused before the game starts; a disk that
fills mid-game ends the game with a clear message and a bag that ./rlgl analyze reads up to the
last flushed message.

The tests run as root, for whom permission bits do not stop a write. A folder that root cannot
write either is used instead: a path below a regular file, one under /proc, and a read-only
tmpfs mounted by the test in a mount namespace of its own (`unshare -m`, so nothing outside
sees it). A full disk is a file-size limit (RLIMIT_FSIZE) on the launcher, which then gets
EFBIG (./rlgl run ignores SIGXFSZ, so the write fails instead of the process dying), and a
small tmpfs that fills up for real (ENOSPC).
"""

import contextlib
import errno
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path
from unittest import mock

import pytest
from ros_support import reliable
from rosbags.rosbag2 import WriterError

from rlgl_doll.cdr import Codec
from rlgl_doll.qos import qos
from rlgl_doll.topics import Topic
from rlgl_msgs.msg import WorldState
from rlgl_world.core.scenario_file import load_scenario
from rlgl_world.offline import bag_file as bag_file_module
from rlgl_world.offline import bag_types
from rlgl_world.offline.bag_file import (
    BagFile,
    BagWriterProcess,
    ConnectionSpec,
    WriterStalled,
)
from rlgl_world.ros import launcher
from rlgl_world.ros.recorder import BagRecorder, RecordingFailed, check_out_dir, qos_to_rosbags


def can_mount() -> bool:
    if shutil.which('unshare') is None:
        return False
    probe = subprocess.run(
        ['unshare', '-m', '--propagation', 'private', 'true'], capture_output=True, timeout=30
    )
    return probe.returncode == 0


MOUNTS = pytest.mark.skipif(
    not can_mount(), reason='needs unshare -m (a mount namespace: root or CAP_SYS_ADMIN)'
)


def in_mount(mount_options, mount_point, command, **kwargs):
    """command in a private mount namespace where a tmpfs is mounted at mount_point."""
    script = 'mount -t tmpfs -o "$1" rlgl-test "$2" && shift 2 && exec "$@"'
    return subprocess.run(
        ['unshare', '-m', '--propagation', 'private', 'sh', '-c', script, 'sh']
        + [mount_options, str(mount_point)]
        + command,
        capture_output=True,
        text=True,
        **kwargs,
    )


def rlgl_run(*args):
    return [sys.executable, '-m', 'rlgl_world.cli', 'run', '--no-progress', *args]


# ------------------------------------------------------------------ not writable
def test_check_out_dir_tries_a_write_where_the_bag_would_go(tmp_path):
    a_file = tmp_path / 'a_file'
    a_file.write_text('x')
    cases = {
        a_file / 'bag': f'{a_file} is not a directory',
        a_file / 'deeper' / 'bag': f'{a_file} is not a directory',
        Path('/proc/rlgl-no-such-dir/bag'): 'cannot write in /proc',
        a_file: 'exists and is not a directory',
    }
    for out_dir, words in cases.items():
        with pytest.raises(OSError) as exc:
            check_out_dir(out_dir)
        assert str(exc.value).startswith(f'bag directory {out_dir}'), str(exc.value)
        assert words in str(exc.value), str(exc.value)
    check_out_dir(tmp_path / 'new' / 'bag')  # made on recording: its parent is writable
    assert not (tmp_path / 'new').exists() and os.listdir(tmp_path) == ['a_file']


def test_an_unwritable_out_dir_is_refused_before_any_node_is_made(tmp_path):
    """play_game refuses it before the domain lock, rclpy or a node: Game is never made."""
    a_file = tmp_path / 'a_file'
    a_file.write_text('x')
    with (
        mock.patch.object(launcher, 'Game', side_effect=AssertionError('Game was made')),
        mock.patch.object(launcher, 'domain_lock', side_effect=AssertionError('lock taken')),
        pytest.raises(NotADirectoryError, match='is not a directory'),
    ):
        launcher.play_game(load_scenario(robots=1, duration=1.0), a_file / 'bag')


@pytest.mark.skipif(os.geteuid() == 0, reason='root writes whatever the permission bits say')
def test_a_read_only_folder_is_refused_for_a_normal_user(tmp_path):
    tmp_path.chmod(0o555)
    try:
        with pytest.raises(PermissionError, match='cannot write in'):
            check_out_dir(tmp_path / 'bag')
    finally:
        tmp_path.chmod(0o755)


@MOUNTS
def test_run_refuses_a_read_only_file_system_before_the_game_starts(tmp_path):
    mount_point = tmp_path / 'ro'
    mount_point.mkdir()
    out = mount_point / 'bag'
    result = in_mount('ro,size=1m', mount_point, rlgl_run('--robots', '1', '--out', str(out)))
    assert result.returncode == 2, result.stderr
    assert result.stderr == (
        f'rlgl run: bag directory {out}: cannot write in {mount_point} (Read-only file system)\n'
    )
    assert result.stdout == ''


# ------------------------------------------------------------------ a disk that fills
def limit_file_size(limit):
    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return preexec


def assert_stopped_with_a_readable_bag(result, out, bag=None):
    """Exit 1, one clear message naming out; the bag (out, or a copy of it) holds at least what
    the message says, is cut off, and analyze reads it with a warning."""
    bag = out if bag is None else bag
    assert result.returncode == 1, (result.stdout, result.stderr)
    assert 'Traceback' not in result.stderr and 'game over' not in result.stdout
    match = re.search(
        rf'rlgl run: recording to {re.escape(str(out))} failed: (.+); the game was stopped\. '
        rf'The bag holds every message up to sim time t = ([0-9.]+) s \(flushed before the '
        rf'failure, no metadata\.yaml\): \./rlgl analyze {re.escape(str(out))} reads it\n',
        result.stderr,
    )
    assert match, result.stderr
    promised = float(match.group(2))
    assert not (bag / 'metadata.yaml').exists()
    analyzed = subprocess.run(
        [sys.executable, '-m', 'rlgl_world.cli', 'analyze', str(bag), '--json'],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert analyzed.returncode == 0, analyzed.stderr
    assert analyzed.stderr.startswith(f'warning: {bag}: no metadata.yaml'), analyzed.stderr
    summary = json.loads(analyzed.stdout)
    assert summary['complete'] is False
    assert promised <= summary['sim_time'] < 30.0  # stopped long before the end
    return match.group(1), summary


def test_a_file_size_limit_mid_game_stops_it_with_the_bag_readable(tmp_path):
    """RLIMIT_FSIZE of 300 kB: a 2-robot game writes some 30 kB a simulated second (zstd
    chunks), paced at 2x real time, so the limit is hit after a few one-second flushes."""
    out = tmp_path / 'bag'
    result = subprocess.run(
        rlgl_run('--robots', '2', '--duration', '30', '--realtime', '2', '--out', str(out)),
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=limit_file_size(300_000),
    )
    reason, _ = assert_stopped_with_a_readable_bag(result, out)
    assert reason == 'File too large'
    assert (out / 'bag.mcap').stat().st_size <= 300_000


@MOUNTS
def test_a_full_disk_mid_game_stops_it_with_the_bag_readable(tmp_path):
    mount_point = tmp_path / 'small_disk'
    mount_point.mkdir()
    out = mount_point / 'bag'
    # The bag is analysed inside the namespace too: the tmpfs is gone once it ends.
    script = (
        f'{sys.executable} -m rlgl_world.cli run --no-progress --robots 2 --duration 30 '
        f'--realtime 2 --out {out}; echo "exit $?" >&2; cp -r {out} {tmp_path / "copy"}'
    )
    result = in_mount('size=300k', mount_point, ['sh', '-c', script], timeout=120)
    assert result.stderr.rstrip().endswith('exit 1'), result.stderr
    result.returncode = 1
    result.stderr = result.stderr.rstrip()[: -len('exit 1')]
    reason, _ = assert_stopped_with_a_readable_bag(result, out, tmp_path / 'copy')
    assert reason == 'No space left on device'


# ------------------------------------------------------------------ the recorder itself
class FailingFile:
    """A file object whose writes fail as on a full disk, from the moment it replaces one."""

    def __init__(self, real):
        self.real = real

    def write(self, data):
        raise OSError(errno.ENOSPC, 'No space left on device')

    def flush(self):
        raise OSError(errno.ENOSPC, 'No space left on device')

    def close(self):
        self.real.close()

    def tell(self):
        return self.real.tell()


TOPIC = Topic('/storage/state', 'rlgl_msgs/msg/WorldState', latched=False, depth=100)


def topic_spec() -> ConnectionSpec:
    store = bag_types.jazzy_typestore()
    return ConnectionSpec(
        TOPIC.name,
        TOPIC.type_name,
        store.generate_msgdef(TOPIC.type_name, ros_version=2)[0],
        store.hash_rihs01(TOPIC.type_name),
        qos_to_rosbags(qos(TOPIC)),
    )


def bag_file(path):
    """A BagFile of TOPIC, in this process, to break its file under it."""
    return BagFile(path, [topic_spec()])


def write_states(bag, steps):
    codec = Codec(WorldState)
    for step in steps:
        msg = WorldState(step=step)
        msg.header.stamp.sec = step
        bag.write(0, step * 1_000_000_000, codec.encode(msg))


def steps_in(bag_dir, ends=None):
    store = bag_types.typestore_from_bag(bag_dir)
    return [
        store.deserialize_cdr(m.data, m.msgtype).step
        for m in bag_types.iter_raw_messages(bag_dir, ends)
    ]


def test_a_failing_write_stops_the_writing_and_keeps_what_was_flushed(tmp_path):
    bag = bag_file(tmp_path / 'bag')
    write_states(bag, range(1, 11))
    bag.flush()
    assert bag.progress() == ([10], 10_000_000_000, None)
    storage = bag._writer.storage
    storage.bio = FailingFile(storage.bio)
    write_states(bag, range(11, 21))
    assert bag.counts == [20]  # in the writer's chunk, not on disk
    bag.flush()  # the disk is full: writing stops, nothing raised
    assert isinstance(bag.failure, OSError) and bag.failure.errno == errno.ENOSPC
    write_states(bag, [21])
    assert bag.counts == [20]  # no longer written
    assert bag.progress().flushed_ns == 10_000_000_000
    bag.close()  # never raises; closes the file as it is
    bag.close()
    assert not (tmp_path / 'bag' / 'metadata.yaml').exists()
    ends = []
    assert steps_in(tmp_path / 'bag', ends) == list(range(1, 11))
    assert ends[0].problem.endswith('without the MCAP footer: cut off')


def test_a_disk_full_at_close_is_reported_too(tmp_path):
    """The footer and summary are written on close: a failure there is the game's too."""
    bag = bag_file(tmp_path / 'bag')
    write_states(bag, range(1, 6))
    bag.flush()
    storage = bag._writer.storage
    storage.bio = FailingFile(storage.bio)
    bag.close()
    assert bag.failure.errno == errno.ENOSPC
    assert not (tmp_path / 'bag' / 'metadata.yaml').exists()
    assert steps_in(tmp_path / 'bag') == list(range(1, 6))


def test_a_disk_full_before_the_first_flush_leaves_nothing(tmp_path):
    bag = bag_file(tmp_path / 'bag')
    storage = bag._writer.storage
    storage.bio = FailingFile(storage.bio)
    write_states(bag, range(1, 6))
    bag.close()
    assert bag.progress() == ([5], None, bag.failure) and bag.failure is not None
    assert steps_in(tmp_path / 'bag') == []


def record(ros, recorder, publisher, steps):
    for step in steps:
        msg = WorldState(step=step)
        msg.header.stamp.sec = step
        publisher.publish(msg)
    ros.spin_until(lambda: recorder.counts[TOPIC.name] >= steps[-1], timeout=10)


def recording_of_ten(ros, bag, name):
    """(recorder, publisher): a recorder of TOPIC to bag, its first 10 steps flushed."""
    node = ros.node(name)
    recorder = BagRecorder(node, bag, [TOPIC], flush_period=None)
    publisher = node.create_publisher(WorldState, TOPIC.name, reliable(100))
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    record(ros, recorder, publisher, range(1, 11))
    recorder.flush()
    return recorder, publisher


def test_a_killed_writer_process_stops_the_recording_and_keeps_what_was_flushed(ros, tmp_path):
    recorder, publisher = recording_of_ten(ros, tmp_path / 'bag', 'storage_fault')
    recorder.check()  # nothing failed yet
    os.kill(recorder.writer_pid, signal.SIGKILL)
    record(ros, recorder, publisher, range(11, 21))
    recorder.flush()  # learns it, raises nothing inside rclpy
    assert isinstance(recorder.failure, OSError)
    publisher.publish(WorldState(step=21))
    ros.spin_until(lambda: False, timeout=0.5)
    assert recorder.counts[TOPIC.name] == 20  # no longer recorded
    with pytest.raises(RecordingFailed) as exc:
        recorder.check()
    assert f'the bag writer process {recorder.writer_pid} was killed by SIGKILL' in str(exc.value)
    assert 'every message up to sim time t = 10.00 s' in str(exc.value)
    recorder.close()  # never raises
    recorder.close()
    assert not (tmp_path / 'bag' / 'metadata.yaml').exists()
    assert steps_in(tmp_path / 'bag') == list(range(1, 11))


@pytest.mark.parametrize('resumes_after', [0.3, 3.0], ids=['within the close', 'after it'])
def test_a_writer_that_stalls_stops_the_game_and_still_finishes_its_bag(
    ros, tmp_path, monkeypatch, resumes_after
):
    """A disk that hangs past the reply timeout stops the game; the writer, once it catches up,
    finishes the bag, and the message says so: whether it answers the close in time, or only
    while it is waited for to end. The late answer to the flush given up on was taken for the
    close's (and the message said the bag had no metadata.yaml)."""
    monkeypatch.setattr(bag_file_module, 'REPLY_TIMEOUT', 2.0)
    recorder, publisher = recording_of_ten(ros, tmp_path / 'bag', 'storage_stall')
    os.kill(recorder.writer_pid, signal.SIGSTOP)  # as a process blocked on a hung disk
    try:
        record(ros, recorder, publisher, range(11, 21))
        recorder.flush()  # no answer in 1 s: the recording stops
        assert isinstance(recorder.failure, WriterStalled)
        threading.Timer(resumes_after, os.kill, (recorder.writer_pid, signal.SIGCONT)).start()
        with pytest.raises(RecordingFailed) as exc:
            recorder.check()
    finally:
        with contextlib.suppress(ProcessLookupError):  # reaped by the close
            os.kill(recorder.writer_pid, signal.SIGCONT)
    message = str(exc.value)
    assert f'the bag writer process {recorder.writer_pid} did not answer in 2 s' in message
    assert (
        'The writer then finished the bag: it holds every message recorded, up to sim '
        'time t = 20.00 s, and its metadata.yaml' in message
    )
    assert recorder.counts[TOPIC.name] == 20
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()
    assert steps_in(tmp_path / 'bag') == list(range(1, 21))


def test_a_writer_lost_before_the_first_flush_says_the_bag_holds_nothing(ros, tmp_path):
    recorder = BagRecorder(ros.node('storage_fault_early'), tmp_path / 'bag', [TOPIC])
    os.kill(recorder.writer_pid, signal.SIGKILL)
    recorder.close()
    with pytest.raises(RecordingFailed, match='No message was flushed before: the bag holds none'):
        recorder.check()


def test_a_writer_process_that_cannot_open_the_bag_says_why(tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(WriterError, match=f'{tmp_path / "bag"} exists already'):
        BagWriterProcess(tmp_path / 'bag', [])


def test_a_game_that_dies_in_the_middle_of_a_message_leaves_its_bag_finished(tmp_path):
    """The writer once ended with a traceback (OSError: got end of file during message), though
    its bag was finished: it ends as when the pipe closes between two messages."""
    import multiprocessing
    import struct

    from rlgl_world.offline.bag_file import serve

    requests, to_writer = multiprocessing.Pipe(duplex=False)
    replies, from_writer = multiprocessing.Pipe(duplex=False)
    out = tmp_path / 'bag'
    codec = Codec(WorldState)
    to_writer.send((out, [topic_spec()]))
    to_writer.send(('write', [(0, 10**9, codec.encode(WorldState(step=1)))]))
    to_writer.send(('flush', 1))
    os.write(to_writer.fileno(), struct.pack('!i', 1000) + b'half a message')
    to_writer.close()
    serve(requests, from_writer)  # returns, raising nothing
    assert [reply[0] for reply in (replies.recv(), replies.recv())] == ['ready', 'flushed']
    assert steps_in(out) == [1] and (out / 'metadata.yaml').exists()


def test_the_late_answer_to_a_flush_given_up_on_is_not_taken_for_the_next(tmp_path, monkeypatch):
    monkeypatch.setattr(bag_file_module, 'REPLY_TIMEOUT', 0.5)
    codec = Codec(WorldState)
    writer = BagWriterProcess(tmp_path / 'bag', [topic_spec()])

    def write(steps):
        writer.write([(0, step * 10**9, codec.encode(WorldState(step=step))) for step in steps])

    try:
        write(range(1, 11))
        assert writer.flush().counts == [10]
        os.kill(writer.pid, signal.SIGSTOP)
        write(range(11, 21))
        with pytest.raises(WriterStalled, match='did not answer in 0.5 s'):
            writer.flush()
        os.kill(writer.pid, signal.SIGCONT)
        write(range(21, 31))
        assert writer.flush().counts == [30]  # not the late answer's 20
        assert writer.close().counts == [30]
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(writer.pid, signal.SIGCONT)
    assert steps_in(tmp_path / 'bag') == list(range(1, 31))


def test_a_finished_bag_is_recovered_as_it_is(tmp_path):
    """recover_bag read a finished file's summary channels as new ones, and rosbags refused them
    (a connection added twice): the bag of a writer killed inside its close, after the summary
    reached the disk, could not be recovered."""
    bag = bag_file(tmp_path / 'bag')
    write_states(bag, range(1, 6))
    bag.close()
    assert bag_types.recover_bag(tmp_path / 'bag', tmp_path / 'again') == {TOPIC.name: 5}
    assert steps_in(tmp_path / 'again') == [1, 2, 3, 4, 5]


def test_a_writer_process_that_cannot_start_leaves_no_pipe_open(tmp_path, monkeypatch):
    def no_process(*args, **kwargs):
        raise OSError(errno.EAGAIN, 'Resource temporarily unavailable')

    monkeypatch.setattr(subprocess, 'Popen', no_process)
    before = set(os.listdir('/proc/self/fd'))
    with pytest.raises(OSError, match='Resource temporarily unavailable'):
        BagWriterProcess(tmp_path / 'bag', [topic_spec()])
    assert set(os.listdir('/proc/self/fd')) == before
