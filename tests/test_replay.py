"""./rlgl bag play (and its alias ./rlgl replay): a recorded game republished, heard message for
message, in order, in sim time."""

import subprocess
import sys

import numpy as np
import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from ros_support import latched
from rosgraph_msgs.msg import Clock

from rlgl_msgs.msg import Schedule, WorldState
from rlgl_world.offline import recording

KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('replay') / 'bag'
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'run',
            '--robots',
            '3',
            '--duration',
            '10',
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


def test_replay_is_heard_message_for_message_in_order_with_sim_time(ros, small_bag):
    recorded = recording.load(small_bag)
    listener = ros.node('replay_listener')
    states, clocks = [], []
    listener.create_subscription(WorldState, '/world/state', states.append, KEEP_ALL)
    listener.create_subscription(Clock, '/clock', clocks.append, KEEP_ALL)
    replay = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'bag',
            'play',
            str(small_bag),
            '--rate',
            '4',
            '--delay',
            '5',
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert ros.spin_until(lambda: len(states) == len(recorded.steps), timeout=60), (
            f'heard {len(states)} of {len(recorded.steps)} states'
        )
        late = []  # a subscriber that joins mid-replay still gets the latched schedule
        ros.node('late_listener').create_subscription(
            Schedule, '/doll/schedule', late.append, latched()
        )
        assert ros.spin_until(lambda: late, timeout=10)
    finally:
        stdout, stderr = replay.communicate(timeout=60)
    assert replay.returncode == 0, stderr
    assert [s.step for s in states] == list(recorded.steps)
    assert [s.time for s in states] == list(recorded.t)
    assert [np.column_stack((s.x, s.y)).tolist() for s in states] == recorded.positions.tolist()
    assert [c.clock.sec * 10**9 + c.clock.nanosec for c in clocks] == [
        round(t * 1e9) for t in recorded.t
    ]
    assert list(late[0].red_times)[:2] == [7.0, 15.0]


