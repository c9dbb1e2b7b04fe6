"""One player robot: braking time, two-mode nominal controller, robust ECBF constraints and the
OSQP safety QP."""

from pathlib import Path

import rlgl_doll
from rlgl_player.kernel_cache import use_kernel_cache

#: What this package's kernels are compiled from (rlgl_player.kernel_cache).
KERNEL_SOURCES = (Path(rlgl_doll.__file__).parent, Path(__file__).parent)
use_kernel_cache(KERNEL_SOURCES)
