"""The world node's shell on its own: what it does with commands that are wrong."""

import math

import pytest
from rclpy.parameter import Parameter

from rlgl_msgs.msg import Command, PlayerFailure, Verdict
from rlgl_world.core.referee import Status, VerdictKind
from rlgl_world.core.scenario import Scenario
from rlgl_world.core.scenario_file import scenario_to_yaml


def started_world(ros, tmp_path, *parameters):
    """A world node of a 2-robot game GAME, started: step 0 published, robots 1 and 2 awaited."""
    from rlgl_world.ros.world_node import WorldNode

    scenario_file = tmp_path / 'scenario.yaml'
    scenario_to_yaml(Scenario(n_robots=2, duration=1.0), scenario_file)
    node = WorldNode(
        context=ros.context,
        parameter_overrides=[
            Parameter('scenario_file', value=str(scenario_file)),
            Parameter('autostart', value=False),
            Parameter('game_id', value=GAME),
            *parameters,
        ],
    )
    ros.nodes.append(node)
    node.start()
    return node


@pytest.fixture
def world(ros, tmp_path):
    return started_world(ros, tmp_path)


GAME = 7


def command(robot_id, step, ux=0.0, uy=0.1, game_id=GAME):
    return Command(id=robot_id, game_id=game_id, step=step, ux=ux, uy=uy)


def test_good_commands_advance_the_world(world):
    world._on_command(1, command(1, 0))
    world._on_command(2, command(2, 0))
    assert world.world.step_index == 1 and not (world.world.status == Status.FAULT).any()


@pytest.mark.parametrize(
    'bad',
    [command(1, 0, ux=math.nan), command(1, 0, uy=math.inf), command(2, 0)],
    ids=['nan', 'inf', 'id of another robot'],
)
def test_a_bad_command_is_refused_and_its_robot_faulted(world, bad):
    world._on_command(1, bad)  # arrives on /player_01/cmd
    world._on_command(2, command(2, 0))
    assert world.world.step_index == 1
    assert list(world.world.status) == [Status.FAULT, Status.PLAYING]
    assert all(math.isfinite(v) for v in world.world.positions.ravel())
    assert world.published['/world/verdicts'] == 1
    assert [(f['id'], f['t']) for f in world.game_summary()['faults']] == [(1, 0.0)]


def test_a_paced_step_stopped_in_its_wait_publishes_its_state(ros, tmp_path):
    """A step's verdicts go out at once (a command after its robot's FAULT verdict in the bag
    was not taken), its state at its release; a game stopped (Ctrl-C) in between publishes
    the state then, so the bag never ends with verdicts of a step it has no state of."""
    # the next release is days away
    node = started_world(ros, tmp_path, Parameter('realtime_factor', value=1e-6))
    node._on_command(1, command(1, 0, ux=math.nan))  # robot 1 faulted by step 1
    node._on_command(2, command(2, 0))
    node._tick()
    assert node.world.step_index == 1
    assert node.published['/world/verdicts'] == 1 and node.published['/world/state'] == 1
    node.publish_pending()  # what the launcher does on a stop
    assert node.published['/world/state'] == 2 and node.last_published == (1, 0.01)
    node.publish_pending()  # nothing held back any more
    assert node.published['/world/state'] == 2
    assert [f['id'] for f in node.game_summary()['faults']] == [1]


def test_a_command_for_another_step_is_ignored(world):
    world._on_command(1, command(1, 5))
    assert world.world.step_index == 0 and world._waiting == {1, 2}
    assert Verdict.FAULT == VerdictKind.FAULT


def test_a_command_of_another_game_is_ignored_and_counted(world):
    world._on_command(1, command(1, 0, game_id=GAME + 1))
    assert world._waiting == {1, 2} and world.foreign_commands == 1
    assert not (world.world.status == Status.FAULT).any()


def test_a_player_failure_faults_its_robot_at_once_and_another_games_is_ignored(world):
    world._on_player_failure(PlayerFailure(game_id=GAME + 1, id=2, reason='not this game'))
    assert world._waiting == {1, 2}
    world._on_player_failure(PlayerFailure(game_id=GAME, id=2, reason='player raised KeyError'))
    world._on_command(1, command(1, 0))  # the step goes on without robot 2
    assert world.world.step_index == 1
    assert list(world.world.status) == [Status.PLAYING, Status.FAULT]
    [fault] = world.game_summary()['faults']
    assert (fault['id'], fault['reason']) == (
        2,
        'player raised KeyError: maximum braking from now on',
    )


def player_node(ros):
    """Robot 1's PlayerNode of a 2-robot game GAME, its commands kept in .sent."""
    from rlgl_player.player_node import PlayerNode

    node = PlayerNode(
        namespace='/player_01',
        context=ros.context,
        parameter_overrides=[
            Parameter('robot_id', value=1),
            Parameter('accel_limit', value=0.3),
            Parameter('speed_limit', value=2.0),
            Parameter('eta', value=1.2),
            Parameter('n_robots', value=2),
            Parameter('game_id', value=GAME),
        ],
    )
    ros.nodes.append(node)
    node.sent = []
    node._cmd_pub = type('Recorder', (), {'publish': lambda self, msg: node.sent.append(msg)})()
    return node


