"""Running a node until SIGINT: a MultiThreadedExecutor, then ``node.stop()`` (the node's
own threads), ``destroy_node`` and shutdown, whatever happened."""
from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor


def run_node(make_node, args=None, threads=None):
    """``make_node()`` builds the node after ``rclpy.init``; ``threads(node)`` gives the
    executor's thread count (default 2)."""
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        n = max(2, int(threads(node))) if threads else 2
        executor = MultiThreadedExecutor(num_threads=n)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
