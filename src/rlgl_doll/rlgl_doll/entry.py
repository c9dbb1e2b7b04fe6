"""The `main` of every rlgl node executable (`ros2 run rlgl_doll doll`, ...)."""
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException


def run_node(make_node, args=None, until=None, after=None) -> int:
    """Spin the node make_node() returns until Ctrl-C (or until(node) holds), then after(node).

    Bad parameters (a ValueError while the node is made, or rclpy's own parameter errors, such
    as an integer given for a double) end it with the message, exit code 2.
    """
    rclpy.init(args=args)
    try:
        node = make_node()
    except (ValueError, ParameterException) as exc:
        print(f'{make_node.__name__}: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        while rclpy.ok() and not (until is not None and until(node)):
            rclpy.spin_once(node, timeout_sec=0.1)
        if after is not None:
            after(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
