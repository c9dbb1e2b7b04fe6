"""Fast DDS's shared-memory files in /dev/shm whose process is gone.

A participant's segment `fastrtps_<16 hex>` and a transport port `fastrtps_port<N>` each have
lock files (`_el` or `_sl` appended) that their processes hold flock'ed while they live. A
process killed with SIGKILL leaves them behind, unless a living participant had mapped its
segment (Fast DDS's watchdog in that one removes it). The suite kills launchers and workers on
purpose; it removes what they left, and nothing that was there before it started.

Whether a lock is held is read from /proc/locks, without taking it: Fast DDS's own protocol
(open, flock, check the file is still there) then never meets a lock of ours, and a file
younger than `min_age` seconds is left alone, since its process may not have locked it yet.
"""

import contextlib
import os
import re
import time
from pathlib import Path

SHM = Path('/dev/shm')
_LOCK = re.compile(r'^fastrtps_(?:[0-9a-f]{16}|port\d+)_(?:el|sl)$')


def fastdds_files(shm: Path = SHM) -> set[str]:
    return {p.name for p in shm.glob('fastrtps_*')} | {p.name for p in shm.glob('sem.fastrtps_*')}


def lock_holders(shm: Path = SHM) -> dict[int, set[int]]:
    """{inode: pids holding a lock on it} for the files of shm's file system (/proc/locks)."""
    device = os.stat(shm).st_dev
    device = f'{os.major(device):02x}:{os.minor(device):02x}'
    holders = {}
    for line in Path('/proc/locks').read_text().splitlines():
        fields = [f for f in line.split() if f != '->']  # '->': a waiter, listed too
        major, minor, inode = fields[5].split(':')
        if f'{major}:{minor}' == device:
            holders.setdefault(int(inode), set()).add(int(fields[4]))
    return holders


def remove_abandoned(
    keep: set[str] = frozenset(), only=None, min_age: float = 10.0, shm: Path = SHM
) -> list[str]:
    """Remove the files of every segment and port (of those named in only, if given) none of
    whose lock files anybody holds or was made less than min_age seconds ago, but those with a
    file named in keep; the names removed."""
    groups = {}  # segment or port -> its lock files
    with os.scandir(shm) as entries:
        for entry in entries:
            if _LOCK.match(entry.name):
                groups.setdefault(entry.name[:-3], []).append(entry)
    removed = []
    for base, locks in sorted(groups.items()):
        names = {base, *(lock.name for lock in locks)}
        if (only is not None and base not in only) or names & keep:
            continue
        holders = lock_holders(shm)  # read again for each: the window to a new holder stays short
        try:
            if any(
                lock.inode() in holders or time.time() - lock.stat().st_mtime < min_age
                for lock in locks
            ):
                continue
        except FileNotFoundError:  # removed meanwhile (by Fast DDS's watchdog in a peer)
            continue
        for name in (*sorted(names), f'sem.{base}_mutex'):
            with contextlib.suppress(OSError):  # gone, or another user's
                (shm / name).unlink()
                removed.append(name)
    return removed
