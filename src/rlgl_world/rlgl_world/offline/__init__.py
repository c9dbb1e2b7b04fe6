"""Bags written (the recorder's writer process), read back and drawn, with rosbags, mcap and
matplotlib: no rclpy."""
