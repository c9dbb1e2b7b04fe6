"""Subcommands of ./rlgl that run inside the built workspace (set-up is ./rlgl's job)."""
import sys


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command, rest = argv[0], argv[1:]
    if command == 'run':
        from rlgl_world.launcher import main as run
        return run(rest)
    if command == 'sim':
        from rlgl_world.engine import main as sim
        return sim(rest)
    if command == 'echo':
        from rlgl_world.echo import main as echo
        return echo(rest)
    if command == 'analyze':
        from rlgl_world.analysis import main as analyze
        return analyze(rest)
    if command == 'replay':
        from rlgl_world.replay import main as replay
        return replay(rest)
    if command == 'bench':
        from rlgl_world.bench import main as bench
        return bench(rest)
    raise SystemExit(f'rlgl: no such command {command!r}')


if __name__ == '__main__':
    sys.exit(main())
