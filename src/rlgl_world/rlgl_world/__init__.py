"""The game as a whole. Sub-packages by what they may import:

- ``core``: numpy, scipy and osqp only (scenario, dynamics, referee, engine, summary);
- ``offline``: core plus rosbags, mcap and matplotlib (bags written, read back, figures), no
  rclpy;
- ``ros``: the rclpy shells (world node, recorder, launcher, replay, echo, markers);
- ``cli``: one module per ./rlgl command, holding its ``main``.
"""
