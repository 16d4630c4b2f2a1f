"""Running a node until SIGINT: a MultiThreadedExecutor, then ``node.stop()`` (the node's
own threads), ``destroy_node`` and shutdown, whatever happened.  A node that cannot be
built from its parameters (a ValueError, e.g. ``InputError("publish_rate", ...)``) logs
one line naming the parameter and the process exits with status 2, no traceback."""
from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

BAD_PARAMETERS = 2  # exit status of a node whose parameters are unusable


def run_node(make_node, args=None, threads=None, name=None):
    """``make_node()`` builds the node after ``rclpy.init``; ``threads(node)`` gives the
    executor's thread count (default 2); ``name`` labels the error line."""
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = make_node()
        n = max(2, int(threads(node))) if threads else 2
        executor = MultiThreadedExecutor(num_threads=n)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        if node is not None:  # not a construction error
            raise
        label = name or getattr(make_node, "__name__", "node")
        rclpy.logging.get_logger(label).error(f"cannot start: {exc}")
        status = BAD_PARAMETERS
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if status:
        sys.exit(status)
