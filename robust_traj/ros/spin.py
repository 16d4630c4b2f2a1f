"""Running a node as a process until SIGINT or SIGTERM: the one shutdown path of every node.

``run_node`` installs its own SIGINT and SIGTERM handlers before ``rclpy.init`` (rclpy's are
not installed): a signal only sets a stop event, so a second one (a terminal's Ctrl-C
reaches the whole process group and ``ros2 launch`` forwards its own SIGINT: nodes get two,
often while already cleaning up) is harmless wherever it lands — during init, node
construction, spinning or the cleanup — and no KeyboardInterrupt is ever raised.  The
executor spins in steps of 0.1 s until the event is set; then, with the context still
valid: the node's ``drain`` hook (the recorder takes what is still queued), at most
``CALLBACK_GRACE`` s for callbacks still running in the executor's threads, ``stop(node)``
(the node's own threads; default ``node.stop()``), ``destroy_node`` and shutdown.  The
status is 0.

A callback still running after the grace (a solve in a worker of the planner's
MultiThreadedExecutor, which may take many seconds and cannot be interrupted) is not waited
for: its response could not be sent any more, and the interpreter would join its thread at
exit.  The process then leaves through ``os._exit`` once everything else is cleaned up.

A node that cannot be built from its parameters (a ValueError, e.g.
``InputError("publish_rate", ...)``, or rclpy's ParameterException: a value out of its
declared range) logs one line ``cannot start: ...`` and the process
exits with status 2, no traceback; any other error logs one line ``stopped by an error``
and exits with status 1, after the same cleanup.

``run_node`` owns the process's SIGINT and SIGTERM: when it returns they are ignored (the
process is exiting; a late signal must not kill it with -2 during the interpreter's
finalisation).  Call it from the main thread of a node's process only."""
from __future__ import annotations

import os
import signal
import sys
import threading
import traceback

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from . import entry

BAD_PARAMETERS = 2  # exit status of a node whose parameters are unusable
FAILED = 1  # exit status after an unexpected error
STOP_SIGNALS = entry.STOP_SIGNALS
SPIN_STEP = 0.1  # s: how long a stop signal may wait for the spin loop to notice it
CALLBACK_GRACE = 1.0  # s a running callback gets to finish after a stop signal


def _stop_node(node):
    stop = getattr(node, "stop", None)
    if stop is not None:
        stop()


def _where(exc) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    f = frames[-1]
    return f" at {os.path.basename(f.filename)}:{f.lineno}"


def _work_done(executor, timeout: float) -> bool:
    """True when no callback is running in ``executor`` (waiting up to ``timeout`` s)."""
    tracker = getattr(executor, "_work_tracker", None)  # rclpy's count of running callbacks
    if tracker is None:
        return True
    return tracker.wait(timeout) is not False


def run_node(make_node, args=None, threads=None, name=None, executor=None, drain=None,
             stop=_stop_node):
    """Build the node with ``make_node()`` after ``rclpy.init`` and spin it until SIGINT or
    SIGTERM; returns 0, or exits with status 2 (unusable parameters) or 1 (an error).

    ``threads(node)``: the MultiThreadedExecutor's thread count (at least 2, default 2);
    ``executor(node)``: another executor instead; ``name`` labels the log lines when the
    node could not be built (``node_label``: the name the node would have); a stop
    signal the entry point noted before (``entry.STOP``) stops at once, before
    ``rclpy.init``; ``drain(node, executor)``: runs once the stop signal came,
    with the executor and context still usable; ``stop(node)``: the node's own cleanup,
    before ``destroy_node`` (default: ``node.stop()`` when the node has one)."""
    stop_event = threading.Event()
    handler = lambda signum, frame: stop_event.set()  # noqa: E731
    for sig in STOP_SIGNALS:
        signal.signal(sig, handler)
    if entry.STOP.is_set():  # a stop came after the import, before these handlers
        entry.ignore_stop_signals()
        return 0
    label = node_label(args, name or entry.NODE_NAME or getattr(make_node, "__name__",
                                                                 "node"))
    run = _Built()
    status = 0
    abandoned = False  # a callback still runs: leave without joining its thread
    try:
        try:
            status = _build_and_spin(run, make_node, args, label, threads, executor, drain,
                                     stop_event)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception as exc:  # noqa: BLE001 - one line, the cleanup below, status 1
            _report(run.logger, label, f"stopped by an error: {exc!r}{_where(exc)}")
            status = FAILED
        finally:
            if run.ex is not None and not _work_done(run.ex, CALLBACK_GRACE):
                abandoned = True
            status = _cleanup(run.node, run.ex, stop, run.logger, label) or status
    except KeyboardInterrupt:  # only if a handler other than ours was installed meanwhile
        pass
    finally:
        entry.ignore_stop_signals()
    if abandoned and run.ex is not None and not _work_done(run.ex, 0.0):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    if status:
        sys.exit(status)
    return 0


