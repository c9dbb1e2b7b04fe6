"""Fast DDS's shared-memory files in /dev/shm whose process is gone.

A participant's segment `fastrtps_<16 hex>` and a transport port `fastrtps_port<N>` each have a
lock file (`_el` or `_sl` appended) that their processes hold flock'ed while they live. A
process killed with SIGKILL leaves them behind (Fast DDS's `fastdds shm clean` removes such
ones, of any process). The suite kills launchers and workers on purpose; it removes what they
left, and nothing that was there before it started.
"""

import contextlib
import fcntl
import re
from pathlib import Path

SHM = Path('/dev/shm')
_LOCK = re.compile(r'^fastrtps_(?:[0-9a-f]{16}|port\d+)_(?:el|sl)$')


def fastdds_files(shm: Path = SHM) -> set[str]:
    return {p.name for p in shm.glob('fastrtps_*')} | {p.name for p in shm.glob('sem.fastrtps_*')}


def _locked(path: Path) -> bool:
    try:
        with open(path, 'rb') as lock:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:  # gone meanwhile: nobody holds it either
        return False
    return False


def remove_abandoned(keep: set[str] = frozenset(), shm: Path = SHM) -> list[str]:
    """Remove the files of every segment and port none of whose locks anybody holds, but those
    named in keep; the names removed."""
    locks = {}  # segment or port -> its lock files
    for path in shm.glob('fastrtps_*'):
        if _LOCK.match(path.name):
            locks.setdefault(path.name[:-3], []).append(path)
    removed = []
    for base, files in sorted(locks.items()):
        if base in keep or any(f.name in keep for f in files) or any(map(_locked, files)):
            continue
        for name in (*(f.name for f in files), base, f'sem.{base}_mutex'):
            with contextlib.suppress(FileNotFoundError):
                (shm / name).unlink()
                removed.append(name)
    return removed
