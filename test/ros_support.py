"""Real ROS processes for the tests: nodes started as separate processes on this machine
(LOCALHOST discovery, a domain id of their own), stopped with SIGINT to their group."""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def ros_env(domain_id: int) -> dict:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_LOG_DIR", str(Path(env.get("TMPDIR", "/tmp")) / "robust_traj_ros_log"))
    env["PYTHONUNBUFFERED"] = "1"
    return env


def pick_domain_id() -> int:
    return random.Random(os.getpid() ^ time.time_ns()).randint(1, 100)


class NodeProcess:
    """``executable`` (a console script of the venv) with ROS arguments; its output goes
    to ``log_path``."""

    def __init__(self, executable: str, ros_args: list, env: dict, log_path: Path):
        self.log_path = Path(log_path)
        self.log = open(self.log_path, "w")
        self.proc = subprocess.Popen([str(BIN / executable), "--ros-args", *ros_args],
                                     env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                     start_new_session=True, cwd=str(ROOT))

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        self.log.flush()
        return self.log_path.read_text()

    def stop(self, timeout: float = 10.0) -> int:
        if self.alive():
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
        self.log.close()
        return self.proc.returncode


def spin_until(node, predicate, timeout: float):
    """Spin ``node`` until ``predicate()`` is true; returns its last value."""
    import rclpy
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        rclpy.spin_once(node, timeout_sec=0.05)
    return predicate()


def call(node, client, request, timeout: float = 120.0):
    import rclpy
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        raise TimeoutError(f"no answer within {timeout} s")
    return future.result()
