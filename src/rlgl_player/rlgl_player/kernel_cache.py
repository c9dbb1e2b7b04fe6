"""Where numba keeps the compiled kernels: one directory per version of the sources they are
compiled from.

numba checks a cached kernel against its own file only. A kernel keeps the functions it calls
and the constants it reads from other modules as they were when it was compiled: after an edit
of ``barriers.pair_row`` (eq:second-const), ``controller.step_rows`` went on using the old row
(numba's documented limitation, numba/numba#1833). So the digest of every source the kernels
may read names their cache directory: any edit of those sources compiles the kernels afresh
(about 20 s for a game's), and nothing stale is ever loaded.

``$RLGL_KERNEL_CACHE`` (``./rlgl`` sets the workspace's ``build/kernels``; by default
``$XDG_CACHE_HOME/rlgl/kernels``, or ``~/.cache/rlgl/kernels``) holds the directories; deleting it
is always safe. This replaces ``NUMBA_CACHE_DIR`` in the process's environment, and numba
re-reads its settings from the environment (settings made in code before rlgl is imported are
lost). Where the directory cannot be written, numba would cache beside the sources again, with
the very staleness above: a directory of the process's own is used instead, with a warning, and
every kernel is compiled.
"""

import atexit
import hashlib
import os
import shutil
import sys
import tempfile
import warnings
from pathlib import Path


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
    os.environ['NUMBA_CACHE_DIR'] = str(path)
    if 'numba' in sys.modules:
        sys.modules['numba'].core.config.reload_config()
    return path
