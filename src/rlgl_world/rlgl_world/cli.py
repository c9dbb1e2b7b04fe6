"""Subcommands of ./rlgl that run inside the built workspace (set-up is ./rlgl's job)."""
import importlib
import sys

COMMANDS = {'run': 'launcher', 'sim': 'engine', 'echo': 'echo', 'analyze': 'analysis', 'replay': 'replay',
            'bench': 'bench'}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        raise SystemExit(f'rlgl: no such command {command!r}')
    return importlib.import_module(f'rlgl_world.{COMMANDS[command]}').main(rest)


if __name__ == '__main__':
    sys.exit(main())
