"""The Foxglove live view: a client speaking the Foxglove WebSocket protocol
(tests/foxglove_client.py) gets the server info and the advertised channels with their ROS 2
schemas, and decodes the raw CDR it is sent: from the bridge alone, from a running game, from
a replayed bag; the server is gone when the game ends."""

import contextlib
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
from foxglove_client import FoxgloveClient
from process_tree import session_processes
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from rlgl_doll import topics
from rlgl_msgs.msg import Light, WorldState
from rlgl_world.offline.bag_types import jazzy_typestore
from rlgl_world.ros.foxglove_bridge import FoxgloveBridge, live_channels, parse_address

SERVER_LINE = re.compile(r'Foxglove WebSocket server on (ws://127\.0\.0\.1:(\d+))')
LAUNCHED = []


@pytest.fixture(autouse=True)
def no_process_outlives_its_test():
    yield
    while LAUNCHED:
        process = LAUNCHED.pop()
        with contextlib.suppress(ProcessLookupError):  # its whole group: the bag writer too
            os.killpg(process.pid, signal.SIGKILL)
        if process.returncode is None:  # not waited for by its test: reaped, pipes closed
            process.communicate()


def light(state, seconds):
    message = Light(state=state, phase=1, phase_start=seconds, next_change=math.inf)
    message.header.stamp.sec = int(seconds)
    message.header.stamp.nanosec = round((seconds % 1) * 1e9)
    return message


def assert_ended_with_its_server(process):
    """Nothing of an ended command's session is left, so nothing of it listens on a port any
    more. Checked in /proc, not by connecting to the server's port: the suite's other workers
    bind ports of their own, and the kernel may give one the port just freed (a connection was
    reset so once in CI)."""
    assert session_processes(process.pid) == []


def listening_here(port: int) -> bool:
    """Whether a socket of this process listens on TCP port (read from /proc, not by connecting,
    which another process's server could answer on a port the kernel reused)."""
    ours = set()
    for fd in os.listdir('/proc/self/fd'):
        with contextlib.suppress(OSError):  # an fd closed meanwhile
            target = os.readlink(f'/proc/self/fd/{fd}')
            if target.startswith('socket:['):
                ours.add(target[len('socket:[') : -1])
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        with open(table) as rows:
            next(rows)  # the header
            for row in rows:
                local, state, inode = (row.split()[k] for k in (1, 3, 9))
                listens = state == '0A'  # TCP_LISTEN
                if listens and int(local.rsplit(':', 1)[1], 16) == port and inode in ours:
                    return True
    return False


@pytest.fixture
def bridge(caplog):
    """A bridge on a free port; the SDK logs no failed callback (of the listener) meanwhile."""
    channels = live_channels([topics.CLOCK, topics.LIGHT, topics.STATE], jazzy_typestore())
    server = FoxgloveBridge(channels, ('127.0.0.1', 0))
    yield server
    server.close()  # waits for the server's threads: their callbacks have run
    records = caplog.get_records('call') + caplog.get_records('teardown')
    failures = [r.getMessage() for r in records if r.name.startswith('foxglove')]
    assert not failures, failures