class _Built:
    """What ``run_node`` has built so far, for its cleanup: the node, its executor and
    the logger of its lines."""
    node = ex = logger = None


def _build_and_spin(run: _Built, make_node, args, label, threads, executor, drain,
                    stop_event) -> int:
    """``rclpy.init``, the node and its executor (into ``run``; BAD_PARAMETERS when the
    node cannot be built from its parameters), spin until ``stop_event``, then
    ``drain``; the status."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    run.logger = rclpy.logging.get_logger(label)
    try:
        run.node = make_node()
        run.logger = run.node.get_logger()
        if executor is not None:
            run.ex = executor(run.node)
        else:
            n = max(2, int(threads(run.node))) if threads else 2
            run.ex = MultiThreadedExecutor(num_threads=n)
    except (ValueError, ParameterException) as exc:
        run.logger.error(f"cannot start: {exc}")
        return BAD_PARAMETERS
    run.ex.add_node(run.node)
    while not stop_event.is_set() and rclpy.ok():
        run.ex.spin_once(timeout_sec=SPIN_STEP)
    if drain is not None and rclpy.ok():
        drain(run.node, run.ex)
    return 0


def node_label(args, default: str) -> str:
    """The logger name the node will have: ``default`` (its built-in name), or the name
    and namespace the ROS arguments remap it to (``__node:=`` / ``__name:=``,
    ``__ns:=``), as in the node's own log lines (``ns.name``)."""
    argv = sys.argv[1:] if args is None else list(args)
    name, ns = default, ""
    for arg in argv:
        key, sep, value = str(arg).partition(":=")
        if not sep or not value:
            continue
        if key in ("__node", "__name"):
            name = value
        elif key == "__ns":
            ns = value.strip("/").replace("/", ".")
    return f"{ns}.{name}" if ns else name


def _report(logger, label, text):
    try:
        (logger or rclpy.logging.get_logger(label)).error(text)
    except Exception:  # noqa: BLE001 - logging already shut down
        print(f"[ERROR] [{label}]: {text}", file=sys.stderr, flush=True)


def _cleanup(node, ex, stop, logger, label) -> int:
    """The node's own stop, destroy_node, the executor, the context: each step runs
    whatever the previous one did; returns FAILED when one raised (after reporting it)."""
    status = 0
    steps = []
    if node is not None:
        steps += [("stop", lambda: stop(node)), ("destroy_node", node.destroy_node)]
    if ex is not None:
        steps.append(("executor shutdown", lambda: ex.shutdown(timeout_sec=0)))
    steps.append(("shutdown", rclpy.try_shutdown))
    for what, step in steps:
        try:
            step()
        except Exception as exc:  # noqa: BLE001
            _report(logger if what != "shutdown" else None, label,
                    f"{what} failed: {exc!r}{_where(exc)}")
            status = FAILED
    return status
