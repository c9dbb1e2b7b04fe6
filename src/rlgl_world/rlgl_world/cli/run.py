"""./rlgl run (and `ros2 run rlgl_world game`): a game through the ROS 2 node graph, recorded to a
bag."""

import argparse
import os
import signal
import sys
from pathlib import Path

from rclpy.utilities import remove_ros_args

from rlgl_player.params import BARRIERS
from rlgl_world.cli.options import (
    MAX_WAIT_S,
    add_foxglove_argument,
    add_join_timeout_argument,
    check_ids_of,
    number,
    player_ids,
)
from rlgl_world.cli.progress import progress_for
from rlgl_world.core.scenario_file import load_scenario
from rlgl_world.ros.foxglove_bridge import parse_address
from rlgl_world.ros.launcher import (
    JOIN_TIMEOUT,
    StopSignals,
    default_out_dir,
    play_game,
    security_settings,
    summary,
)


def ignore_file_size_signal() -> None:
    """A write past a file-size limit (`ulimit -f`) then fails with EFBIG, which the recorder
    reports and which ends the game with its bag readable, instead of SIGXFSZ killing the
    process mid-write."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='rlgl run', description=__doc__.split('\n\n')[0])
    parser.add_argument('--seed', type=int, help="the robots' draw (default: the scenario's, 0)")
    parser.add_argument(
        '--robots', type=int, help="number of robots (default: the scenario's, 22)"
    )
    parser.add_argument(
        '--duration', type=float, help="game duration in s (default: the scenario's, 80)"
    )
    parser.add_argument('--scenario', help="scenario YAML file (default: the paper's)")
    parser.add_argument(
        '--barrier',
        choices=BARRIERS,
        help="the players' barrier family: the paper's ECBFs or braking-distance barriers "
        "(default: the scenario's, paper)",
    )
    parser.add_argument(
        '--out', help='bag directory (default: bags/game_<time>_seed<N>_n<robots>)'
    )
    parser.add_argument(
        '--processes',
        type=int,
        default=1,
        help='processes to spread the players over (1: every node in this one)',
    )
    parser.add_argument(
        '--realtime',
        type=number(),
        default=0.0,
        metavar='FACTOR',
        help='pace simulation time at FACTOR x the wall clock (default 0: as fast as possible)',
    )
    parser.add_argument(
        '--step-timeout',
        type=number(above=True, hi=MAX_WAIT_S),
        default=10.0,
        help='wall seconds the world waits for a command before the fault policy (default 10)',
    )
    parser.add_argument(
        '--no-progress',
        action='store_true',
        help='no progress (else a bar on a terminal, a line every 10 s of sim time in a log)',
    )
    parser.add_argument(
        '--remote-players',
        metavar='IDS',
        help='robot ids (2,4,6) whose players join from another host: `./rlgl players IDS` there',
    )
    add_join_timeout_argument(parser, JOIN_TIMEOUT)
    add_foxglove_argument(parser, 'serve the game live to Foxglove while it plays')
    args = parser.parse_args(remove_ros_args(sys.argv)[1:] if argv is None else argv)
    StopSignals.install()
    ignore_file_size_signal()
    error, warning = security_settings(os.environ)
    if warning:
        print(f'rlgl run: warning: {warning}', file=sys.stderr)
    try:
        if error:
            raise ValueError(error)
        scenario = load_scenario(
            args.scenario, args.seed, args.robots, args.duration, args.barrier
        )
        if args.processes < 1 or args.processes > scenario.n_robots:
            raise ValueError(
                f'--processes {args.processes}: must be between 1 and the number of robots '
                f'({scenario.n_robots})'
            )
        remote = []
        if args.remote_players is not None:
            remote = player_ids(args.remote_players, '--remote-players')
            check_ids_of(
                remote, [p.robot_id for p in scenario.player_params()], '--remote-players'
            )
        out_dir = Path(args.out) if args.out else default_out_dir(scenario)
        foxglove = parse_address(args.foxglove) if args.foxglove is not None else None
    except ValueError as exc:
        print(f'rlgl run: {exc}', file=sys.stderr)
        return 2

    try:
        report = play_game(
            scenario,
            out_dir,
            args.processes,
            args.realtime,
            args.step_timeout,
            progress=None if args.no_progress else progress_for,
            foxglove=foxglove,
            remote_players=remote,
            join_timeout=args.join_timeout,
        )
    except (ValueError, OSError) as exc:
        print(f'rlgl run: {exc}', file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f'rlgl run: {exc}', file=sys.stderr)
        return 1
    print(summary(report))
    return 130 if report.interrupted else 0


if __name__ == '__main__':
    sys.exit(main())
