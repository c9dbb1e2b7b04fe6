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
from pathlib import Path

import numpy as np
import pytest
from rlgl_doll.schedule import Schedule
from rlgl_world import recording
from rlgl_world.engine import run_game
from rlgl_world.scenario import load_scenario
from rlgl_world.referee import ELIMINATED

SHORT_GAME = Path(__file__).parent / 'data' / 'short_game.yaml'
LIGHT_GREEN, LIGHT_RED = 1, 2


LAUNCHED = []


def launch(out, *args, **kwargs):
    process = subprocess.Popen([sys.executable, '-m', 'rlgl_world.launcher', '--no-progress', '--out', str(out),
                                *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)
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
    return run_game(load_scenario(str(SHORT_GAME)))


@pytest.fixture(scope='module')
def short_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('graph') / 'bag'
    stdout = play(out, '--scenario', str(SHORT_GAME))
    return out, stdout


def assert_same_game(rec, ref):
    """Every robot's state at every step, the verdicts and the applied inputs, exactly."""
    assert rec.complete
    assert list(rec.steps) == list(range(ref.n_steps + 1))
    assert list(rec.ids) == list(ref.ids)
    np.testing.assert_array_equal(rec.positions, ref.positions)  # bit for bit: float64 crosses CDR exactly
    np.testing.assert_array_equal(rec.velocities, ref.velocities)
    assert (rec.status == ref.status).all()
    assert [(v['step'], v['id'], v['kind']) for v in rec.verdicts] == \
        sorted((v.step, v.robot_id, v.kind) for v in ref.verdicts)
    acted = ref.qp_status >= 0
    assert (rec.qp_status[:-1] == ref.qp_status).all()
    np.testing.assert_array_equal(rec.u[:-1][acted], ref.u[acted])


def test_node_graph_game_equals_the_in_process_reference(short_bag, reference):
    out, stdout = short_bag
    rec = recording.load(out)
    assert_same_game(rec, reference)
    kinds = {v['kind'] for v in rec.verdicts}
    assert kinds == {1, 2}, 'the short game must eliminate and finish robots'
    assert (rec.qp_status == 2).any(), 'the short game must contain infeasible QPs'
    assert 'eliminated (1): 7 at 7.00 s' in stdout


def test_node_graph_over_two_processes_equals_the_reference(tmp_path, reference):
    out = tmp_path / 'bag'
    play(out, '--scenario', str(SHORT_GAME), '--processes', '2')
    assert_same_game(recording.load(out), reference)


def test_every_command_acted_on_the_light_the_doll_published_for_its_time(short_bag, reference):
    rec = recording.load(short_bag[0])
    schedule = Schedule.paper()
    assert [(m['phase'], m['state']) for m in rec.lights] == [(1, 1), (1, 2), (2, 1), (2, 2), (3, 1), (3, 2)]
    for s, t in enumerate(rec.t[:-1]):
        published = recording.light_at(rec, t)
        phase = schedule.phase_at(t)
        assert (published['phase'], published['state']) == (phase.k, LIGHT_GREEN if phase.green else LIGHT_RED)
        answered = rec.qp_status[s] >= 0
        assert (rec.light[s][answered] == published['state']).all()
        assert (rec.phase[s][answered] == published['phase']).all()


def test_bag_topics_and_counts_with_rosbags(short_bag, reference):
    from rosbags.highlevel import AnyReader
    from rlgl_world.bag_types import typestore_from_bag

    out, _ = short_bag
    states = reference.n_steps + 1
    with AnyReader([out], default_typestore=typestore_from_bag(out)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        stamps = [ts for c, ts, _ in reader.messages(connections=[c for c in reader.connections
                                                                  if c.topic == '/world/state'])]
    assert stamps == [round(s * 0.01 * 1e9) for s in range(states)]
    assert counts == expected_counts(reference)


def expected_counts(ref):
    live_states = (ref.status[:-1] != ELIMINATED).sum(axis=0)  # answered states per robot
    counts = {'/clock': ref.n_steps + 1, '/world/state': ref.n_steps + 1, '/doll/schedule': 1,
              '/world/scenario': 1, '/doll/light': 6, '/world/verdicts': len(ref.verdicts),
              '/world/markers': len(range(0, ref.n_steps + 1, 10)) + (ref.n_steps % 10 != 0)}
    counts.update({f'/player_{rid:02d}/cmd': int(n) for rid, n in zip(ref.ids, live_states)})
    return counts


def test_bag_read_independently_with_mcap(short_bag, reference):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, _ = short_bag
    counts, last_state = {}, None
    with open(next(out.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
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
    info = yaml.safe_load((short_bag[0] / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles'] for t in info['topics_with_message_count']}
    assert qos['/doll/light'][0]['durability'] == 'transient_local'
    assert qos['/world/verdicts'][0]['durability'] == 'transient_local'
    assert qos['/world/state'][0]['durability'] == 'volatile'
    assert qos['/world/state'][0]['reliability'] == 'reliable'


def test_ctrl_c_ends_the_game_with_the_bag_closed(tmp_path):
    out = tmp_path / 'bag'
    process = launch(out, '--robots', '6', '--realtime', '4')
    deadline = time.monotonic() + 60
    while not any(out.glob('*.mcap')) or next(out.glob('*.mcap')).stat().st_size < 10_000:
        assert time.monotonic() < deadline and process.poll() is None, 'the game did not start'
        time.sleep(0.2)
    time.sleep(1.0)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert 'INTERRUPTED at t =' in stdout
    rec = recording.load(out)
    assert rec.complete, 'metadata.yaml must be written when the game is interrupted'
    assert 0 < rec.t[-1] < 80


def test_a_silent_player_gets_a_fault_verdict_and_the_game_goes_on(tmp_path):
    """Kill the process holding half the players: the world waits step_timeout, then brakes them."""
    out = tmp_path / 'bag'
    process = launch(out, '--robots', '4', '--duration', '6', '--processes', '2', '--realtime', '4',
                     '--step-timeout', '0.5')
    deadline = time.monotonic() + 60
    worker = None
    while worker is None:
        assert time.monotonic() < deadline and process.poll() is None, 'the game did not start'
        found = subprocess.run(['pgrep', '-P', str(process.pid), '-f', 'launcher --worker'], capture_output=True, text=True)
        pids = [int(p) for p in found.stdout.split() if int(p) != os.getpid()]
        if pids and any(out.glob('*.mcap')) and next(out.glob('*.mcap')).stat().st_size > 10_000:
            worker = pids[0]  # the game is under way: states have reached the bag
        time.sleep(0.2)
    time.sleep(1.0)
    os.kill(worker, signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr
    rec = recording.load(out)
    faults = [v for v in rec.verdicts if v['kind'] == 3]
    assert sorted(v['id'] for v in faults) == [2, 4]  # the worker's players (ids[1::2])
    assert len(faults) == 2, 'one FAULT verdict per silent robot'
    assert math.isclose(rec.t[-1], 6.0)
    assert 'faults (2)' in stdout


@pytest.mark.parametrize('args, message', [
    (['--robots', '0'], 'n_robots'),
    (['--processes', '0'], '--processes 0'),
    (['--realtime', '-1'], '--realtime -1'),
    (['--scenario', '/nonexistent/game.yaml'], '/nonexistent/game.yaml'),
])
def test_bad_arguments_are_refused_with_the_value_named(tmp_path, args, message):
    result = subprocess.run([sys.executable, '-m', 'rlgl_world.launcher', '--out', str(tmp_path / 'bag'), *args],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert message in result.stderr
    assert not (tmp_path / 'bag').exists()


def test_an_existing_recording_is_never_overwritten(tmp_path):
    out = tmp_path / 'bag'
    out.mkdir()
    (out / 'metadata.yaml').write_text('precious')
    result = subprocess.run([sys.executable, '-m', 'rlgl_world.launcher', '--robots', '2', '--out', str(out)],
                            capture_output=True, text=True, timeout=60)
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
            eliminated = rec.status[s] == ELIMINATED
            assert [m.type == 1 for m in by_ns['robots']] == list(eliminated)  # CUBE for the dead
    schedule = Schedule.paper()
    assert all(green == schedule.phase_at(t).green for t, green in colours)
    assert {green for _, green in colours} == {True, False}


def game_lines(stdout):
    """The summary lines that describe the game itself (no wall-clock times, not the bag)."""
    return [line.split('; solver time')[0] for line in stdout.splitlines()
            if not line.startswith(('wall time', 'bag:'))]


def test_a_game_is_not_steered_by_another_on_the_same_domain(tmp_path):
    """Two games on one ROS domain: the newcomer is refused when it notices the other in
    time, and even when it does not, neither game's world or players act on the other's
    messages (game_id): the first game ends exactly as it does alone."""
    args = ('--scenario', str(SHORT_GAME), '--realtime', '4')
    alone = play(tmp_path / 'alone', *args)
    first = launch(tmp_path / 'first', *args)
    deadline = time.monotonic() + 60
    while not any((tmp_path / 'first').glob('*.mcap')) or \
            next((tmp_path / 'first').glob('*.mcap')).stat().st_size < 10_000:  # the first game plays
        assert time.monotonic() < deadline and first.poll() is None
        time.sleep(0.2)
    second = subprocess.run([sys.executable, '-m', 'rlgl_world.launcher', '--scenario', str(SHORT_GAME),
                             '--no-progress', '--out', str(tmp_path / 'second')],
                            capture_output=True, text=True, timeout=120)
    stdout, stderr = first.communicate(timeout=120)
    assert first.returncode == 0, stderr
    assert game_lines(stdout) == game_lines(alone)
    if second.returncode == 1:
        assert 'another game is running on ROS_DOMAIN_ID=' in second.stderr
    else:
        assert second.returncode == 0, second.stderr
        assert game_lines(second.stdout) == game_lines(alone)


def test_worker_processes_end_when_the_launcher_is_killed(tmp_path):
    """An orphaned player process would answer the next game's world on the domain."""
    out = tmp_path / 'bag'
    process = launch(out, '--robots', '4', '--processes', '2', '--realtime', '1')
    deadline = time.monotonic() + 60
    workers = []
    while not workers:
        assert time.monotonic() < deadline and process.poll() is None, 'the game did not start'
        found = subprocess.run(['pgrep', '-P', str(process.pid), '-f', 'launcher --worker'],
                               capture_output=True, text=True)
        workers = [int(p) for p in found.stdout.split()]
        time.sleep(0.2)
    process.kill()
    process.communicate(timeout=30)
    deadline = time.monotonic() + 20
    while any(Path(f'/proc/{pid}').exists() and 'zombie' not in _state(pid) for pid in workers):
        assert time.monotonic() < deadline, f'worker processes {workers} outlived their launcher'
        time.sleep(0.2)


def _state(pid):
    try:
        return Path(f'/proc/{pid}/status').read_text().lower()
    except OSError:
        return 'zombie'
