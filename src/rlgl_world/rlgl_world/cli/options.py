"""Options that several commands share."""

import argparse
import math
import re

from rlgl_world.ros.foxglove_bridge import DEFAULT_ADDRESS

#: The longest wait an option may ask for, s (a day): time.sleep and the deadlines of longer
#: ones overflow, and none is meant.
MAX_WAIT_S = 86400.0


def add_foxglove_argument(parser, what: str) -> None:
    parser.add_argument(
        '--foxglove',
        nargs='?',
        const=DEFAULT_ADDRESS,
        metavar='HOST:PORT',
        help=f'{what}: a Foxglove WebSocket server on HOST:PORT (default {DEFAULT_ADDRESS}; '
        f'port 0 picks a free one)',
    )


def player_ids(text: str, option: str) -> list[int]:
    """Robot ids written '2,4,6'; ValueError naming the value for anything else."""
    ids = []
    for part in text.split(','):
        if not re.fullmatch(r'\s*[0-9]+\s*', part):
            raise ValueError(
                f'{option} {text!r}: {part.strip()!r} is not a robot id '
                f'(robot ids, comma-separated: 2,4,6)'
            )
        if int(part) in ids:
            raise ValueError(f'{option} {text!r}: robot {int(part)} given twice')
        ids.append(int(part))
    return ids


def check_ids_of(ids, robot_ids, option: str) -> None:
    """ValueError naming the first id that is no robot of the game."""
    robot_ids = sorted(int(r) for r in robot_ids)
    for rid in ids:
        if rid not in robot_ids:
            raise ValueError(
                f'{option}: robot {rid} is not in the game (robots {robot_ids[0]} to '
                f'{robot_ids[-1]})'
            )


def add_join_timeout_argument(parser, default: float) -> None:
    parser.add_argument(
        '--join-timeout',
        type=number(above=True, hi=MAX_WAIT_S),
        default=default,
        metavar='S',
        help=f'wall seconds to wait for the other host (default {default:g})',
    )


def number(lo: float = 0.0, *, above: bool = False, hi: float = math.inf):
    """An argparse type: a finite float at least lo (above lo if `above`) and at most hi; any
    other value is refused naming it (float() takes 'nan' and 'inf', which pass a bare
    `< 0` check: a NaN timeout never fires, a NaN rate never paces)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
        if not math.isfinite(value) or not (value > lo if above else value >= lo) or value > hi:
            bounds = f'{">" if above else ">="} {lo:g}'
            bounds += f' and <= {hi:g}' if hi < math.inf else ''
            raise argparse.ArgumentTypeError(f'{text}: must be a finite number {bounds}')
        return value

    return parse