def world_state(game_id, game_over=False, status=(0, 0)) -> bytes:
    from rclpy.serialization import serialize_message

    from rlgl_msgs.msg import WorldState

    return serialize_message(
        WorldState(
            game_id=game_id,
            step=0,
            time=0.0,
            game_over=game_over,
            id=[1, 2],
            x=[1.0, 3.0],
            y=[1.0, 1.0],
            vx=[0.0, 0.0],
            vy=[0.0, 0.0],
            status=list(status),
            accel_limit=[0.3, 0.3],
            speed_limit=[2.0, 2.0],
            radius=[0.3, 0.3],
        )
    )


def test_a_stopped_remote_player_withdraws_only_a_robot_in_play(ros):
    """A player stopped while it waits for its game to start (or after its robot is out) sends
    no failure: its replacement would have been faulted at step 0. One in play does."""
    from ros_support import latched

    from rlgl_world.ros.worker import withdraw

    failures = []
    ros.node('failures').create_subscription(
        PlayerFailure, '/players/failures', failures.append, latched(1000)
    )
    player = player_node(ros)
    withdraw([player], 'player process stopped by SIGINT')
    assert player.count_publishers('/players/failures') == 0
    player._on_state(world_state(GAME + 1))  # another game's
    withdraw([player], 'player process stopped by SIGINT')
    assert player.count_publishers('/players/failures') == 0
    player._on_state(world_state(GAME, status=(Status.ELIMINATED, Status.PLAYING)))  # out
    withdraw([player], 'player process stopped by SIGINT')
    assert player.count_publishers('/players/failures') == 0
    player._on_state(world_state(GAME))
    withdraw([player], 'player process stopped by SIGINT')
    assert ros.spin_until(lambda: failures, timeout=10)
    assert [(f.game_id, f.id, f.reason) for f in failures] == [
        (GAME, 1, 'player process stopped by SIGINT')
    ]


def test_a_failure_reported_once_the_game_is_over_or_twice_faults_nothing(world):
    """Logged as a fault only when it faults: a remote player stopped as the game ended, or
    one already faulted, wrote 'fault policy from now on' for nothing."""
    failure = PlayerFailure(game_id=GAME, id=2, reason='player process stopped by SIGINT')
    assert world.fault([2], 'first') == [2]
    assert world.fault([2], 'again') == []
    world.done = True
    assert world.fault([1], 'after the end') == []
    world._on_player_failure(failure)  # no log line, nothing faulted
    assert world._newly_faulted == {2: 'first'}


def test_a_player_answers_only_its_own_game(ros):
    """A player given the game's id ignores the world states of another game on the domain."""
    from rclpy.serialization import deserialize_message

    from rlgl_doll.doll_node import light_message, schedule_message
    from rlgl_doll.schedule import Schedule

    node = player_node(ros)
    node._on_schedule(schedule_message(Schedule.paper()))
    node._on_light(light_message(Schedule.paper(), 0.0))
    node._on_state(world_state(GAME + 1))
    assert node.sent == []
    node._on_state(world_state(GAME))
    commands = [deserialize_message(data, Command) for data in node.sent]
    assert [(c.id, c.game_id, c.step) for c in commands] == [(1, GAME, 0)]


def test_a_player_that_failed_before_it_could_act_still_ends_with_the_game(ros, monkeypatch):
    """A player whose controller could not be made once never saw the final state (it waited
    for a controller first): its process lingered, a remote one ended as 'the game is gone'."""
    from rlgl_doll.doll_node import schedule_message
    from rlgl_doll.schedule import Schedule
    from rlgl_player import player_node as module

    def no_controller(*_args):
        raise ValueError('no controller')

    monkeypatch.setattr(module, 'Player', no_controller)
    node = player_node(ros)
    node._reporting_failure(node._on_schedule)(schedule_message(Schedule.paper()))
    assert node.controller is None and 'no controller' in node.failure
    node._on_state(world_state(GAME))
    assert not node.game_over and node.sent == []
    node._on_state(world_state(GAME, game_over=True))
    assert node.game_over


def test_start_up_parameters_are_read_only(world):
    """`ros2 param set` on a parameter read only at start-up is refused, not silently ignored."""
    result = world.set_parameters([Parameter('step_timeout', value=1.0)])[0]
    assert not result.successful and 'read-only' in result.reason
    assert world.step_timeout == 10.0


