"""The console entry points of the nodes and of ``execute_plan``.

Importing a node's module takes about a second (rclpy, casadi, numpy).  A Ctrl-C in that
time would interrupt the import with a ``KeyboardInterrupt`` traceback.  Here SIGINT and
SIGTERM are caught before anything heavy is imported: a stop signal that arrives before
the node's own handlers are installed (``spin.run_node``, its first step) ends the
process with status 0 and nothing printed."""
from __future__ import annotations

import importlib
import signal


def _early_stop(signum, frame):
    raise SystemExit(0)


def _run(module: str):
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _early_stop)
    return importlib.import_module(f"robust_traj.ros.{module}").main()


def planner_node():
    return _run("planner_node")


def plant_node():
    return _run("plant_node")


def bag_recorder():
    return _run("recorder_node")


def execute_plan():
    return _run("execute_plan")
