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


def spin_until(node, predicate, timeout: float, executor=None):
    """Spin ``node`` (or ``executor``, a context's own) until ``predicate()`` is true;
    returns its last value."""
    import rclpy
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        if executor is not None:
            executor.spin_once(timeout_sec=0.05)
        else:
            rclpy.spin_once(node, timeout_sec=0.05)
    return predicate()


def plan_request(**fields):
    """A PlanMotion request with ``fields`` set (the rest zero: the scenario's)."""
    from robust_traj_interfaces.srv import PlanMotion
    req = PlanMotion.Request()
    for k, v in fields.items():
        setattr(req, k, v)
    return req


def call(node, client, request, timeout: float = 120.0):
    import rclpy
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        raise TimeoutError(f"no answer within {timeout} s")
    return future.result()


def execute_and_wait(system, trajectory, plan_id: str, timeout: float = 60.0):
    """The plant reset, ``trajectory`` published to it, and the summary of that plan
    received after the publication (None when none came within ``timeout`` s)."""
    before = len(system.summaries)
    system.reset_plant()
    system.trajectory_pub.publish(trajectory)
    return spin_until(system.node, lambda: next(
        (m for m in system.summaries[before:] if m.plan_id == plan_id), None), timeout)


class ClientNode:
    """A client node on a context of its own for ``domain_id`` (the session's ros_system
    keeps the default context), spun by its own executor; a context manager."""

    def __init__(self, domain_id: int, name: str = "probe"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = Node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def call(self, srv_type, service: str, request, timeout: float = 20.0):
        """What ``ros2 service call`` does: wait for the service, call it, the answer."""
        client = self.node.create_client(srv_type, service)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"no service {service} within {timeout} s")
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        if not future.done():
            raise TimeoutError(f"no answer from {service} within {timeout} s")
        return future.result()

    def spin(self, predicate, timeout: float):
        """Spin until ``predicate()`` is true (or ``timeout`` s); its last value."""
        return spin_until(self.node, predicate, timeout, self.executor)

    def close(self):
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ------------------------------------------------------------------ parameters
def _param_client(system, node_name, srv_type, verb):
    client = system.node.create_client(srv_type, f"/{node_name}/{verb}")
    assert client.wait_for_service(timeout_sec=20)
    return client


def set_params(system, node_name, **values):
    """What ``ros2 param set`` does: the node's set_parameters service."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    client = _param_client(system, node_name, SetParameters, "set_parameters")
    req = SetParameters.Request()
    req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
    return call(system.node, client, req, timeout=20).results


def get_params(system, node_name, *names):
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    client = _param_client(system, node_name, GetParameters, "get_parameters")
    res = call(system.node, client, GetParameters.Request(names=list(names)), timeout=20)
    return [(v.type, parameter_value_to_python(v)) for v in res.values]


def describe(system, node_name, *names):
    from rcl_interfaces.srv import DescribeParameters
    client = _param_client(system, node_name, DescribeParameters, "describe_parameters")
    return call(system.node, client, DescribeParameters.Request(names=list(names)),
                timeout=20).descriptors
