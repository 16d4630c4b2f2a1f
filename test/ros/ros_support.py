"""Real ROS processes for the tests: nodes started as separate processes on this machine
(LOCALHOST discovery, a domain id of their own), stopped with SIGINT to their group.

The domain guard (``pick_domain_id``): a test never uses a domain on which another
participant is seen, so that on a shared host it cannot send requests or trajectories to
someone else's planner or plant.  A candidate domain is probed with a node of its own
context for ``PROBE_SECONDS`` (discovery on the loopback); any node but the probe seen
there rejects it.  An accepted domain keeps its probe node for the rest of the process
(``HELD``): another test session's guard sees it and chooses another domain."""
from __future__ import annotations

import atexit
import os
import random
import time
from pathlib import Path

from robust_traj.ros.processes import NodeProcess as _NodeProcess

ROOT = Path(__file__).resolve().parents[2]


def ros_env(domain_id: int) -> dict:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_LOG_DIR", str(Path(env.get("TMPDIR", "/tmp")) / "robust_traj_ros_log"))
    env["PYTHONUNBUFFERED"] = "1"
    return env


PROBE_SECONDS = 1.5  # s of discovery before a domain counts as free
DOMAIN_RANGE = (1, 100)  # candidates (0 is the default a running system most likely uses)
PICK_TRIES = 30
HELD = {}  # domain id -> (context, probe node): the domains this process uses


def foreign_nodes(domain_id: int, seconds: float = PROBE_SECONDS, keep: bool = False):
    """The nodes (``/ns/name``) seen on ``domain_id`` within ``seconds`` by a probe node
    of a context of its own, the probe excepted; with ``keep`` and none seen the probe
    stays (``HELD``) as the domain's reservation."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    name = f"domain_guard_{os.getpid()}_{domain_id}"
    # this process's probes, the one here and any released before (the graph may still
    # list a released probe for a moment), are not another participant
    own = f"domain_guard_{os.getpid()}_"
    node = Node(name, context=ctx, start_parameter_services=False)
    seen = set()
    end = time.monotonic() + seconds
    while time.monotonic() < end and not seen:
        seen = {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()
                if not n.startswith(own)}
        time.sleep(0.05)
    if keep and not seen:
        HELD[domain_id] = (ctx, node)
    else:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return sorted(seen)


def worker_domains() -> range:
    """This test process's share of DOMAIN_RANGE: the whole range, or under pytest-xdist
    the N-th of W equal slices (worker gwN of W), so that the workers of one run never
    pick the same domain, even when a loaded machine announces a probe late."""
    lo, hi = DOMAIN_RANGE
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    if not worker.startswith("gw") or count <= 1:
        return range(lo, hi + 1)
    size = (hi - lo + 1) // count
    start = lo + int(worker[2:]) % count * size
    return range(start, start + size)


def pick_domain_id(candidates=None, seconds: float = PROBE_SECONDS) -> int:
    """A ROS domain id on which no other participant is seen (``foreign_nodes``), held
    for the rest of the process: from ``candidates`` in order, else random ids of
    ``worker_domains()``; RuntimeError when every candidate is in use."""
    rng = random.Random(os.getpid() ^ time.time_ns())
    order = list(candidates) if candidates is not None else \
        [rng.choice(worker_domains()) for _ in range(PICK_TRIES)]
    busy = {}
    for domain in order:
        if domain in HELD or domain in busy:
            continue
        seen = foreign_nodes(domain, seconds, keep=True)
        if not seen:
            return domain
        busy[domain] = seen
    raise RuntimeError(f"no free ROS domain: other nodes on {busy}")


def release_domain(domain_id: int) -> None:
    """Give up the reservation of ``domain_id`` (its probe node leaves the graph)."""
    import rclpy
    ctx, node = HELD.pop(domain_id)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


@atexit.register
def _release_domains():
    for domain in list(HELD):
        try:
            release_domain(domain)
        except Exception:  # noqa: BLE001 - the interpreter is exiting
            pass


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


def wait_for_proc(pid: int, name: str, predicate, timeout: float = 30.0,
                  poll: float = 0.005) -> bool:
    """True once ``predicate(text)`` holds for ``/proc/PID/NAME`` (read every ``poll``
    s), False after ``timeout`` s or when the process is gone."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            text = Path(f"/proc/{pid}/{name}").read_text()
        except OSError:
            return False
        if predicate(text):
            return True
        time.sleep(poll)
    return False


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


def paced_move(system, rate_factor: float = 4.0, timeout: float = 60.0):
    """A robust crane plan executed on ``system``'s plant (reset first) paced at
    ``rate_factor`` (``ros2 param set /plant rate_factor``; back to 0 after): (the plan
    response, its MoveSummary or None, the Sway and JointState counts before it)."""
    res = call(system.node, system.client, system.request(plant="crane"))
    assert res.success, res.message
    system.reset_plant()
    assert set_params(system, "plant", rate_factor=rate_factor)[0].successful
    try:
        before = len(system.sway), len(system.joint_states)
        system.trajectory_pub.publish(res.trajectory)
        summary = spin_until(system.node, lambda: next(
            (m for m in system.summaries if m.plan_id == res.plan_id), None), timeout)
    finally:
        assert set_params(system, "plant", rate_factor=0.0)[0].successful
    return res, summary, before
