"""The game as a whole. Sub-packages by what they may import:

- ``core``: no rclpy: numpy, scipy, numba (scenario, dynamics, referee, engine, summary);
- ``offline``: core plus rosbags, mcap and matplotlib (bags written, read back, figures), no
  rclpy;
- ``ros``: the rclpy shells (world node, recorder, launcher, replay, echo, markers);
- ``cli``: one module per ./rlgl command, holding its ``main``.
"""

# First: rlgl_player sets where every kernel, the core's too, is cached (rlgl_player.kernel_cache).
import rlgl_player  # noqa: F401
