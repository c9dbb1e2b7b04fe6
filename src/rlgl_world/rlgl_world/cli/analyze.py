"""./rlgl analyze BAG [--json] [--figures DIR]: the summary of a recorded game, and its figures."""

import argparse
import json
import sys
import tempfile
from pathlib import Path

from rlgl_world.core.summary import format_summary, summarize
from rlgl_world.offline.recording import BadBag, load


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog='rlgl analyze',
        description='Summarize a recorded game (a rosbag2 MCAP bag written by ./rlgl run): who '
        'was '
        'eliminated or finished and when, the barrier minima recomputed from the recorded '
        "states, violations, disk overlaps, QP outcomes; optionally the paper's figures.",
    )
    parser.add_argument('bag', help='bag directory (or its .mcap file)')
    parser.add_argument('--json', action='store_true', help='print the summary as one JSON object')
    parser.add_argument(
        '--figures',
        metavar='DIR',
        help="write the paper's figures (PNG) and an animation (GIF) to DIR",
    )
    parser.add_argument('--no-gif', action='store_true', help='with --figures: skip the animation')
    args = parser.parse_args(argv)
    if args.figures:  # before the bag, whose reading can take minutes
        try:
            Path(args.figures).mkdir(parents=True, exist_ok=True)
            tempfile.TemporaryFile(dir=args.figures).close()
        except OSError as exc:
            print(
                f'rlgl analyze: --figures {args.figures}: not a directory that can be written '
                f'({exc.strerror or exc})',
                file=sys.stderr,
            )
            return 2
    try:
        game = load(args.bag)
    except BadBag as exc:
        print(f'rlgl analyze: error: {exc}', file=sys.stderr)
        return 2
    if not game.complete:
        print(
            f'warning: {game.source}: {"; ".join(game.notes)}; analysed up to its last '
            f'readable message: {game.n_states} states, up to sim time t = {game.t[-1]:.2f} s '
            f'(step {game.steps[-1]})',
            file=sys.stderr,
        )
    summary = summarize(game)
    if args.figures:
        from rlgl_world.offline.figures import make_figures

        written = make_figures(game, args.figures, gif=not args.no_gif)
        summary['figures'] = {name: str(path) for name, path in written.items()}
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(format_summary(summary))
        if args.figures:
            print(
                f'figures ({len(summary["figures"])}) in {args.figures}: '
                + ', '.join(Path(p).name for p in summary['figures'].values())
            )
    return 0