@pytest.mark.parametrize('command', [['bag', 'play'], ['replay']])
def test_replay_refuses_a_missing_bag(tmp_path, command):
    result = subprocess.run(
        [sys.executable, '-m', 'rlgl_world.cli', *command, str(tmp_path / 'nothing')],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert str(tmp_path / 'nothing') in result.stderr
    assert 'Traceback' not in result.stderr


def test_replay_refuses_a_file_that_is_not_a_bag(tmp_path):
    fake = tmp_path / 'game.mcap'
    fake.write_bytes(b'not an mcap file at all')
    result = subprocess.run(
        [sys.executable, '-m', 'rlgl_world.cli', 'bag', 'play', str(fake)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert f'{fake}: not an MCAP file' in result.stderr
    assert 'Traceback' not in result.stderr


def test_a_wait_of_any_length_hears_a_stop_at_once():
    """--rate 1e-300 once made the wait between two messages overflow time.sleep, and a slow
    rate's gap of hours kept Ctrl-C waiting for it."""
    import signal
    import threading
    import time

    from rlgl_world.ros.launcher import StopRequested, StopSignals
    from rlgl_world.ros.replay import _wait_until

    with StopSignals.installed():
        threading.Timer(0.3, signal.raise_signal, (signal.SIGINT,)).start()
        start = time.monotonic()
        with pytest.raises(StopRequested):
            _wait_until(float('inf'))
        assert time.monotonic() - start < 2.0


def test_replay_refuses_a_bag_of_other_message_definitions(tmp_path, capsys):
    """A bag recorded before Command.act_time was replayed as it was: ROS readers (echo, a
    player) read its bytes as the fields of the installed Command."""
    from rlgl_doll import topics
    from rlgl_doll.qos import qos
    from rlgl_world.cli.bag import play_main
    from rlgl_world.offline import bag_types
    from rlgl_world.offline.bag_file import BagFile, ConnectionSpec
    from rlgl_world.ros.recorder import qos_to_rosbags

    command = 'rlgl_msgs/msg/Command'
    installed = bag_types.jazzy_typestore().generate_msgdef(command, ros_version=2)[0]
    older = '\n'.join(line for line in installed.split('\n') if 'act_time' not in line)
    assert older != installed
    topic = topics.command_topic(1)
    spec = ConnectionSpec(
        topic.name,
        command,
        older,
        bag_types.typestore_from_definitions({command: older}).hash_rihs01(command),
        qos_to_rosbags(qos(topic)),
    )
    bag = BagFile(tmp_path / 'old', [spec])
    bag.write(0, 0, b'\x00\x01\x00\x00' + bytes(200))
    bag.close()
    assert play_main([str(tmp_path / 'old'), '--delay', '0']) == 2
    err = capsys.readouterr().err
    assert f'recorded with other definitions of {command} than the installed ones' in err


def play(bag, *args, **kwargs):
    return subprocess.Popen(
        [sys.executable, '-m', 'rlgl_world.cli', 'bag', 'play', str(bag), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def test_a_bag_play_and_a_game_do_not_share_a_domain_on_one_host(small_bag, tmp_path):
    """The recorded /clock and light would drive a game's doll and players (and go into its
    bag): whichever comes second on the host's ROS domain is refused, naming the first."""
    import os
    import signal
    import time

    from rlgl_world.ros.launcher import domain_lock

    domain = os.environ.get('ROS_DOMAIN_ID', '0')
    with domain_lock('a game'):  # as a game holds it
        refused = play(small_bag, '--delay', '0')
        _, stderr = refused.communicate(timeout=60)
    assert refused.returncode == 1, stderr
    assert f'a game (pid {os.getpid()}) is running on ROS_DOMAIN_ID={domain}' in stderr
    assert 'Traceback' not in stderr

    player = play(small_bag, '--delay', '60')  # holds the domain for a minute before playing
    try:
        deadline = time.monotonic() + 30
        while f'(pid {player.pid})' not in domain_lock_holder(domain):
            assert time.monotonic() < deadline and player.poll() is None, 'no lock taken'
            time.sleep(0.1)
        game = subprocess.run(
            [
                sys.executable,
                '-m',
                'rlgl_world.cli',
                'run',
                '--robots',
                '2',
                '--no-progress',
                '--out',
                str(tmp_path / 'game'),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        player.send_signal(signal.SIGINT)
        player.communicate(timeout=60)
    assert game.returncode == 1, game.stderr
    assert f'a bag play (pid {player.pid}) is running on ROS_DOMAIN_ID={domain}' in game.stderr
    assert not (tmp_path / 'game').exists()
    assert player.returncode == 130


def domain_lock_holder(domain) -> str:
    from rlgl_world.ros.launcher import domain_lock_path

    path = domain_lock_path(domain)
    return path.read_text() if path.exists() else ''


def test_a_bag_play_is_refused_where_discovery_finds_a_world(ros, small_bag):
    """A world on the domain that holds no lock of this host (another host's, or one run alone
    with ros2 run) is found by discovery, which can take seconds: after the delay or while the
    bag plays."""
    world = ros.node('another_world')
    world.create_publisher(WorldState, '/world/state', KEEP_ALL)
    refused = play(small_bag, '--delay', '0')  # found while it plays (10 s of game)
    _, stderr = refused.communicate(timeout=60)
    assert refused.returncode == 1, stderr
    assert 'a world is on ROS_DOMAIN_ID=' in stderr
    assert "(1 other publisher(s) of /world/state: a game's or another bag play's)" in stderr


def test_the_lock_names_its_holder_only_if_its_file_says_so_and_that_process_lives():
    """The file is written just after it is locked, can be stale, and may sit in a shared /tmp."""
    import os

    from rlgl_world.ros.launcher import _lock_holder

    me = f'a bag play (pid {os.getpid()})'
    assert _lock_holder(me + '\n') == me
    gone = subprocess.Popen(['true'])
    gone.wait()
    for text in (f'a game (pid {gone.pid})', '', 'rm -rf / \ufffd', 'a game (pid 99999999999999)'):
        assert _lock_holder(text) == 'another game or bag play', text