def test_a_client_gets_the_channels_with_their_schemas_and_decodes_what_it_is_sent(bridge):
    bridge.log('/doll/light', serialize_message(light(Light.GREEN, 0.0)), 0)
    with FoxgloveClient(bridge.url) as client:
        assert client.read_until(lambda c: c.server_info and len(c.channels) == 3, 10)
        assert client.server_info['name'] == 'rlgl'
        assert 'time' in client.server_info['capabilities']
        for topic, type_name in (
            ('/clock', 'rosgraph_msgs/msg/Clock'),
            ('/doll/light', 'rlgl_msgs/msg/Light'),
            ('/world/state', 'rlgl_msgs/msg/WorldState'),
        ):
            channel = client.channels[topic]
            assert (channel['encoding'], channel['schemaName'], channel['schemaEncoding']) == (
                'cdr',
                type_name,
                'ros2msg',
            )
        assert 'MSG: std_msgs/Header' in client.channels['/doll/light']['schema']

        # Logged before the client came: sent again when it subscribes (a latched topic).
        client.subscribe(['/doll/light', '/world/state'])
        assert client.read_until(lambda c: c.received('/doll/light'), 10)
        ((log_time, payload),) = client.received('/doll/light')
        assert log_time == 0 and client.decode('/doll/light', payload).state == Light.GREEN

        two = [0.0, 0.0]
        state = WorldState(step=150, time=1.5, id=[1, 2], x=[0.5, 1.5], y=[2.0, 3.0], vx=two)
        state.vy, state.status, state.radius = two, [0, 0], [0.3, 0.3]
        state.accel_limit, state.speed_limit = [0.3, 0.3], [1.5, 1.5]
        data = serialize_message(state)
        bridge.log('/world/state', data, 1_500_000_000)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = 1, 500_000_000
        bridge.log('/clock', serialize_message(clock), 1_500_000_000)
        assert client.read_until(lambda c: c.received('/world/state') and c.times, 10)
        ((log_time, payload),) = client.received('/world/state')
        assert payload == data and log_time == 1_500_000_000
        decoded = client.decode('/world/state', payload)
        assert (decoded.step, list(decoded.x), list(decoded.y)) == (150, [0.5, 1.5], [2.0, 3.0])
        assert client.times == [1_500_000_000]  # the server's time is /clock
        assert not client.received('/clock'), 'no message of a channel not subscribed to'


def test_a_late_viewer_gets_the_light_in_force_only(bridge):
    """Depth 1: of two lights logged before it subscribed, a viewer is sent the second."""
    bridge.log('/doll/light', serialize_message(light(Light.GREEN, 0.0)), 0)
    bridge.log('/doll/light', serialize_message(light(Light.RED, 7.0)), 7_000_000_000)
    with FoxgloveClient(bridge.url) as client:
        assert client.read_until(lambda c: '/doll/light' in c.channels, 10)
        client.subscribe(['/doll/light'])
        assert client.read_until(lambda c: c.received('/doll/light'), 10)
        client.read_until(lambda c: False, 0.5)  # nothing more comes
        ((log_time, payload),) = client.received('/doll/light')
        assert log_time == 7_000_000_000
        assert client.decode('/doll/light', payload).state == Light.RED


def test_after_close_the_port_is_free_and_clients_are_disconnected(bridge):
    with FoxgloveClient(bridge.url) as client:
        assert client.read_until(lambda c: c.server_info, 10)
        port = bridge.port
        assert listening_here(port)
        bridge.close()
        bridge.close()  # idempotent
        assert not client.read_until(lambda c: False, 5) and client.closed
    assert not listening_here(port)
    bridge.log('/doll/light', serialize_message(light(Light.GREEN, 0.0)), 0)  # ignored, no error


def test_a_busy_port_is_refused_by_name():
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(OSError, match=f'Foxglove server on 127.0.0.1:{port}'):
            FoxgloveBridge([], ('127.0.0.1', port))


@pytest.mark.parametrize(
    'text, address',
    [
        ('127.0.0.1:8765', ('127.0.0.1', 8765)),
        ('9000', ('127.0.0.1', 9000)),
        ('localhost:0', ('localhost', 0)),
        ('[::1]:8765', ('::1', 8765)),
    ],
)
def test_addresses(text, address):
    assert parse_address(text) == address


@pytest.mark.parametrize('text', ['127.0.0.1:', '127.0.0.1:70000', 'bags/game', 'a b:1', ':-1'])
def test_bad_addresses_are_named(text):
    with pytest.raises(ValueError, match=re.escape(repr(text))):
        parse_address(text)


