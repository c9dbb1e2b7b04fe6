"""./rlgl sweep: N seeded games of the paper scenario in the in-process engine, in parallel over
the cores, with one table per barrier family."""

import argparse
import json
import multiprocessing
import os
import signal
import sys

from tqdm import tqdm

from rlgl_player.params import BARRIERS
from rlgl_world.core import sweep
from rlgl_world.core.scenario_file import load_scenario
from rlgl_world.ros.launcher import StopRequested, StopSignals

#: How often the sweep looks for a Ctrl-C or SIGTERM while it waits for the next game, s.
STOP_POLL_S = 0.2


def _play(task):
    return sweep.play(*task)


def _worker_signals():
    """A worker's: Ctrl-C reaches the whole process group, and the sweep's own process ends the
    pool (with SIGTERM, which ends a worker at once and without a traceback)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='rlgl sweep', description=__doc__.split('\n\n')[0])
    parser.add_argument(
        '--seeds', type=int, required=True, metavar='N', help='play seeds 0 .. N-1 of each family'
    )
    parser.add_argument(
        '--barrier', choices=BARRIERS, help='only this barrier family (default: both)'
    )
    parser.add_argument('--robots', type=int, help="number of robots (default: the scenario's)")
    parser.add_argument('--scenario', help="scenario YAML file (default: the paper's)")
    parser.add_argument(
        '--processes',
        type=int,
        default=os.cpu_count() or 1,
        help='games played at once (default: one per core)',
    )
    parser.add_argument(
        '--out', metavar='FILE', help="also write every game's record to FILE, one JSON a line"
    )
    parser.add_argument(
        '--json', action='store_true', help='print one JSON object per family instead of tables'
    )
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    args = parser.parse_args(argv)
    families = (args.barrier,) if args.barrier else BARRIERS
    try:
        if args.seeds < 1:
            raise ValueError(f'--seeds {args.seeds}: must be >= 1')
        if args.processes < 1:
            raise ValueError(f'--processes {args.processes}: must be >= 1')
        for barrier in families:  # a bad scenario or --robots is refused before any game
            load_scenario(args.scenario, 0, args.robots, None, barrier)
        # 'x': a file that exists, or appears meanwhile, is never overwritten
        out = open(args.out, 'x', encoding='utf-8') if args.out else None  # noqa: SIM115
    except FileExistsError:
        print(
            f'rlgl sweep: --out {args.out}: exists already (a sweep never overwrites one)',
            file=sys.stderr,
        )
        return 2
    except OSError as exc:
        print(
            f'rlgl sweep: --out {args.out}: cannot be written ({exc.strerror or exc})',
            file=sys.stderr,
        )
        return 2
    except ValueError as exc:
        print(f'rlgl sweep: {exc}', file=sys.stderr)
        return 2
    # the braking family's games are the longer ones: start them first
    order = sorted(families, key=lambda b: b != 'braking')
    tasks = [(b, seed, args.robots, args.scenario) for b in order for seed in range(args.seeds)]
    records = []
    bar = tqdm(total=len(tasks), unit='game', desc='sweep', disable=args.no_progress)
    try:
        # a worker forks with the recording handler, harmless, until its initializer runs
        with (
            StopSignals.installed(),
            multiprocessing.get_context('fork').Pool(
                min(args.processes, len(tasks)), initializer=_worker_signals
            ) as pool,
        ):
            games = pool.imap_unordered(_play, tasks)
            while len(records) < len(tasks):
                StopSignals.check()
                try:
                    record = games.next(timeout=STOP_POLL_S)
                except multiprocessing.TimeoutError:
                    continue
                if out is not None:
                    out.write(json.dumps(record, allow_nan=False) + '\n')
                    out.flush()
                records.append(record)
                bar.update(1)
    except StopRequested as stop:
        kept = f'; their records are in {args.out}' if out is not None else ''
        print(
            f'rlgl sweep: interrupted by {stop} after {len(records)} of {len(tasks)} games{kept}',
            file=sys.stderr,
        )
        return 128 + stop.signum
    finally:
        bar.close()
        if out is not None:
            out.close()
    seeds = list(range(args.seeds))
    tables = [sweep.table(records, b) for b in families]
    if args.json:
        for t in tables:
            print(json.dumps(t, allow_nan=False))
    else:
        print('\n\n'.join(sweep.format_table(t, seeds) for t in tables))
    return 0


if __name__ == '__main__':
    sys.exit(main())
