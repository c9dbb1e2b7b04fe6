"""Players that join from another host: `./rlgl run --remote-players IDS` and `./rlgl players IDS`,
here on one host (tests/test_two_hosts.py plays them across two)."""

import subprocess
import sys

import pytest
from game_checks import SHORT_GAME, Reference, assert_same_game
from ros_support import latched, reliable

from rlgl_world.core.scenario_file import load_scenario, scenario_to_yaml
from rlgl_world.core.scenario_message import scenario_message

CLI = [sys.executable, '-m', 'rlgl_world.cli']


def cli(*args, timeout=120):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


def test_a_game_with_remote_players_equals_the_reference(tmp_path):
    """The players command takes the scenario and game from the world: the same game, bit for
    bit, as the in-process engine plays."""
    out, scenario_file = tmp_path / 'bag', tmp_path / 'scenario.yaml'
    scenario = load_scenario(str(SHORT_GAME), duration=4.0)
    scenario_to_yaml(scenario, scenario_file)
    game = subprocess.Popen(
        [*CLI, 'run', '--no-progress', '--out', str(out), '--scenario', str(scenario_file)]
        + ['--remote-players', '2,4,5', '--join-timeout', '60'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        players = cli(
            *('players', '2,4,5', '--scenario', str(scenario_file), '--join-timeout', '60'),
            timeout=180,
        )
        stdout, stderr = game.communicate(timeout=180)
    finally:
        game.kill()
    assert game.returncode == 0, stderr
    assert 'waiting up to 60 s for players 2,4,5 to join: run `./rlgl players 2,4,5`' in stderr
    assert players.returncode == 0, players.stderr
    assert 'joining game' in players.stderr and 'with robots [2, 4, 5]' in players.stderr
    assert_same_game(out, Reference(scenario))


@pytest.mark.parametrize(
    'ids, message',
    [
        ('2,x', "'x' is not a robot id"),
        ('2,,3', "'' is not a robot id"),
        ('-1', "'-1' is not a robot id"),
        ('3,2,3', 'robot 3 given twice'),
    ],
)
def test_bad_ids_are_refused_naming_the_value(ids, message):
    from rlgl_world.cli.options import player_ids

    with pytest.raises(ValueError) as refused:
        player_ids(ids, 'IDS')
    assert str(refused.value).startswith(f'IDS {ids!r}: {message}')


@pytest.mark.parametrize('command', ['run', 'players'])
def test_both_commands_refuse_bad_ids_before_anything_starts(tmp_path, command):
    args = ['run', '--out', str(tmp_path / 'bag'), '--remote-players'] if command == 'run' else []
    result = cli(*(args or ['players']), '2,two')
    assert result.returncode == 2, result.stderr
    assert "'2,two': 'two' is not a robot id" in result.stderr
    assert not (tmp_path / 'bag').exists()


def test_a_remote_player_not_in_the_game_is_refused(tmp_path):
    result = cli('run', '--robots', '4', '--out', str(tmp_path / 'bag'), '--remote-players', '3,9')
    assert result.returncode == 2
    assert '--remote-players: robot 9 is not in the game (robots 1 to 4)' in result.stderr
    assert not (tmp_path / 'bag').exists()


def test_a_game_whose_remote_players_never_join_names_them(tmp_path):
    result = cli(
        'run',
        *('--robots', '4', '--out', str(tmp_path / 'bag')),
        *('--remote-players', '2,3', '--join-timeout', '3'),
    )
    assert result.returncode == 1, result.stderr
    assert 'players [2, 3] did not join within 3 s: run `./rlgl players 2,3`' in result.stderr


def test_players_without_a_game_say_so():
    result = cli('players', '2', '--join-timeout', '2')
    assert result.returncode == 1
    assert 'no game found on ROS_DOMAIN_ID=' in result.stderr and 'within 2 s' in result.stderr


def fake_world(ros, text=None, state_type=None):
    """A node that publishes what a world does before its game starts: the latched scenario
    (by default of a 4-robot game) and a /world/state publisher (by default of WorldState)."""
    from std_msgs.msg import String

    from rlgl_msgs.msg import WorldState

    node = ros.node('fake_world')
    text = scenario_message(load_scenario(robots=4), game_id=7) if text is None else text
    node.create_publisher(String, '/world/scenario', latched()).publish(String(data=text))
    node.create_publisher(state_type or WorldState, '/world/state', reliable())


def refusal(*args):
    result = cli('players', *args, '--join-timeout', '30')
    assert result.returncode == 2, result.stderr
    return result.stderr


def test_players_refuse_a_game_they_would_draw_differently(ros):
    """A world whose players' digest is not what this host draws from the same scenario."""
    text = scenario_message(load_scenario(robots=4), game_id=7)
    fake_world(ros, text.replace(text.split('players sha256 ')[1][:64], '0' * 64))
    assert "refusing to join: the game's players draw differently on this host" in refusal('2')


def test_players_refuse_a_game_whose_messages_differ(ros):
    """A world whose /world/state is of another definition than this host's WorldState."""
    from std_msgs.msg import String

    fake_world(ros, state_type=String)
    stderr = refusal('2')
    assert 'refusing to join: /world/state: the game has std_msgs/msg/String RIHS01_' in stderr
    assert 'this host rlgl_msgs/msg/WorldState RIHS01_' in stderr


def test_players_refuse_a_game_of_another_scenario_than_the_one_given(ros):
    fake_world(ros)
    stderr = refusal('2', '--scenario', str(SHORT_GAME))
    assert 'refusing to join: the game plays another scenario than the one given: [' in stderr
    assert "'n_robots'" in stderr


def test_players_refuse_a_scenario_file_that_does_not_load(tmp_path):
    result = cli('players', '2', '--scenario', str(tmp_path / 'missing.yaml'))
    assert result.returncode == 2
    assert str(tmp_path / 'missing.yaml') in result.stderr


def test_players_refuse_ids_that_are_no_robots_of_the_game(ros):
    fake_world(ros)
    assert 'refusing to join: IDS: robot 5 is not in the game (robots 1 to 4)' in refusal('2,5')


def test_players_refuse_a_robot_that_already_has_a_player(ros):
    from rlgl_msgs.msg import Command

    fake_world(ros)
    ros.node('player_03').create_publisher(Command, '/player_03/cmd', reliable())
    assert 'robot 3 already has a player in this game (a publisher on /player_03/cmd)' in (
        refusal('2,3')
    )


def test_a_remote_player_stopped_mid_game_says_so_and_its_robot_is_faulted_at_once(tmp_path):
    """Ctrl-C on ./rlgl players ended it with 0, and the world learned of it only at the step
    timeout (the bag's reason: no command). Now its robots are faulted at once, for the reason."""
    import signal
    import time

    from game_checks import game_under_way

    out = tmp_path / 'bag'
    game = subprocess.Popen(
        [*CLI, 'run', '--robots', '2', '--duration', '8', '--realtime', '2', '--no-progress']
        + ['--out', str(out), '--remote-players', '2', '--join-timeout', '60']
        + ['--step-timeout', '120'],  # a fault the world waited for would show
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    players = subprocess.Popen(
        [*CLI, 'players', '2', '--join-timeout', '60'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not game_under_way(out):
            assert time.monotonic() < deadline and game.poll() is None, 'the game did not start'
            time.sleep(0.2)
        players.send_signal(signal.SIGINT)
        _, players_err = players.communicate(timeout=30)
        stdout, stderr = game.communicate(timeout=60)
    finally:
        game.kill()
        players.kill()
    assert players.returncode == 130, players_err
    assert 'Traceback' not in players_err
    assert game.returncode == 0, stderr
    assert 'robot 2: player process stopped by SIGINT' in stderr
    assert 'game over at t = 8.00 s' in stdout


def test_remote_players_that_never_find_the_world_give_up_after_the_join_timeout(tmp_path):
    """A game found by its scenario that ends before its players' own nodes see its world
    (refused, timed out, stopped) left ./rlgl players spinning for ever, silently."""
    import yaml

    from rlgl_world.ros.launcher import player_sections
    from rlgl_world.ros.worker import WORLD_GONE

    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump(player_sections(load_scenario(robots=2), 7, [2])))
    worker = (  # a lease of 1 s, not 20, for the test's sake
        'import sys; from rlgl_world.ros import worker; worker.WORLD_LEASE = 1.0; '
        f'sys.exit(worker.run_worker([2], {str(params)!r}, remote=True, join_timeout=0.5))'
    )
    result = subprocess.run(
        [sys.executable, '-c', worker], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == WORLD_GONE, result.stderr
    assert 'no publisher of /world/state within 1 s: the game is gone; players [2] stop' in (
        result.stderr
    )
