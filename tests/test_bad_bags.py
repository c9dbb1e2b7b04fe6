"""Bags no one planned for, to ./rlgl analyze and ./rlgl replay: a real recording cut at many
offsets, with bytes flipped or garbage appended, random bytes, empty files, folders without a
.mcap, a bag without /world/state.

The rule: exit 2 with one line naming the path, or exit 0 with the readable part analysed (a
prefix of the game, state for state) and a warning naming the path whenever the input was
damaged; never an exception. Both commands run in-process (replay with its publishing replaced
by a stand-in that keeps the messages: what replay publishes is tests/test_replay.py's), and
once each end to end.
"""

import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import references
from hypothesis import given
from hypothesis import strategies as st

from rlgl_world.offline.bag_types import iter_raw_messages
from rlgl_world.offline.recording import load


@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    """A real recording: 2 robots, 2 s, through the node graph."""
    out = tmp_path_factory.mktemp('bad_bags') / 'small'
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'run',
            '--robots',
            '2',
            '--duration',
            '2',
            '--no-progress',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    return out


class Recording:
    """The small bag read back whole: its game, messages and .mcap bytes (a short repr, since
    hypothesis prints the arguments of a failing example)."""

    def __init__(self, path):
        self.path = path
        self.game = load(path)
        assert self.game.complete and self.game.notes == []
        self.messages = list(iter_raw_messages(path))
        self.data = (path / 'small.mcap').read_bytes()

    def __repr__(self):
        return f'Recording({self.path})'


@pytest.fixture(scope='module')
def rec(small_bag):
    return Recording(small_bag)


def analyze(path):
    """rlgl_world.cli.analyze.main([path, '--json']) in-process: (exit code, summary, stderr)."""
    from rlgl_world.cli import analyze as cli

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main([str(path), '--json'])
    return rc, (json.loads(out.getvalue()) if rc == 0 else None), err.getvalue()


def replay(path):
    """`./rlgl replay` in-process, publishing replaced: (exit code, messages, stderr)"""
    from rlgl_world.cli import bag as cli
    from rlgl_world.ros import launcher
    from rlgl_world.ros import replay as replay_module

    published = []

    def stand_in(topics, messages, rate, delay, on_publish=None):
        assert {m.topic for m in messages} <= set(topics)
        published.extend(messages)
        return 0.0

    err = io.StringIO()
    with (
        mock.patch.object(replay_module, 'replay', stand_in),
        mock.patch.object(launcher.StopSignals, 'install', lambda: None),
        contextlib.redirect_stdout(io.StringIO()),
        contextlib.redirect_stderr(err),
    ):
        rc = cli.play_main([str(path), '--rate', '0', '--delay', '0'], prog='rlgl replay')
    return rc, published, err.getvalue()


def refused(rc, stderr, path, command='analyze'):
    """Exit 2, one line (two for a long path) starting with the command, naming the path."""
    assert rc == 2, stderr
    prefix = 'rlgl analyze: error: ' if command == 'analyze' else 'rlgl replay: '
    assert stderr.startswith(prefix) and str(path) in stderr, stderr
    assert stderr.count('\n') == 1 and len(stderr) < 600, stderr
    return stderr


def check_analyze(path, rec, damaged=True, exact=True):
    """The rule for analyze; the number of states analysed (0 if refused). exact: the bytes
    that were read are the recording's own, so the states read are the game's first ones."""
    rc, summary, stderr = analyze(path)
    if rc == 2:
        refused(rc, stderr, path)
        return 0
    assert rc == 0, stderr
    n = summary['states']
    assert 0 < n
    if exact:  # the readable part is a prefix of the game, state for state
        game = load(path)
        assert game.n_states == n <= rec.game.n_states
        assert list(game.steps) == list(rec.game.steps[:n])
        np.testing.assert_array_equal(game.positions, rec.game.positions[:n])
    if damaged:
        assert stderr.startswith(f'warning: {path}: ') and stderr.count('\n') == 1, stderr
        assert summary['complete'] is False
    return n


def check_replay(path, rec, damaged=True, exact=True):
    rc, published, stderr = replay(path)
    if rc == 2:
        refused(rc, stderr, path, 'replay')
        return 0
    assert rc == 0, stderr
    assert published
    if exact:  # the messages read are the recording's first ones (replay sorts them by stamp)
        assert len(published) <= len(rec.messages)
        assert {m.data for m in published} <= {m.data for m in rec.messages}
    if damaged:
        assert stderr.startswith(f'warning: {path}: '), stderr
    return len(published)


def bag_dir(tmp, name, data, metadata_from=None):
    folder = Path(tmp) / name
    folder.mkdir()
    (folder / f'{name}.mcap').write_bytes(data)
    if metadata_from is not None:
        shutil.copy(metadata_from / 'metadata.yaml', folder)
    return folder


