"""Shared fixtures.  Every ROS process a test may start stays on this machine.

The tests sit in folders named after the package they test; ``ros/`` holds every test
that needs ROS (rclpy, the message packages, the built robust_traj_interfaces, or the
nodes as processes), and its tests carry the ``ros`` marker (``ros/conftest.py``), so
that a Python without ROS runs the rest with -m "not ros" (make test-compat)."""
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TEST_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
# the folders' helpers (ros_support, a test module's fixtures) import by module name
for _folder in sorted(p for p in TEST_DIR.iterdir() if p.is_dir() and p.name != "__pycache__"):
    sys.path.insert(1, str(_folder))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@pytest.fixture(scope="session")
def planner():
    from robust_traj.planning.planner import Planner
    return Planner()
