"""The console entry points of the nodes and of ``execute_plan``.

Importing a node's module takes about a second (rclpy, casadi, numpy).  A Ctrl-C in that
time would interrupt the import with a ``KeyboardInterrupt`` traceback.  Here SIGINT and
SIGTERM are caught before anything heavy is imported: a stop signal that arrives before
the node's own handlers are installed (``spin.run_node``, its first step) ends the
process with status 0 and nothing printed."""
from __future__ import annotations

import importlib
import signal


_stop_signals = []  # the stop signals that came before the node's own handlers


def _early_stop(signum, frame):
    _stop_signals.append(signum)
    raise SystemExit(0)


def _run(module: str):
    """Import ``module`` (``robust_traj.ros.<module>``, or a dotted path) and run its
    ``main``, unless a stop signal came during the import.  The SystemExit the signal
    raises can land where a library catches everything (a bare ``except:``, as casadi's
    module code has around its optional imports, or C code that clears the error of an
    optional import) and be swallowed there: the import then completes, and the signal
    is honoured here instead of being lost (the node would run on, deaf to it)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _early_stop)
    mod = importlib.import_module(module if "." in module else f"robust_traj.ros.{module}")
    if _stop_signals:
        return 0
    return mod.main()


def planner_node():
    return _run("planner_node")


def plant_node():
    return _run("plant_node")


def bag_recorder():
    return _run("recorder_node")


def execute_plan():
    return _run("execute_plan")