def test_the_intact_bag_is_analysed_without_warning(rec):
    rc, summary, stderr = analyze(rec.path)
    assert (rc, stderr, summary['complete']) == (0, '', True)
    assert summary['sim_time'] == pytest.approx(2.0)
    rc, published, stderr = replay(rec.path)
    assert (rc, stderr) == (0, '') and len(published) == len(rec.messages)


def test_cut_at_many_offsets(tmp_path, rec):
    """Cut every size/30 bytes and in the last 100 (footer, summary): the bag folder with and
    without its metadata.yaml, and the .mcap file alone. Cut later, never fewer states."""
    size = len(rec.data)
    offsets = sorted(set(range(0, size, size // 30)) | set(range(size - 100, size, 9)))
    analysed = []
    for offset in offsets:
        data = rec.data[:offset]
        bare = bag_dir(tmp_path, f'cut{offset}', data)
        with_metadata = bag_dir(tmp_path, f'meta{offset}', data, metadata_from=rec.path)
        n = check_analyze(bare, rec)
        assert check_analyze(with_metadata, rec, exact=False) == n
        assert check_analyze(bare / f'cut{offset}.mcap', rec, exact=False) == n
        check_replay(bare, rec)
        analysed.append(n)
    assert analysed == sorted(analysed)
    assert analysed[0] == 0 and analysed[-1] == rec.game.n_states  # the footer holds no state
    assert 0 < analysed.count(0) < len(analysed)


@references.examples(60)
@given(
    st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), min_size=1, max_size=6),
    st.one_of(st.none(), st.floats(0.05, 1)),
    st.binary(max_size=64),
)
def test_flipped_bytes_cuts_and_garbage(rec, flips, cut, tail):
    data = bytearray(rec.data)
    for where, value in flips:
        data[min(len(data) - 1, int(where * len(data)))] = value
    cut_off = cut is not None and int(cut * len(data)) < len(data)
    if cut_off:
        data = data[: int(cut * len(data))]
    data = bytes(data) + tail
    with tempfile.TemporaryDirectory(prefix='rlgl-bad-bag-') as tmp:
        folder = bag_dir(tmp, 'damaged', data, metadata_from=rec.path)
        # a flip may land in a float and go unnoticed: MCAP chunks carry no CRC here, so only a
        # change of the structure or of a string is seen as damage, and what is read may differ
        damaged = cut_off or bool(tail)
        check_analyze(folder, rec, damaged=damaged, exact=False)
        check_replay(folder, rec, damaged=damaged, exact=False)


@references.examples(40)
@given(st.binary(max_size=2000), st.booleans())
def test_random_bytes(data, with_magic):
    if with_magic:
        data = b'\x89MCAP0\r\n' + data
    with tempfile.TemporaryDirectory(prefix='rlgl-bad-bag-') as tmp:
        folder = bag_dir(tmp, 'random', data)
        for path in (folder, folder / 'random.mcap'):
            rc, _, stderr = analyze(path)
            refused(rc, stderr, path)
            rc, _, stderr = replay(path)
            if rc == 2:
                refused(rc, stderr, path, 'replay')
            else:  # random bytes that happen to hold a message (with_magic): replayed, warned
                assert rc == 0 and stderr.startswith(f'warning: {path}: ')


def test_garbage_after_a_complete_bag_is_ignored_with_a_warning(tmp_path, rec):
    folder = bag_dir(tmp_path, 'garbage', rec.data + os.urandom(1000), metadata_from=rec.path)
    assert check_analyze(folder, rec) == rec.game.n_states
    assert 'garbage.mcap 1000 bytes after the end of its MCAP data, ignored' in analyze(folder)[2]


def test_bags_that_are_not_bags(tmp_path, small_bag):
    from test_analysis import copy_bag_without

    empty_file = bag_dir(tmp_path, 'empty_file', b'')
    no_mcap = tmp_path / 'no_mcap'
    no_mcap.mkdir()
    (no_mcap / 'metadata.yaml').write_text('not: a bag')
    mcap_folder = tmp_path / 'mcap_folder'
    (mcap_folder / 'x.mcap').mkdir(parents=True)
    fifo = tmp_path / 'fifo'
    os.mkfifo(fifo)
    no_state = tmp_path / 'no_state'
    copy_bag_without(small_bag, no_state, '/world/state')
    cases = {
        empty_file: 'empty_file.mcap is empty',
        empty_file / 'empty_file.mcap': 'empty_file.mcap is empty',
        no_mcap: 'no .mcap file',
        mcap_folder: 'no .mcap file',
        fifo: 'neither a directory nor a regular file',
        tmp_path / 'missing': 'no such file',
        small_bag / 'metadata.yaml': 'not an MCAP file',
        no_state: 'no /world/state message',
    }
    for path, words in cases.items():
        for command, run in (('analyze', analyze), ('replay', replay)):
            rc, _, stderr = run(path)
            if command == 'replay' and path == no_state:
                assert rc == 0  # replay needs no world state: it republishes what is there
                continue
            assert words in refused(rc, stderr, path, command), (command, stderr)


def test_a_topic_type_not_installed_is_refused_by_replay(tmp_path, small_bag):
    """A bag carries its definitions, so analyze reads any type; replay must publish it, and
    refuses before ROS starts if the type is not installed here."""
    from mcap.records import Schema
    from rosbags.rosbag2 import StoragePlugin, Writer

    from rlgl_world.offline.bag_types import _mcap_records, typestore_from_definitions

    out = tmp_path / 'foreign'
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for record in _mcap_records(small_bag / 'small.mcap'):
            if isinstance(record, Schema) and record.name == 'std_msgs/msg/String':
                text = record.data.decode()
                store = typestore_from_definitions({'other_pkg/msg/Note': text})
                connection = writer.add_connection(
                    '/note',
                    'other_pkg/msg/Note',
                    msgdef=text,
                    rihs01=store.hash_rihs01('other_pkg/msg/Note'),
                )
                writer.write(connection, 0, b'\x00\x01\x00\x00\x03\x00\x00\x00hi\x00')
                break
        else:
            pytest.fail('no std_msgs/String schema in the bag')
    rc, _, stderr = replay(out)
    assert 'topic /note' in refused(rc, stderr, out, 'replay') and 'other_pkg' in stderr


def test_end_to_end(tmp_path, rec):
    """The same as a user runs them: a cut bag analysed and replayed with a warning (replay over
    DDS, as fast as possible), random bytes refused."""
    cut = bag_dir(tmp_path, 'cut', rec.data[: len(rec.data) * 9 // 10])
    junk = bag_dir(tmp_path, 'junk', os.urandom(4096))

    def cli(*args):
        return subprocess.run(
            [sys.executable, '-m', 'rlgl_world.cli', *args],
            capture_output=True,
            text=True,
            timeout=120,
        )

    result = cli('analyze', str(cut))
    assert result.returncode == 0 and result.stderr.startswith(f'warning: {cut}: '), result.stderr
    assert 'ends mid-record' in result.stderr and 'Traceback' not in result.stderr
    result = cli('replay', str(cut), '--rate', '0', '--delay', '0')
    assert result.returncode == 0 and result.stderr.startswith(f'warning: {cut}: '), result.stderr
    assert 'replayed' in result.stdout
    for command in ('analyze', 'replay'):
        result = cli(command, str(junk))
        assert result.returncode == 2 and 'not an MCAP file' in result.stderr, result.stderr
        assert str(junk) in result.stderr and 'Traceback' not in result.stderr


def commands(*rows):
    """Recorded commands as load() keeps them: (columns, topic robots, bag positions), from
    rows (topic robot, claimed id, step, ux, game_id) in bag order (positions 1, 2, ...)."""
    from rlgl_world.offline.recording import COMMAND_COLUMNS

    c = {name: np.zeros(len(rows)) for name in COMMAND_COLUMNS}
    robots = np.array([row[0] for row in rows])
    for name, k in (('id', 1), ('step', 2), ('ux', 3), ('game_id', 4)):
        c[name] = np.array([row[k] for row in rows], dtype=float)
    return c, robots, np.arange(1, len(rows) + 1)


@pytest.mark.parametrize(
    'rows, faults, taken',
    [
        # robot, id, step, ux, game: every one of the game's commands, on time
        ([(1, 1, 0, 0.1, 7), (2, 2, 0, 0.2, 7), (1, 1, 1, 0.1, 7)], {}, [1, 1, 1]),
        # robot 2 faulted (bag position 3) before its command for that step came
        ([(1, 1, 5, 0.1, 7), (2, 2, 4, 0.2, 7), (2, 2, 5, 0.2, 7)], {2: 3}, [1, 1, 0]),
        # a second command of a step (a forged one, or a duplicate): the first is taken
        ([(3, 3, 2, 0.1, 7), (3, 3, 2, 0.9, 7)], {}, [1, 0]),
        # a command claiming another robot is refused (its robot faulted), and never filed
        # under the one it claims
        ([(3, 5, 2, 0.1, 7), (5, 5, 2, 0.2, 7), (3, 3, 2, 0.3, 7)], {3: 4}, [0, 1, 0]),
        # a command of another game on the same topics, before the game's own
        ([(1, 1, 0, 0.5, 8), (1, 1, 0, 0.1, 7)], {}, [0, 1]),
        # a u that is not finite is refused
        ([(1, 1, 0, np.nan, 7), (1, 1, 0, 0.1, 7)], {1: 3}, [0, 0]),
    ],
    ids=['on time', 'late', 'second', 'claims another', 'another game', 'not finite'],
)
def test_the_commands_analysed_are_the_ones_the_world_took(rows, faults, taken):
    """A bag holds every command sent; the world takes only some (world_node._on_command)."""
    from rlgl_world.offline.recording import accepted_commands

    c, robots, order = commands(*rows)
    assert accepted_commands(c, robots, order, 7, faults).tolist() == [bool(t) for t in taken]
