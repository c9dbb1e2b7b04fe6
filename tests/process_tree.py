"""The processes below a process, from /proc: what a test checks is gone once it is stopped."""

import contextlib
from pathlib import Path


def descendants(pid: int) -> set[int]:
    """Every living process below pid (its children's children too), from /proc."""
    found, todo = set(), [pid]
    while todo:
        for task in Path(f'/proc/{todo.pop()}/task').glob('*'):
            with contextlib.suppress(OSError):
                children = {int(c) for c in (task / 'children').read_text().split()}
                todo += children - found
                found |= children
    return found


def command_line(pid: int) -> bytes:
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes()
    except OSError:
        return b''


def alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != 'Z'  # a zombie has ended
