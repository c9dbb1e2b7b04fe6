"""A process of players: started by the launcher (`python -m rlgl_world.ros.worker IDS
PARAMS_FILE LAUNCHER_PID`), or by `./rlgl players` on another host."""

import os
import signal
import sys
import time

import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from rlgl_doll import topics
from rlgl_doll.qos import qos
from rlgl_doll.topics import namespace_of
from rlgl_msgs.msg import PlayerFailure
from rlgl_player.player_node import PlayerNode
from rlgl_world.ros.launcher import StopRequested, StopSignals, end_with_parent
from rlgl_world.ros.spinner import Spinner

WORLD_GONE = 1  # run_worker's return when the game's world left the graph mid-game
WITHDRAW_TIMEOUT = 2.0  # wall seconds a stopped process gives the world to hear it has stopped
WORLD_LEASE = 20.0  # Fast DDS's default lease: a world not seen within it may yet be found


def run_worker(
    player_ids: list[int], params_file: str, remote: bool = False, join_timeout: float = 0.0
) -> int:
    """Run players until the game is over (0) or it is stopped by a signal (StopRequested,
    raised again).

    remote: players of another host (./rlgl players), which no launcher watches: also end,
    returning WORLD_GONE, once no world publishes the state any more (a host cut off from the
    game: discovery drops the world after its lease, 20 s by default) or none has within
    join_timeout seconds (the game ended before these players found it), and when stopped
    mid-game tell the world (withdraw), so that their robots are faulted at once, for the
    reason, not at the step timeout. A launcher's worker instead ends with its launcher
    (end_with_parent), which faults its robots at once when it ends."""
    context = Context()
    rclpy.init(
        args=['--ros-args', '--params-file', params_file],
        context=context,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    executor = EventsExecutor(context=context)
    nodes = [PlayerNode(namespace=namespace_of(rid), context=context) for rid in player_ids]
    for node in nodes:
        executor.add_node(node)
    world_seen, look_at = False, 0.0
    # this process's participant finds the world anew, however soon discover_game's did
    find_within = max(join_timeout, WORLD_LEASE)
    seen_by = time.monotonic() + find_within
    spinner = Spinner(executor, nodes[0])
    try:
        while context.ok() and not all(node.game_over for node in nodes):
            spinner.spin()
            StopSignals.check()
            if remote and time.monotonic() >= look_at:
                look_at = time.monotonic() + 1.0
                world_there = nodes[0].count_publishers(topics.STATE.name) > 0
                if world_seen and not world_there:
                    # a spin ends with events still queued: the final state may be among them
                    spinner.spin()
                    if all(node.game_over for node in nodes):
                        break
                    print(
                        f'rlgl players: the game is gone (no publisher of {topics.STATE.name} '
                        f'any more): players {player_ids} stop',
                        file=sys.stderr,
                        flush=True,
                    )
                    return WORLD_GONE
                world_seen |= world_there
                if not world_seen and time.monotonic() > seen_by:
                    print(
                        f'rlgl players: no publisher of {topics.STATE.name} within '
                        f'{find_within:g} s: the game is gone; players {player_ids} stop',
                        file=sys.stderr,
                        flush=True,
                    )
                    return WORLD_GONE
    except StopRequested as stop:
        if all(node.game_over for node in nodes):
            return 0  # the stop came with the final state: the game ended
        if remote:
            withdraw(nodes, f'player process stopped by {stop}')
        raise
    except rclpy.executors.ExternalShutdownException:
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()
    return 0


def withdraw(nodes: list[PlayerNode], reason: str) -> None:
    """A PlayerFailure with reason for every robot of nodes in play (not before the game has
    started for it: a player stopped while it waits to join leaves its robot to the next one),
    delivered within WITHDRAW_TIMEOUT as far as the world can be reached."""
    playing = [n for n in nodes if n.in_play and n.failure is None]
    if not playing:
        return
    publisher = playing[0].create_publisher(
        PlayerFailure, topics.PLAYER_FAILURES.name, qos(topics.PLAYER_FAILURES)
    )
    for node in playing:
        publisher.publish(PlayerFailure(game_id=node.game_id, id=node.robot_id, reason=reason))
    deadline = time.monotonic() + WITHDRAW_TIMEOUT
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.02)  # latched: a world that matches it now still gets them
    publisher.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    StopSignals.install()
    # An orphan would answer the next game's world.
    if not end_with_parent(int(argv[2])):
        return 0
    try:
        code = run_worker([int(i) for i in argv[0].split(',')], argv[1])
    except StopRequested:
        code = 0
    if StopSignals.received is not None:
        # Stopped by a signal, cleanly: end by it too, so the launcher names it, as it does a
        # SIGKILL (an exit code 0 would say nothing of why the process ended mid-game).
        signal.signal(StopSignals.received, signal.SIG_DFL)
        os.kill(os.getpid(), StopSignals.received)
    return code


if __name__ == '__main__':
    sys.exit(main())
