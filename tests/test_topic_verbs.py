"""The ros2-style verbs of an install without ros2cli: `./rlgl topic list|echo|hz` against a
running game, bad input."""

import re
import subprocess
import sys
import time

import pytest
import yaml

from rlgl_doll import topics
from rlgl_doll.schedule import Schedule

CLI = [sys.executable, '-m', 'rlgl_world.cli']


def cli(*args, timeout=60):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='module')
def running_game(tmp_path_factory):
    """A 3-robot game paced at real time, playing for the module's tests (about 40 s)."""
    out = tmp_path_factory.mktemp('live') / 'bag'
    game = subprocess.Popen(
        [
            *CLI,
            'run',
            '--robots',
            '3',
            '--duration',
            '40',
            '--realtime',
            '1',
            '--no-progress',
            '--out',
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while not any(out.glob('*.mcap')):  # the recorder is up: the game is connecting
        assert game.poll() is None and time.monotonic() < deadline, game.communicate()
        time.sleep(0.1)
    yield game
    game.kill()
    game.communicate()


def test_topic_list_shows_every_game_topic_with_its_type(running_game):
    result = cli('topic', 'list', '-t')
    assert result.returncode == 0, result.stderr
    listed = dict(
        re.match(r'^(\S+) \[(\S+)\]$', line).groups() for line in result.stdout.splitlines()
    )
    for topic in topics.game_topics([1, 2, 3]):
        assert listed.get(topic.name) == topic.type_name, topic.name
    names = cli('topic', 'list').stdout.splitlines()
    assert names == sorted(listed) and not any(n.split('/')[1].startswith('_') for n in names)
    count = cli('topic', 'list', '-c')
    assert int(count.stdout) == len(names)


def test_topic_echo_prints_the_light_in_force(running_game):
    result = cli('topic', 'echo', '/doll/light', '--once', '--timeout', '20')
    assert result.returncode == 0, result.stderr
    document, rest = result.stdout.split('---\n')
    light = yaml.safe_load(document)
    phase = Schedule.paper().phase_at(light['phase_start'])
    assert rest == ''
    assert (light['state'], light['phase']) == (1 if phase.green else 2, phase.k)
    assert light['next_change'] > light['phase_start']


def test_topic_hz_measures_the_states_of_a_real_time_game(running_game):
    """--realtime 1 and 0.01 s steps: /world/state at 100 Hz of the wall clock."""
    result = cli('topic', 'hz', '/world/state', '--count', '3', '--timeout', '20', timeout=90)
    assert result.returncode == 0, result.stderr
    rates = re.findall(
        r'average rate: ([\d.]+)\n'
        r'\tmin: ([\d.]+)s max: ([\d.]+)s std dev: ([\d.]+)s window: (\d+)',
        result.stdout,
    )
    assert len(rates) == 3, result.stdout
    average, shortest, longest, _, window = rates[-1]
    assert 70 < float(average) < 130
    assert float(shortest) <= 1 / float(average) <= float(longest)
    assert int(window) >= 150


@pytest.mark.parametrize('verb', ['echo', 'hz'])
def test_a_topic_nobody_publishes_is_named(verb):
    result = cli('topic', verb, '/nobody/publishes', '--timeout', '0.5')
    assert result.returncode == 1
    assert "topic '/nobody/publishes' not found on the ROS graph within 0.5 s" in result.stderr
    assert 'Traceback' not in result.stderr


@pytest.mark.parametrize(
    'args, message',
    [
        (['topic'], 'no such verb none'),
        (['topic', 'pub'], "no such verb 'pub'"),
        (['topic', 'hz', 'world/state'], "'world/state' must be absolute"),
        (['topic', 'hz', '/world/state', '--window', '0'], '--window 0'),
        (['topic', 'echo', '/doll/light', '--count', '0'], '--count 0'),
        (['topic', 'list', '--spin-time', '-1'], 'argument --spin-time: -1: must be'),
        (['topic', 'echo', '/doll/light', '--timeout', 'nan'], 'argument --timeout: nan'),
        (['topic', 'hz', '/world/state', '--timeout', 'inf'], 'argument --timeout: inf'),
        (['topic', 'hz', '/world/state', '--window', '9' * 20], f'--window {"9" * 20}'),
        (['bag', 'play', 'any', '--delay', 'nan'], 'argument --delay: nan: must be'),
        (['bag', 'play', 'any', '--delay', '1e300'], 'argument --delay: 1e300: must be'),
        (['bag', 'play', 'any', '--rate', 'inf'], 'argument --rate: inf: must be'),
        (['bag', 'play', 'any', '--rate', 'fast'], "argument --rate: 'fast' is not a number"),
        (['bag'], 'no such verb none'),
        (['bag', 'record'], "no such verb 'record'"),
    ],
)
def test_bad_arguments_are_refused_by_name(args, message):
    result = cli(*args)
    assert result.returncode == 2
    assert message in result.stderr
    assert 'Traceback' not in result.stderr


def test_the_rate_is_over_the_last_window_intervals():
    from rlgl_world.ros.hz import RateMeter

    meter = RateMeter(window=4)
    assert meter.rate() is None
    for t in (0.0, 1.0, 1.5, 1.6, 1.7, 1.8):  # the last 4 intervals: 0.5, 0.1, 0.1, 0.1
        meter.add(t)
    rate = meter.rate()
    assert rate.window == 4 and rate.average == pytest.approx(1 / 0.2)
    assert (rate.min, rate.max) == pytest.approx((0.1, 0.5))
    assert rate.std_dev == pytest.approx((0.3**2 + 3 * 0.1**2) ** 0.5 / 2)