# ---------------------------------------------------------------- through the commands
def start(args):
    """A command of rlgl_world.cli, its Foxglove server on a free port: (process, url, port)."""
    process = subprocess.Popen(
        [sys.executable, '-m', 'rlgl_world.cli', *args, '--foxglove', '127.0.0.1:0'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its session: what it leaves behind is found by session id
    )
    LAUNCHED.append(process)
    lines, found = [], []

    def read_stderr():
        for line in process.stderr:
            lines.append(line)
            match = SERVER_LINE.search(line)
            if match and not found:
                found.append((match.group(1), int(match.group(2))))

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    deadline = time.monotonic() + 60
    while not found:
        assert process.poll() is None and time.monotonic() < deadline, ''.join(lines)
        time.sleep(0.05)
    assert process.pid in session_processes(process.pid)  # what assert_ended_with_its_server reads
    process.stderr_lines, process.stderr_reader = lines, reader
    return process, *found[0]


def finish(process, timeout=120):
    stdout, _ = process.communicate(timeout=timeout)
    process.stderr_reader.join(timeout=10)
    assert process.returncode == 0, ''.join(process.stderr_lines)
    return stdout


def test_a_running_game_is_served_live_and_the_server_ends_with_it(tmp_path):
    process, url, port = start(
        [
            'run',
            '--robots',
            '3',
            '--duration',
            '6',
            '--realtime',
            '2',
            '--no-progress',
            '--out',
            str(tmp_path / 'bag'),
        ]
    )
    with FoxgloveClient(url) as client:
        assert client.read_until(lambda c: c.server_info and '/world/markers' in c.channels, 30)
        advertised = set(client.channels)
        expected = {t.name for t in topics.game_topics([1, 2, 3])}
        assert advertised == expected
        # Subscribe once the game is under way (server time past 1 s): the light of t = 0 must
        # still come, sent again for the late subscription.
        assert client.read_until(lambda c: c.times and c.times[-1] >= 1_000_000_000, 60)
        client.subscribe(['/doll/light', '/world/markers'])
        assert client.read_until(
            lambda c: c.received('/doll/light') and len(c.received('/world/markers')) >= 5, 30
        )
        log_time, payload = client.received('/doll/light')[0]
        first_light = client.decode('/doll/light', payload)
        assert log_time == 0 and (first_light.state, first_light.phase) == (Light.GREEN, 1)
        stamps = []
        for log_time, payload in client.received('/world/markers'):
            markers = client.decode('/world/markers', payload).markers
            robots = [m for m in markers if m.ns == 'robots']
            assert len(robots) == 3 and {m.header.frame_id for m in markers} == {'map'}
            stamps.append(log_time)
        assert stamps == sorted(stamps) and stamps[0] >= 1_000_000_000
        assert client.times == sorted(client.times)
        # The game ends: the server with it.
        assert not client.read_until(lambda c: False, 60) and client.closed
    stdout = finish(process)
    assert 'game over at t = 6.00 s' in stdout
    assert_ended_with_its_server(process)


def test_a_replayed_bag_is_served(tmp_path):
    out = tmp_path / 'bag'
    game = subprocess.run(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'run',
            '--robots',
            '2',
            '--duration',
            '3',
            '--no-progress',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert game.returncode == 0, game.stderr
    process, url, port = start(['bag', 'play', str(out), '--rate', '2', '--delay', '1'])
    with FoxgloveClient(url) as client:
        assert client.read_until(lambda c: '/world/stats' in c.channels, 30)
        assert client.channels['/world/stats']['schemaName'] == 'rlgl_msgs/msg/GameStats'
        client.subscribe(['/doll/light', '/world/stats'])
        assert client.read_until(lambda c: len(c.received('/world/stats')) >= 20, 30)
        assert client.decode('/doll/light', client.received('/doll/light')[0][1]).state == 1
        stats = [client.decode('/world/stats', p) for _, p in client.received('/world/stats')]
        assert [s.step for s in stats] == list(range(stats[0].step, stats[0].step + len(stats)))
        assert all(s.playing == 2 and math.isfinite(s.min_h2) for s in stats)
    assert 'replayed' in finish(process)
    assert_ended_with_its_server(process)


def test_a_busy_port_refuses_the_game_before_anything_is_recorded(tmp_path):
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        result = subprocess.run(
            [
                sys.executable,
                '-m',
                'rlgl_world.cli',
                'run',
                '--robots',
                '2',
                '--out',
                str(tmp_path / 'bag'),
                '--foxglove',
                f'127.0.0.1:{port}',
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert result.returncode == 2
    assert f'Foxglove server on 127.0.0.1:{port}' in result.stderr
    assert 'Traceback' not in result.stderr
    assert not (tmp_path / 'bag').exists()


def test_a_bad_address_is_refused_by_name(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'run',
            '--out',
            str(tmp_path / 'bag'),
            '--foxglove',
            'bags/game',
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "--foxglove 'bags/game'" in result.stderr
    assert not (tmp_path / 'bag').exists()
