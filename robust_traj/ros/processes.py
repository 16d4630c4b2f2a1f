"""A ROS node as a separate process: started in a session of its own, its output to a log
file, stopped with SIGINT to its process group (SIGKILL after a timeout).  Used by the
demo, the tests and the benchmarks; no rclpy import."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

BIN = Path(sys.executable).parent


class NodeProcess:
    """``executable`` (a console script next to this Python) with ROS arguments; when the
    script is not installed, ``python -m robust_traj.ros.<module>`` instead."""

    def __init__(self, executable: str, ros_args: list, env: dict, log_path: Path,
                 module: str | None = None, cwd=None):
        self.name = executable
        self.log_path = Path(log_path)
        self.log = open(self.log_path, "w")
        exe = BIN / executable
        cmd = [str(exe)] if exe.exists() or module is None else \
            [sys.executable, "-m", f"robust_traj.ros.{module}"]
        self.proc = subprocess.Popen(cmd + ["--ros-args", *ros_args], env=env,
                                     stdout=self.log, stderr=subprocess.STDOUT,
                                     start_new_session=True, cwd=cwd)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        self.log.flush()
        return self.log_path.read_text()

    def send_signal(self, sig=signal.SIGINT) -> None:
        """``sig`` to the node's process group (as a terminal's Ctrl-C), if it still runs."""
        if self.alive():
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:  # exited meanwhile
                pass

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
