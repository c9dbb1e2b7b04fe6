"""./rlgl players IDS: play robots IDS of the game that `./rlgl run --remote-players IDS` started
on another host of this ROS domain."""

import argparse
import sys
import tempfile
from pathlib import Path

from rclpy.utilities import remove_ros_args

from rlgl_world.cli.options import add_join_timeout_argument, check_ids_of, player_ids
from rlgl_world.core.scenario_file import scenario_from_file
from rlgl_world.ros.join import discover_game, write_players_parameters
from rlgl_world.ros.launcher import JOIN_TIMEOUT, StopRequested, StopSignals
from rlgl_world.ros.worker import run_worker


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='rlgl players', description=__doc__.split('\n\n')[0])
    parser.add_argument('ids', metavar='IDS', help='robot ids, comma-separated (2,4,6)')
    parser.add_argument(
        '--scenario',
        metavar='FILE',
        help='refuse to join unless the game plays this scenario (default: whichever it plays)',
    )
    add_join_timeout_argument(parser, JOIN_TIMEOUT)
    args = parser.parse_args(remove_ros_args(sys.argv)[1:] if argv is None else argv)
    StopSignals.install()
    try:
        ids = player_ids(args.ids, 'IDS')
        expected = None if args.scenario is None else scenario_from_file(args.scenario)
    except ValueError as exc:
        print(f'rlgl players: {exc}', file=sys.stderr)
        return 2
    try:
        game = discover_game(ids, args.join_timeout, expected)
        check_ids_of(ids, [p.robot_id for p in game.scenario.player_params()], 'IDS')
        with tempfile.TemporaryDirectory(prefix='rlgl-players-') as workdir:
            params_file = write_players_parameters(game, ids, Path(workdir) / 'params.yaml')
            print(
                f'rlgl players: joining game {game.game_id} ({game.scenario.n_robots} robots, '
                f'seed {game.scenario.seed}) with robots {ids}',
                file=sys.stderr,
                flush=True,
            )
            return run_worker(ids, str(params_file), remote=True, join_timeout=args.join_timeout)
    except ValueError as exc:
        print(f'rlgl players: refusing to join: {exc}', file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f'rlgl players: {exc}', file=sys.stderr)
        return 1
    except StopRequested:
        return 130


if __name__ == '__main__':
    sys.exit(main())
