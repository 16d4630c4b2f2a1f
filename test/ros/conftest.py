"""The ROS tests: each carries the ``ros`` marker.  In a Python without ROS a module here
is not imported: it is collected as one item marked ``ros`` that fails if it is run, so
it is deselected by -m "not ros", never silently skipped.  Here too: the ROS system of a
session (planner_node and plant_node as processes, a client node here)."""
import importlib.util
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


def _ros_available() -> bool:
    return importlib.util.find_spec("rclpy") is not None


class _NeedsRos(pytest.Item):
    """Stands for a test module of this folder, in a Python without ROS."""

    def runtest(self):
        raise RuntimeError(f"{self.path.name} needs ROS (rclpy, messages or "
                           f"robust_traj_interfaces), and rclpy is not importable here: "
                           f"run it in the ROS venv (make test)")

    def reportinfo(self):
        return self.path, 0, f"{self.path.name}: needs ROS"


class _RosModule(pytest.Module):
    def collect(self):
        if _ros_available():
            return super().collect()
        return [_NeedsRos.from_parent(self, name="needs_ros")]


def pytest_pycollect_makemodule(module_path, parent):
    path = Path(module_path).resolve()
    if path.is_file() and path.name.startswith("test_") and path.parent == HERE:
        return _RosModule.from_parent(parent, path=path)
    return None


def pytest_collection_modifyitems(config, items):
    for item in items:
        if Path(item.path).resolve().parent == HERE:
            item.add_marker(pytest.mark.ros)


class RosSystem:
    """planner_node and plant_node as separate processes, and a client node here."""

    def __init__(self, tmp: Path):
        import rclpy
        from rclpy.node import Node
        from trajectory_msgs.msg import JointTrajectory

        from robust_traj_interfaces.msg import MoveSummary, Plan
        from robust_traj_interfaces.srv import PlanMotion

        from ros_support import NodeProcess, pick_domain_id, ros_env

        self.domain_id = pick_domain_id()
        os.environ["ROS_DOMAIN_ID"] = str(self.domain_id)  # read by rclpy.init()
        env = ros_env(self.domain_id)
        cfg = ROOT / "config"
        self.planner = NodeProcess("planner_node", ["--params-file", str(cfg / "planner.yaml")],
                                   env, tmp / "planner.log")
        # the simulated crane has L1 + 20 % (config/plant.yaml); as fast as it can
        self.plant = NodeProcess("plant_node", ["--params-file", str(cfg / "plant.yaml"),
                                                "-p", "rate_factor:=0.0"],
                                 env, tmp / "plant.log")
        rclpy.init()
        self.node = Node("test_client")
        from robust_traj.ros.qos import LATCHED_QOS, SERVICE_QOS, STREAM_QOS
        self.client = self.node.create_client(PlanMotion, "plan_motion", qos_profile=SERVICE_QOS)
        self.trajectory_pub = self.node.create_publisher(JointTrajectory, "trajectory", 10)
        self.summaries, self.plans = [], []
        self.node.create_subscription(MoveSummary, "move_summary", self.summaries.append,
                                      LATCHED_QOS)
        self.node.create_subscription(Plan, "plans", self.plans.append, LATCHED_QOS)
        from sensor_msgs.msg import JointState

        from robust_traj_interfaces.msg import Sway
        self.sway, self.joint_states = [], []
        self.node.create_subscription(Sway, "sway", self.sway.append, STREAM_QOS)
        self.node.create_subscription(JointState, "joint_states", self.joint_states.append,
                                      STREAM_QOS)
        if not self.client.wait_for_service(timeout_sec=20):
            raise RuntimeError("planner_node's service did not appear:\n"
                               + self.planner.output())

    def reset_plant(self):
        """The plant at rest at its initial position, nothing queued: each move test
        starts from the same state whatever ran before."""
        from std_srvs.srv import Trigger

        from ros_support import call
        if not hasattr(self, "_reset"):
            self._reset = self.node.create_client(Trigger, "reset")
            assert self._reset.wait_for_service(timeout_sec=20)
        res = call(self.node, self._reset, Trigger.Request(), timeout=30)
        assert res.success, res.message

    def request(self, **fields):
        from ros_support import plan_request
        return plan_request(**fields)

    def close(self):
        import rclpy
        self.node.destroy_node()
        rclpy.shutdown()
        codes = {"planner": self.planner.stop(), "plant": self.plant.stop()}
        return codes


@pytest.fixture(scope="session")
def ros_system(tmp_path_factory):
    system = RosSystem(tmp_path_factory.mktemp("ros"))
    yield system
    codes = system.close()
    assert codes == {"planner": 0, "plant": 0}, (
        f"nodes did not shut down cleanly: {codes}\n{system.planner.output()}\n"
        f"{system.plant.output()}")
