"""The processes below a process, from /proc: what a test checks is gone once it is stopped."""

import contextlib
import os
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


def _stat(pid: int) -> list[str]:
    """The fields of /proc/pid/stat after the command's name (state, ppid, pgrp, session, ...);
    [] for a process that is gone."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return []


def alive(pid: int) -> bool:
    fields = _stat(pid)
    return bool(fields) and fields[0] != 'Z'  # a zombie has ended


def session_processes(session: int) -> list[int]:
    """The processes of a session (e.g. of a command started with start_new_session=True)."""
    pids = (int(pid) for pid in os.listdir('/proc') if pid.isdigit())
    return [pid for pid in pids if _stat(pid)[3:4] == [str(session)]]
