"""One player robot: braking time, two-mode nominal controller, robust ECBF constraints and the
OSQP safety QP."""

import importlib.util
from pathlib import Path

import rlgl_doll
from rlgl_player.kernel_cache import use_kernel_cache

# What the kernels are compiled from (rlgl_player.kernel_cache): the world's core compiles in this
# package's functions, so one digest covers it too, found without importing it (it imports us).
_world = importlib.util.find_spec('rlgl_world')
KERNEL_SOURCES = (Path(rlgl_doll.__file__).parent, Path(__file__).parent) + (
    (Path(_world.origin).parent / 'core',) if _world is not None else ()
)
use_kernel_cache(KERNEL_SOURCES)