def test_players_of_one_process_share_one_read_only_parse_of_a_state():
    from rclpy.serialization import serialize_message

    from rlgl_msgs.msg import WorldState
    from rlgl_player.player_node import parse_state

    def state(step, x):
        return serialize_message(
            WorldState(
                step=step,
                id=[4, 9],
                x=[x, 3.0],
                y=[1.0, 1.0],
                vx=[0.0, 0.5],
                vy=[0.0, 0.0],
                status=[0, WorldState.FAULT],
                accel_limit=[0.3, 0.2],
            )
        )

    first = parse_state(state(0, 1.0))
    assert parse_state(bytes(bytearray(state(0, 1.0)))) is first  # equal bytes, another object
    assert first.index == {4: 0, 9: 1}
    assert list(first.crowd.faulted) == [False, True]
    with pytest.raises(ValueError, match='read-only'):
        first.crowd.x[0] = 2.0  # one player cannot change what the others read
    second = parse_state(state(1, 1.5))
    assert second is not first and second.crowd.x[0] == 1.5 and first.crowd.x[0] == 1.0
    with pytest.raises(ValueError, match='WorldState'):
        parse_state(b'\x00\x01\x00\x00\x01')
    assert parse_state(state(1, 1.5)) is second  # a malformed state does not displace it
    short = WorldState(step=7, id=[4, 9], x=[1.0], y=[1.0, 1.0], vx=[0.0, 0.5], vy=[0.0, 0.0])
    short.status, short.accel_limit = [0, 0], [0.3, 0.2]
    with pytest.raises(
        ValueError, match=r'world state 7: crowd: arrays of different lengths \[1, 2\]'
    ):
        parse_state(serialize_message(short))


def test_the_final_messages_are_waited_for_on_every_topic_within_one_deadline(world):
    """wait_for_delivery once stopped at the first topic not acknowledged (all() of a generator)
    and gave each topic the whole timeout."""
    import time
    from types import SimpleNamespace

    from rlgl_world.ros.world_node import WorldNode

    waits = []

    def publisher(acked):
        def wait_for_all_acked(timeout):
            waits.append(timeout.nanoseconds * 1e-9)
            time.sleep(0.2)
            return acked

        return SimpleNamespace(wait_for_all_acked=wait_for_all_acked)

    node = SimpleNamespace(
        _state_pub=publisher(False), _verdict_pub=publisher(True), _stats_pub=publisher(True)
    )
    assert WorldNode.wait_for_delivery(node, 0.5) is False
    assert len(waits) == 3, 'every topic waited for'
    assert waits[0] == pytest.approx(0.5, abs=0.05) and waits[1] < 0.35 and waits[2] < 0.15


def test_a_world_run_alone_delivers_its_final_messages_before_it_ends(world, monkeypatch):
    """run_node destroys the node once the game is over: finish() waits for every reader first
    (players on another host would not hear the game end), and says so when one does not ack."""
    from rlgl_world.ros import world_node

    asked = []
    monkeypatch.setattr(world, 'wait_for_delivery', lambda timeout: asked.append(timeout))
    warnings = []
    monkeypatch.setattr(world.get_logger(), 'warning', warnings.append, raising=False)
    world_node.finish(world)
    assert asked == [world_node.DELIVERY_TIMEOUT]
    assert warnings and 'not acknowledged by every reader' in warnings[0]


def test_another_reader_of_the_state_does_not_stand_in_for_a_player(ros, tmp_path):
    """The world counted the state's readers: a viewer and player 1 made two, for two players,
    and step 0 (not latched) went out before player 2 could hear it (it was faulted at the
    step timeout)."""
    import rclpy

    from rlgl_doll import topics
    from rlgl_doll.qos import qos
    from rlgl_msgs.msg import Light, WorldState
    from rlgl_world.ros.world_node import WorldNode

    scenario_file = tmp_path / 'scenario.yaml'
    scenario_to_yaml(Scenario(n_robots=2, duration=1.0), scenario_file)
    world = WorldNode(
        context=ros.context,
        parameter_overrides=[
            Parameter('scenario_file', value=str(scenario_file)),
            Parameter('autostart', value=False),
        ],
    )
    ros.nodes.append(world)
    ros.executor.add_node(world)
    doll = ros.node('doll')
    doll.create_publisher(Light, topics.LIGHT.name, qos(topics.LIGHT))

    def player(rid):
        node = rclpy.create_node('player', namespace=topics.namespace_of(rid), context=ros.context)
        ros.nodes.append(node)
        ros.executor.add_node(node)
        topic = topics.command_topic(rid)
        node.create_publisher(Command, topic.name, qos(topic))
        return node

    def hears_the_state(node):
        node.create_subscription(
            WorldState, topics.STATE.name, lambda _: None, qos(topics.STATE), raw=True
        )

    first, second = player(1), player(2)
    hears_the_state(first)
    hears_the_state(ros.node('viewer'))
    assert ros.spin_until(lambda: world._state_pub.get_subscription_count() == 2)
    ros.spin_until(world.players_connected, timeout=1.0)
    assert not world.players_connected()
    hears_the_state(second)
    assert ros.spin_until(world.players_connected)
