"""The console entry points of the nodes and of ``execute_plan``.

Importing a node's module takes about a second (rclpy, casadi, numpy).  Python's own
Ctrl-C handler would interrupt that import with a ``KeyboardInterrupt`` traceback, and a
second signal while the interpreter finalises (its handlers are reset to the default
then) would kill the process with status -2.  Here SIGINT and SIGTERM are caught before
anything heavy is imported, and, for the nodes, a stop signal only sets ``STOP``: nothing
is raised into the import (an exception raised there can land in a library's bare
``except:``, a ``__del__`` or a C extension's initialisation).  Once the import is done a
stop that came meanwhile ends the process with status 0, nothing printed; one that comes
after it, before ``spin.run_node`` has installed its own handlers, is found there (it
takes ``STOP`` as its stop event).  After a stop the two signals are ignored, so that
further ones (a terminal's Ctrl-C reaches the whole group, ``ros2 launch`` forwards its
own) cannot disturb the exit.

What no package code can cover is the interpreter's own start-up before this module runs
(the ``.pth`` files of site-packages, the PyPI ROS wheels' re-exec with LD_LIBRARY_PATH
set): tens of milliseconds, where Python's defaults apply.

``execute_plan`` (a command, not a node) keeps the raising form: a stop signal during its
import ends it with status 0 at once."""
from __future__ import annotations

import importlib
import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
STOP = threading.Event()  # a stop signal came before run_node's own handlers
_stop_signals = []  # the stop signals that came before the node's own handlers
NODE_NAME = ""  # the built-in name of the node this process runs (spin.run_node's label)
NODE_NAMES = {"planner_node": "planner", "plant_node": "plant",
              "recorder_node": "bag_recorder"}


def ignore_stop_signals():
    """SIGINT and SIGTERM ignored from now on: the process is exiting (a late signal must
    not kill it with -2, nor raise into the interpreter's finalisation)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def _note_stop(signum, frame):
    _stop_signals.append(signum)
    STOP.set()


def _early_stop(signum, frame):
    _note_stop(signum, frame)
    ignore_stop_signals()
    raise SystemExit(0)


def _run(module: str, raising: bool = False):
    """Import ``module`` (``robust_traj.ros.<module>``, or a dotted path) and run its
    ``main``, unless a stop signal came during the import (status 0 then).  ``raising``:
    the signal raises SystemExit(0) into the import instead of only being noted; that
    SystemExit can still be swallowed (a bare ``except:``, as casadi's module code has
    around its optional imports), so the noted signal is honoured after the import too."""
    global NODE_NAME
    for sig in STOP_SIGNALS:
        signal.signal(sig, _early_stop if raising else _note_stop)
    NODE_NAME = NODE_NAMES.get(module, "")
    mod = importlib.import_module(module if "." in module else f"robust_traj.ros.{module}")
    if _stop_signals:
        ignore_stop_signals()
        return 0
    return mod.main()


def planner_node():
    return _run("planner_node")


def plant_node():
    return _run("plant_node")


def bag_recorder():
    return _run("recorder_node")


def execute_plan():
    return _run("execute_plan", raising=True)
