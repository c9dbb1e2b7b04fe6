"""The game as a whole. Sub-packages by what they may import:

- ``core``: no rclpy: numpy, scipy, numba (scenario, dynamics, referee, engine, summary);
- ``offline``: core plus rosbags, mcap and matplotlib (bags written, read back, figures), no
  rclpy;
- ``ros``: the rclpy shells (world node, recorder, launcher, replay, echo, markers);
- ``cli``: one module per ./rlgl command, holding its ``main``.
"""

from pathlib import Path

import rlgl_player
from rlgl_player.kernel_cache import use_kernel_cache

# The core's kernels read the player's and the doll's modules too (rlgl_player.kernel_cache).
use_kernel_cache((*rlgl_player.KERNEL_SOURCES, Path(__file__).parent / 'core'))
