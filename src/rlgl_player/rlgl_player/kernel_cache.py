"""Where numba keeps the compiled kernels: one directory per version of the sources they are
compiled from.

numba checks a cached kernel against its own file only. A kernel keeps the functions it calls
and the constants it reads from other modules as they were when it was compiled: after an edit
of ``barriers.pair_row`` (eq:second-const), ``controller.step_rows`` went on using the old row
(numba's documented limitation, numba/numba#1833). So the digest of every source the kernels
may read names their cache directory: any edit of those sources compiles the kernels afresh
(about 20 s for a game's), and nothing stale is ever loaded.

``$RLGL_KERNEL_CACHE`` (``./rlgl`` sets the workspace's ``build/kernels``; by default
``$XDG_CACHE_HOME/rlgl/kernels``, or ``~/.cache/rlgl/kernels``) holds the directories; deleting
it is always safe. Every edit leaves a new directory (2-5 MB): the ones of other versions beyond
the ``KEEP`` most recently used are deleted once unused for ``PRUNE_AFTER`` (a process of such a
version may still run; numba makes a directory again if it saves into one that is gone). This
replaces ``NUMBA_CACHE_DIR`` in the process's environment, and numba re-reads its settings from
the environment (settings made in code before rlgl is imported are lost). Where the directory
cannot be written, numba would cache beside the sources again, with the very staleness above: a
directory of the process's own is used instead, with a warning, and every kernel is compiled.
"""

import atexit
import contextlib
import hashlib
import os
import re
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

KEEP = 4  # versions kept beside the one in use, however long unused (switching branches)
PRUNE_AFTER = 3600.0  # seconds unused after which another version's directory may go
_DIGEST = re.compile(r'[0-9a-f]{16}')  # kernel_cache_dir's names: nothing else is ever deleted


def kernel_cache_dir(sources) -> Path:
    """The cache directory of kernels compiled from the .py files under the directories
    ``sources``."""
    digest = hashlib.sha256()
    for root in sources:
        root = Path(root)
        for path in sorted(root.rglob('*.py')):
            digest.update(f'{root.name}/{path.relative_to(root)}\0'.encode())
            digest.update(path.read_bytes())
    base = os.environ.get('RLGL_KERNEL_CACHE') or Path(
        os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache', 'rlgl', 'kernels'
    )
    return Path(base) / digest.hexdigest()[:16]


def use_kernel_cache(sources) -> Path:
    """Kernels decorated from now on in this process cache under ``kernel_cache_dir(sources)``
    (numba reads the directory when a kernel is decorated)."""
    path = kernel_cache_dir(sources)
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError as exc:
        own = Path(tempfile.mkdtemp(prefix='rlgl-kernels-'))
        atexit.register(shutil.rmtree, own, ignore_errors=True)
        warnings.warn(
            f'kernel cache {path} cannot be written ({exc}): compiling every kernel into {own}, '
            f'for this process only (set RLGL_KERNEL_CACHE to a writable directory)',
            stacklevel=2,
        )
        path = own
    else:
        with contextlib.suppress(OSError):  # writable, yet perhaps another user's
            os.utime(path)  # its last use, for prune_kernel_caches
        prune_kernel_caches(path)
    os.environ['NUMBA_CACHE_DIR'] = str(path)
    if 'numba' in sys.modules:
        sys.modules['numba'].core.config.reload_config()
    return path


def prune_kernel_caches(path: Path, keep: int = KEEP, unused_for: float = PRUNE_AFTER) -> list:
    """Delete the directories of other versions beside ``path`` beyond the ``keep`` most recently
    used (last modified), unless used within ``unused_for`` seconds; the ones deleted."""
    used = {}
    for other in path.parent.iterdir():
        if other != path and _DIGEST.fullmatch(other.name):
            with contextlib.suppress(OSError):  # another process may be pruning too
                if other.is_dir():
                    used[other] = other.stat().st_mtime
    now = time.time()
    old = sorted(used, key=used.get, reverse=True)[keep:]
    old = [other for other in old if now - used[other] > unused_for]
    for other in old:
        shutil.rmtree(other, ignore_errors=True)
    return old
