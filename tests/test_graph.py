"""The game through the real node graph (doll, world, players over DDS), recorded to a bag.

Each test runs `./rlgl run` (the launcher) as a user would and checks its bag against the
in-process reference engine of the core.
"""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from game_checks import (
    LIGHT_GREEN,
    LIGHT_RED,
    SHORT_GAME,
    Reference,
    assert_same_game,
    bag_messages,
    game_under_way,
    stamp_ns,
)
from process_tree import alive

from rlgl_doll.schedule import Schedule
from rlgl_world.core.referee import Status, VerdictKind
from rlgl_world.core.scenario_file import load_scenario
from rlgl_world.core.summary import format_summary, summarize
from rlgl_world.offline import recording

LAUNCHED = []


def launch(out, *args, **kwargs):
    process = subprocess.Popen(
        [sys.executable, '-m', 'rlgl_world.cli', 'run', '--no-progress', '--out', str(out), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )
    LAUNCHED.append(process)
    return process


@pytest.fixture(autouse=True)
def no_game_outlives_its_test():
    """A game left running would be heard by the next test's nodes on the same domain."""
    yield
    while LAUNCHED:
        process = LAUNCHED.pop()
        if process.poll() is None:
            process.kill()
            process.communicate()


def play(out, *args, timeout=300):
    process = launch(out, *args)
    stdout, stderr = process.communicate(timeout=timeout)
    assert process.returncode == 0, f'launcher failed:\n{stdout}\n{stderr}'
    return stdout


@pytest.fixture(scope='module')
def reference():
    return Reference(load_scenario(str(SHORT_GAME)))


@pytest.fixture(scope='module')
def short_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('graph') / 'bag'
    stdout = play(out, '--scenario', str(SHORT_GAME))
    return out, stdout


def test_node_graph_game_equals_the_in_process_reference(short_bag, reference):
    out, stdout = short_bag
    assert_same_game(out, reference)
    rec = recording.load(out)
    kinds = {v.kind for v in rec.verdicts}
    assert kinds == {1, 2}, 'the short game must eliminate and finish robots'
    assert (rec.qp_status == 2).any(), 'the short game must contain infeasible QPs'
    assert 'eliminated (1): 7 at 7.00 s' in stdout


def test_node_graph_over_three_processes_equals_the_reference(tmp_path, reference):
    """The launcher's process and two workers, each with its share of the players."""
    out = tmp_path / 'bag'
    play(out, '--scenario', str(SHORT_GAME), '--processes', '3')
    assert_same_game(out, reference)


def test_paper_game_opening_through_the_graph_equals_the_reference(tmp_path):
    """The paper's 22 robots for 5 s: the crowd at the start, every field."""
    out = tmp_path / 'bag'
    play(out, '--duration', '5')
    assert_same_game(out, Reference(load_scenario(duration=5.0)))


def test_a_braking_game_through_the_graph_equals_the_reference(tmp_path):
    """--barrier braking reaches every player through the launcher's parameters: the short game's
    first 8 s in the braking family, every field equal to the in-process game's."""
    out = tmp_path / 'bag'
    stdout = play(out, '--scenario', str(SHORT_GAME), '--barrier', 'braking', '--duration', '8')
    ref = Reference(load_scenario(str(SHORT_GAME), duration=8.0, barrier='braking'))
    assert_same_game(out, ref)
    assert recording.load(out).scenario.barrier == 'braking'
    assert 'barriers: braking family' in stdout


def test_every_command_acted_on_the_light_the_doll_published_for_its_time(short_bag, reference):
    rec = recording.load(short_bag[0])
    schedule = Schedule.paper()
    assert [(m['phase'], m['state']) for m in rec.lights] == lights_in_force(reference.t)
    for s, t in enumerate(rec.t[:-1]):
        published = recording.light_at(rec, t)
        phase = schedule.phase_at(t)
        assert (published['phase'], published['state']) == (
            phase.k,
            LIGHT_GREEN if phase.green else LIGHT_RED,
        )
        answered = rec.qp_status[s] >= 0
        assert (rec.light[s][answered] == published['state']).all()
        assert (rec.phase[s][answered] == published['phase']).all()


def test_bag_topics_and_counts_with_rosbags(short_bag, reference):
    from rosbags.highlevel import AnyReader

    from rlgl_world.offline.bag_types import typestore_from_bag

    out, _ = short_bag
    states = reference.n_steps + 1
    with AnyReader([out], default_typestore=typestore_from_bag(out)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        stamps = [
            ts
            for c, ts, _ in reader.messages(
                connections=[c for c in reader.connections if c.topic == '/world/state']
            )
        ]
    assert stamps == [round(s * 0.01 * 1e9) for s in range(states)]
    assert counts == expected_counts(reference)


def lights_in_force(times):
    """(phase, Light.state) of every light in force at some state's time, in order (the final
    state's included: a phase may begin exactly at the game's end)."""
    schedule = Schedule.paper()
    lights = []
    for t in times:
        phase = schedule.phase_at(t)
        light = (phase.k, LIGHT_GREEN if phase.green else LIGHT_RED)
        if not lights or lights[-1] != light:
            lights.append(light)
    return lights


def expected_counts(ref):
    live_states = (ref.status[:-1] != Status.ELIMINATED).sum(axis=0)  # answered states per robot
    counts = {
        '/clock': ref.n_steps + 1,
        '/world/state': ref.n_steps + 1,
        '/doll/schedule': 1,
        '/world/scenario': 1,
        '/doll/light': len(lights_in_force(ref.t)),
        '/world/verdicts': len(ref.verdicts),
        '/world/markers': len(range(0, ref.n_steps + 1, 10)) + (ref.n_steps % 10 != 0),
        '/world/stats': ref.n_steps + 1,
    }
    counts.update({f'/player_{rid:02d}/cmd': int(n) for rid, n in zip(ref.ids, live_states)})
    return counts


def test_stats_are_the_minima_of_what_the_players_reported(short_bag):
    """/world/stats, one per state: every min equals the smallest value the players' commands
    reported for that state (the players' own code computed those), the counts the states'."""
    out, _ = short_bag
    rec = recording.load(out)
    stats = bag_messages(out, lambda topic: topic == '/world/stats')['/world/stats']
    assert [s.step for s in stats] == list(rec.steps)
    assert {s.game_id for s in stats} == {
        m.game_id for m in bag_messages(out, lambda t: t == '/world/state')['/world/state']
    }
    checked = 0
    for s, stat in enumerate(stats):
        assert stamp_ns(stat.header.stamp) == round(rec.t[s] * 1e9)
        status = rec.status[s]
        assert (stat.playing, stat.eliminated, stat.finished) == tuple(
            int((status == kind).sum())
            for kind in (Status.PLAYING, Status.ELIMINATED, Status.FINISHED)
        )
        live = status != Status.ELIMINATED
        if s == len(stats) - 1 or not (rec.qp_status[s][live] >= 0).all():
            continue  # the final state is not answered
        h = rec.h[s][live]  # H_FIELDS: h1_x, h1_y, h2_min, h3_x, h3_y, h4_min
        assert stat.min_h1 == h[:, 0:2].min()
        assert stat.min_h2 == h[:, 2].min()
        assert stat.min_h3 == h[:, 3:5].min()
        assert stat.min_h4 == h[:, 5].min()
        checked += 1
    assert checked == len(stats) - 1
    assert any(math.isfinite(stat.min_h4) for stat in stats), 'the short game eliminates a robot'


def test_bag_read_independently_with_mcap(short_bag, reference):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, _ = short_bag
    counts, last_state = {}, None
    with open(next(out.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == '/world/state':
                last_state = decoded
            assert schema.encoding == 'ros2msg'
    assert counts == expected_counts(reference)
    final = np.column_stack((last_state.x, last_state.y))
    np.testing.assert_array_equal(final, reference.positions[-1])
    assert last_state.game_over


def test_metadata_is_rosbag2_version_9_mcap_with_offered_qos(short_bag):
    import yaml

    info = yaml.safe_load((short_bag[0] / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information'
    ]
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    qos = {
        t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
        for t in info['topics_with_message_count']
    }
    assert qos['/doll/light'][0]['durability'] == 'transient_local'
    assert qos['/world/verdicts'][0]['durability'] == 'transient_local'
    assert qos['/world/state'][0]['durability'] == 'volatile'
    assert qos['/world/state'][0]['reliability'] == 'reliable'


def test_ctrl_c_ends_the_game_with_the_bag_closed(tmp_path):
    out = tmp_path / 'bag'
    # slow pacing: the world spends most of each step waiting to release the next state
    process = launch(out, '--robots', '6', '--realtime', '0.5')
    deadline = time.monotonic() + 60
    while not game_under_way(out):
        assert time.monotonic() < deadline and process.poll() is None, 'the game did not start'
        time.sleep(0.2)
    time.sleep(1.0)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    rec = recording.load(out)
    assert rec.complete, 'metadata.yaml must be written when the game is interrupted'
    assert 0 < rec.t[-1] < 80
    # stopped while pacing, the world has stepped past its last state: the report says where
    # the bag ends
    assert f'INTERRUPTED at t = {rec.t[-1]:.2f} s' in stdout, stdout


def worker_pids(launcher):
    found = subprocess.run(
        ['pgrep', '-P', str(launcher.pid), '-f', 'rlgl_world.ros.worker'],
        capture_output=True,
        text=True,
    )
    return [int(p) for p in found.stdout.split()]


#: Far longer than any of these games takes: a fault that waited for it would show.
LONG_STEP_TIMEOUT = 120.0


def can_be_pid_1() -> bool:
    probe = ['unshare', '--pid', '--fork', '--mount-proc', 'true']
    return subprocess.run(probe, capture_output=True, timeout=30).returncode == 0


@pytest.mark.skipif(not can_be_pid_1(), reason='needs unshare --pid (root or CAP_SYS_ADMIN)')
def test_a_launcher_that_is_pid_1_keeps_its_workers(tmp_path):
    """In a container the launcher is pid 1 (./rlgl execs python): its workers took a parent
    of pid 1 for a launcher gone and exited, so no game of two processes could start."""
    result = subprocess.run(
        ['unshare', '--pid', '--fork', '--mount-proc', sys.executable, '-m', 'rlgl_world.cli']
        + ['run', '--robots', '2', '--duration', '1', '--processes', '2', '--no-progress']
        + ['--out', str(tmp_path / 'bag')],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert 'game over at t = 1.00 s' in result.stdout


@pytest.mark.parametrize('signum', [signal.SIGKILL, signal.SIGTERM], ids=lambda s: s.name)
def test_a_killed_worker_has_its_robots_faulted_at_once_naming_the_signal(tmp_path, signum):
    """Kill the process holding half the players: the launcher sees it end and the world faults
    its robots at once, not after the step timeout; the others play on to the end. A SIGTERM
    the worker handles (a clean stop) is named as well as a SIGKILL it cannot."""
    out = tmp_path / 'bag'
    process = launch(
        out,
        *('--robots', '4', '--duration', '6', '--processes', '2', '--realtime', '4'),
        *('--step-timeout', str(LONG_STEP_TIMEOUT)),
    )
    deadline = time.monotonic() + 60
    workers = []
    while not (workers and game_under_way(out)):
        assert time.monotonic() < deadline and process.poll() is None, 'the game did not start'
        workers = worker_pids(process)
        time.sleep(0.2)
    time.sleep(0.5)
    os.kill(workers[0], signum)
    killed_at = time.monotonic()
    stdout, stderr = process.communicate(timeout=LONG_STEP_TIMEOUT + 60)
    assert process.returncode == 0, stderr
    assert time.monotonic() - killed_at < LONG_STEP_TIMEOUT / 2, 'the world waited for them'
    rec = recording.load(out)
    assert rec.complete
    faults = rec.verdicts_of(VerdictKind.FAULT)
    assert sorted(v.robot_id for v in faults) == [2, 4]  # the worker's players (ids[1::2])
    cause = f'player process {workers[0]} killed by {signum.name}'
    assert {v.reason for v in faults} == {f'{cause}: maximum braking from now on'}
    assert f'rlgl: {cause} mid-game: its robots [2, 4] faulted' in stderr
    assert math.isclose(rec.t[-1], 6.0)
    assert (rec.status[-1][[0, 2]] != Status.FAULT).all(), 'the others play on'
    assert 'faults (2)' in stdout


#: Imported first by every Python process of a game given its folder on PYTHONPATH (the launcher
#: and its workers): robot 2's controller raises from t = 1 s on.
FAILING_PLAYER = """
import importlib.abc, importlib.util, sys


class FailingPlayer(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != 'rlgl_player.controller':
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        load = spec.loader.exec_module

        def exec_module(module):
            load(module)
            act = module.Player.act

            def act_failing_for_robot_2(self, t, crowd, i):
                if self.params.robot_id == 2 and t >= 1.0:
                    raise ZeroDivisionError('robot 2 divided by zero')
                return act(self, t, crowd, i)

            module.Player.act = act_failing_for_robot_2

        spec.loader.exec_module = exec_module
        return spec


sys.meta_path.insert(0, FailingPlayer())
"""


#: As FAILING_PLAYER: robot 2's act at t = 1 s takes 2 s, once; it then answers late.
SLOW_PLAYER = FAILING_PLAYER.replace('FailingPlayer', 'SlowPlayer').replace(
    """            def act_failing_for_robot_2(self, t, crowd, i):
                if self.params.robot_id == 2 and t >= 1.0:
                    raise ZeroDivisionError('robot 2 divided by zero')
                return act(self, t, crowd, i)

            module.Player.act = act_failing_for_robot_2
""",
    """            def act_slowly_once_for_robot_2(self, t, crowd, i):
                if self.params.robot_id == 2 and abs(t - 1.0) < 1e-9:
                    import time
                    time.sleep(2.0)
                return act(self, t, crowd, i)

            module.Player.act = act_slowly_once_for_robot_2
""",
)


def test_a_command_too_late_is_recorded_and_analysed_as_not_taken(tmp_path):
    """The world faults a robot whose command is late and brakes it itself; the command, when it
    comes, is in the bag (all that was sent is), but ./rlgl analyze once took it for the one
    applied: its u and QP status at that step, and a summary other than the game's own."""
    assert SLOW_PLAYER != FAILING_PLAYER and 'time.sleep(2.0)' in SLOW_PLAYER
    (tmp_path / 'site').mkdir()
    (tmp_path / 'site' / 'sitecustomize.py').write_text(SLOW_PLAYER)
    env = {**os.environ, 'PYTHONPATH': f'{tmp_path / "site"}:{os.environ["PYTHONPATH"]}'}
    out = tmp_path / 'bag'
    process = launch(
        out,
        *('--robots', '4', '--duration', '4', '--processes', '2', '--step-timeout', '0.5'),
        *('--realtime', '1'),  # the game goes on while the late command is on its way
        env=env,
    )
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr
    rec = recording.load(out)
    faulted = {v.robot_id: v for v in rec.verdicts_of(VerdictKind.FAULT)}
    assert faulted[2].step == 100 and 'no command in 0.5 s' in faulted[2].reason
    from rlgl_world.offline.bag_types import iter_raw_messages

    late = [m for m in iter_raw_messages(out) if m.topic == '/player_02/cmd']
    assert len(late) == 101, 'the late command for step 100 is recorded, and no other after'
    k, i = list(rec.steps).index(100), list(rec.ids).index(2)
    assert rec.qp_status[k, i] == -1 and np.isnan(rec.u[k, i]).all()
    assert game_lines(stdout) == game_lines(format_summary(summarize(rec)))


@pytest.mark.parametrize('processes', [1, 2], ids=['in-process', 'in-a-worker'])
def test_a_player_that_raises_is_faulted_at_once_with_the_message(tmp_path, processes):
    """A player whose step raises reports the exception's message and acts no more; the world
    faults its robot at that very step, the others play on. In-process, an exception left to
    the executor would stop the whole game; in a worker, every player of that process."""
    (tmp_path / 'site').mkdir()
    (tmp_path / 'site' / 'sitecustomize.py').write_text(FAILING_PLAYER)
    env = {**os.environ, 'PYTHONPATH': f'{tmp_path / "site"}:{os.environ["PYTHONPATH"]}'}
    out = tmp_path / 'bag'
    started = time.monotonic()
    process = launch(
        out,
        *('--robots', '4', '--duration', '3', '--processes', str(processes)),
        *('--step-timeout', str(LONG_STEP_TIMEOUT)),
        env=env,
    )
    stdout, stderr = process.communicate(timeout=LONG_STEP_TIMEOUT + 60)
    assert process.returncode == 0, stderr
    assert time.monotonic() - started < LONG_STEP_TIMEOUT / 2, 'the world waited for it'
    rec = recording.load(out)
    assert rec.complete and math.isclose(rec.t[-1], 3.0)
    faults = rec.verdicts_of(VerdictKind.FAULT)
    reason = 'player raised ZeroDivisionError: robot 2 divided by zero'
    assert [(v.robot_id, v.step) for v in faults] == [(2, 100)]  # the step that raised
    assert faults[0].reason == f'{reason}: maximum braking from now on'
    assert f'[world]: robot 2: {reason}: fault policy from now on' in stderr
    assert 'faults (1)' in stdout


@pytest.mark.parametrize(
    'args, message',
    [
        (['--robots', '0'], 'n_robots'),
        (['--processes', '0'], '--processes 0'),
        (['--realtime', '-1'], 'argument --realtime: -1: must be'),
        (['--realtime', 'nan'], 'argument --realtime: nan'),  # once: no pacing, silently
        (['--step-timeout', 'nan'], 'argument --step-timeout: nan'),  # once: never fired
        (['--step-timeout', '0'], 'argument --step-timeout: 0: must be a finite number > 0'),
        (['--join-timeout', 'inf'], 'argument --join-timeout: inf'),
        (['--scenario', '/nonexistent/game.yaml'], '/nonexistent/game.yaml'),
    ],
)
def test_bad_arguments_are_refused_with_the_value_named(tmp_path, args, message):
    result = subprocess.run(
        [sys.executable, '-m', 'rlgl_world.cli', 'run', '--out', str(tmp_path / 'bag'), *args],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert message in result.stderr
    assert not (tmp_path / 'bag').exists()


def test_an_existing_recording_is_never_overwritten(tmp_path):
    out = tmp_path / 'bag'
    out.mkdir()
    (out / 'metadata.yaml').write_text('precious')
    result = subprocess.run(
        [sys.executable, '-m', 'rlgl_world.cli', 'run', '--robots', '2', '--out', str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert str(out) in result.stderr
    assert (out / 'metadata.yaml').read_text() == 'precious'
    assert list(out.iterdir()) == [out / 'metadata.yaml']


def test_markers_show_walls_finish_line_by_light_and_robots_by_status(short_bag, reference):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    rec = recording.load(short_bag[0])
    colours = []
    with open(next(short_bag[0].glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, _, message, markers in reader.iter_decoded_messages(topics=['/world/markers']):
            by_ns = {}
            for m in markers.markers:
                by_ns.setdefault(m.ns, []).append(m)
            assert len(by_ns['walls']) == 1 and len(by_ns['robots']) == len(reference.ids)
            t = message.log_time * 1e-9
            colours.append((t, by_ns['finish_line'][0].color.g > by_ns['finish_line'][0].color.r))
            s = int(round(t / 0.01))
            eliminated = rec.status[s] == Status.ELIMINATED
            assert [m.type == 1 for m in by_ns['robots']] == list(eliminated)  # CUBE for the dead
    schedule = Schedule.paper()
    assert all(green == schedule.phase_at(t).green for t, green in colours)
    assert {green for _, green in colours} == {True, False}


def game_lines(stdout):
    """The summary lines that describe the game itself (no wall-clock times, not where or how it
    was played)."""
    return [
        line
        for line in stdout.splitlines()
        if not line.startswith(('wall time', 'bag:', 'game:', 'game over at'))
    ]


def test_a_second_game_on_the_same_domain_is_refused(tmp_path, reference):
    """While one game plays, a second one on the same ROS domain and host is refused before it
    creates anything, and the first game ends exactly as it does alone (as the in-process game,
    whose summary is the same line for line: test_analysis)."""
    first = launch(tmp_path / 'first', '--scenario', str(SHORT_GAME), '--realtime', '4')
    deadline = time.monotonic() + 60
    while not any((tmp_path / 'first').glob('*.mcap')):  # the first game has started
        assert time.monotonic() < deadline and first.poll() is None
        time.sleep(0.1)
    second = subprocess.run(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'run',
            '--scenario',
            str(SHORT_GAME),
            '--no-progress',
            '--out',
            str(tmp_path / 'second'),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert first.poll() is None, 'the first game must still be playing'
    stdout, stderr = first.communicate(timeout=120)
    assert first.returncode == 0, stderr
    assert second.returncode == 1, second.stderr
    domain = os.environ.get('ROS_DOMAIN_ID', '0')
    assert f'a game (pid {first.pid}) is running on ROS_DOMAIN_ID={domain}' in second.stderr
    assert not (tmp_path / 'second').exists()
    alone = format_summary(summarize(reference.game))
    assert game_lines(stdout) == game_lines(alone) and len(game_lines(alone)) > 12


def test_worker_processes_end_when_the_launcher_is_killed(tmp_path):
    """An orphaned player process would answer the next game's world on the domain."""
    out = tmp_path / 'bag'
    process = launch(out, '--robots', '4', '--processes', '2', '--realtime', '1')
    deadline = time.monotonic() + 60
    workers = []
    while not workers:
        assert time.monotonic() < deadline and process.poll() is None, 'the game did not start'
        workers = worker_pids(process)
        time.sleep(0.2)
    process.kill()
    process.communicate(timeout=30)
    deadline = time.monotonic() + 20
    while any(alive(pid) for pid in workers):
        assert time.monotonic() < deadline, f'worker processes {workers} outlived their launcher'
        time.sleep(0.2)


def test_players_in_every_process_offer_only_the_game_endpoints(tmp_path):
    """Endpoints a player does not need cost Fast DDS matching at every node made or destroyed:
    a player has no services (neither parameter services nor ~/get_type_description), the world
    keeps rclpy's get_type_description, and a worker's players are made like the launcher's."""
    from rlgl_world.core.scenario import Scenario
    from rlgl_world.ros.launcher import Game

    game = Game(Scenario(n_robots=4, duration=1.0), tmp_path / 'bag', 2, 0.0, 10.0, tmp_path)
    try:
        game.connect()
        probe = game.recorder_node
        in_worker = {rid for ids in game.workers.values() for rid in ids}
        assert in_worker and in_worker < {1, 2, 3, 4}
        for rid in (1, 2, 3, 4):
            namespace = f'/player_{rid:02d}'
            assert probe.get_service_names_and_types_by_node('player', namespace) == [], rid
            published = probe.get_publisher_names_and_types_by_node('player', namespace)
            assert sorted(name for name, _ in published) == [
                '/parameter_events',
                f'{namespace}/cmd',
                '/rosout',
            ], rid
        world_services = probe.get_service_names_and_types_by_node('world', '/')
        assert '/world/get_type_description' in [name for name, _ in world_services]
    finally:
        game.close()


@pytest.mark.parametrize('ended_by', ['a stop', 'a failed recording'])
def test_a_game_stopped_while_pacing_publishes_the_state_it_holds(tmp_path, monkeypatch, ended_by):
    """Stopped (Ctrl-C, a disk full) in the wait before a step's release, the world has stepped
    and sent that step's verdicts: the state is published then, and the bag ends with it."""
    from rlgl_world.core.scenario import Scenario
    from rlgl_world.ros import launcher
    from rlgl_world.ros.recorder import RecordingFailed

    game = launcher.Game(
        Scenario(n_robots=2, duration=5.0), tmp_path / 'bag', 1, 0.5, 10.0, tmp_path
    )
    try:
        game.connect()

        error = (
            launcher.StopRequested('SIGINT') if ended_by == 'a stop' else RecordingFailed('full')
        )

        def end_in_the_wait():
            if game.world.world.step_index >= 5 and game.world._release_at is not None:
                raise error

        if ended_by == 'a stop':
            monkeypatch.setattr(launcher.StopSignals, 'check', end_in_the_wait)
        else:
            monkeypatch.setattr(game.recorder, 'check', end_in_the_wait)
        with pytest.raises(type(error)):
            game.play()
        held = game.world.world.step_index
        assert game.world.last_published == (held, game.world.world.t)
    finally:
        game.close()
    rec = recording.load(tmp_path / 'bag')
    assert rec.steps[-1] == held


def test_a_worker_that_cannot_be_started_ends_those_started_before(tmp_path, monkeypatch):
    """The workers were kept all at once, so a fork refused for the second left the first
    outside the game's reach: it played on, unseen, for the rest of the launcher's life."""
    from rlgl_world.core.scenario import Scenario
    from rlgl_world.ros import launcher

    started, real_popen = [], subprocess.Popen

    def popen(command, *args, **kwargs):
        if 'rlgl_world.ros.worker' not in command:  # the bag's writer
            return real_popen(command, *args, **kwargs)
        if started:
            raise OSError(11, 'Resource temporarily unavailable')
        started.append(real_popen(command, *args, **kwargs))
        return started[-1]

    monkeypatch.setattr(launcher.subprocess, 'Popen', popen)
    with pytest.raises(OSError, match='Resource temporarily unavailable'):
        launcher.Game(Scenario(n_robots=3, duration=1.0), tmp_path / 'bag', 3, 0.0, 10.0, tmp_path)
    [first] = started
    assert first.poll() is not None, 'the first worker must be ended and reaped'


def test_a_game_gets_more_time_to_connect_the_more_robots_it_has():
    """play_game once passed the base CONNECT_TIMEOUT (60 s) to every game, so a graph of 456
    robots had no more time to discover itself than one of 2; and a game with remote players
    got the join timeout alone (120 s where 456 robots need 288)."""
    from rlgl_world.ros.launcher import CONNECT_TIMEOUT, JOIN_TIMEOUT, connect_timeouts

    assert connect_timeouts(2, False, JOIN_TIMEOUT) == (CONNECT_TIMEOUT + 1.0, 0.0)
    assert connect_timeouts(456, False, JOIN_TIMEOUT) == (CONNECT_TIMEOUT + 228.0, 0.0)
    assert connect_timeouts(456, True, 30.0) == (CONNECT_TIMEOUT + 228.0, 30.0)
    assert connect_timeouts(2, True, 600.0) == (600.0, 600.0)
