"""Shared fixtures.  Every ROS process a test may start stays on this machine."""
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@pytest.fixture(scope="session")
def planner():
    from robust_traj.planning.planner import Planner
    return Planner()
