"""Real ROS processes for the tests: nodes started as separate processes on this machine
(LOCALHOST discovery, a domain id of their own), stopped with SIGINT to their group."""
from __future__ import annotations

import os
import random
import time
from pathlib import Path

from robust_traj.ros.processes import NodeProcess as _NodeProcess

ROOT = Path(__file__).resolve().parent.parent


def ros_env(domain_id: int) -> dict:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_LOG_DIR", str(Path(env.get("TMPDIR", "/tmp")) / "robust_traj_ros_log"))
    env["PYTHONUNBUFFERED"] = "1"
    return env


def pick_domain_id() -> int:
    return random.Random(os.getpid() ^ time.time_ns()).randint(1, 100)


class NodeProcess(_NodeProcess):
    """The package's NodeProcess, run from the repository root."""

    def __init__(self, executable: str, ros_args: list, env: dict, log_path: Path):
        super().__init__(executable, ros_args, env, log_path, cwd=str(ROOT))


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
