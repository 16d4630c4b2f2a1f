"""Ctrl-C and SIGTERM at any moment of a node's start-up: planner_node, plant_node and
bag_recorder (the console scripts), each in a session of its own, get SIGINT to their
process group once, twice 50 ms apart, or SIGTERM, at a spread of delays covering the
import, ``rclpy.init``, the node's construction and its first spins: exit status 0 and
nothing FORBIDDEN in the output.

The delays count from the moment the package's entry point has taken SIGTERM
(/proc/PID/status ``SigCgt``: Python itself never catches SIGTERM), i.e. after the
interpreter's own start-up (site-packages' ``.pth`` files, the ROS wheels' re-exec), where
no package code runs yet and Python's defaults apply.  Also: the ``cannot start`` line of
a node that cannot be built carries the node's name."""
from __future__ import annotations

import signal
import time

import pytest

from ros_support import NodeProcess, pick_domain_id, ros_env, wait_for_proc
from test_shutdown import assert_exits_cleanly, start_node

pytestmark = pytest.mark.ros

EXECUTABLES = ("planner_node", "plant_node", "bag_recorder")
DELAYS = (0.0, 0.05, 0.3, 0.7, 1.0, 1.5, 2.0, 3.0, 3.5)  # s after the entry point's handler
PATTERNS = {"once": [signal.SIGINT], "twice-50ms": [signal.SIGINT, signal.SIGINT],
            "sigterm": [signal.SIGTERM]}
FAST = {(0.05, "twice-50ms"), (1.0, "twice-50ms"), (2.0, "once")}
_DOMAIN = []


def domain() -> int:
    """One guarded domain for the whole module (the nodes only start and stop)."""
    if not _DOMAIN:
        _DOMAIN.append(pick_domain_id())
    return _DOMAIN[0]


def entry_caught_sigterm(pid: int, timeout: float = 30.0) -> bool:
    """True once process ``pid`` catches SIGTERM (the entry point's handler is in place)."""
    bit = 1 << (signal.SIGTERM - 1)

    def caught(status):
        return bool(next(int(line.split()[1], 16) for line in status.splitlines()
                         if line.startswith("SigCgt:")) & bit)
    return wait_for_proc(pid, "status", caught, timeout, poll=0.002)


CASES = [pytest.param(exe, delay, pattern, id=f"{exe}-{delay}s-{pattern}",
                      marks=() if (delay, pattern) in FAST else pytest.mark.slow)
         for exe in EXECUTABLES for delay in DELAYS for pattern in PATTERNS]


@pytest.mark.parametrize("executable, delay, pattern", CASES)
def test_a_stop_signal_during_start_up_exits_0_cleanly(tmp_path, executable, delay,
                                                       pattern):
    """``pattern`` sent ``delay`` s into the node's start-up: status 0 within
    test_shutdown.EXIT_BOUND, no traceback, no "Exception ignored", no
    KeyboardInterrupt."""
    proc = start_node(executable, tmp_path, domain())
    try:
        assert entry_caught_sigterm(proc.proc.pid), proc.output()
        time.sleep(delay)
        for i, sig in enumerate(PATTERNS[pattern]):
            if i:
                time.sleep(0.05)
            proc.send_signal(sig)
    except BaseException:
        proc.stop()
        raise
    assert_exits_cleanly(proc)


@pytest.mark.parametrize("executable, args, label", [
    ("planner_node", ["-p", "tolerance:=0"], "[planner]"),
    ("plant_node", ["-r", "__node:=crane_sim", "-r", "__ns:=/lab", "-p",
                    "start_tolerance:=0"], "[lab.crane_sim]"),
], ids=["planner", "plant-remapped"])
def test_cannot_start_lines_carry_the_node_name(tmp_path, executable, args, label):
    """A node that cannot be built logs ``cannot start`` under the name it would have had
    (its built-in name, or the remapped name and namespace), not its class name."""
    proc = NodeProcess(executable, args, ros_env(domain()), tmp_path / "node.log")
    try:
        code = proc.proc.wait(timeout=60)
    finally:
        proc.stop()
    text = proc.log_path.read_text()
    assert code == 2, text
    assert f"{label}: cannot start" in text, text
