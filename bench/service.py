#!/usr/bin/env python3
"""Benchmark: what the ROS service adds to a plan.

In one run: ``planner_node`` is started as a separate process (LOCALHOST discovery, a
domain id of its own); this process calls ``plan_motion`` for the robust crane plan
(the default scenario, robust to L1) REPEATS times in a row and takes the median round
trip (call to response, response deserialised).  As the baseline, the same request is
answered in this process by ``robust_traj.planning.request.plan_motion`` (solve,
sampling and the re-simulated predictions, exactly what the node runs) REPEATS times,
median; and the node's own ``solve_time`` (the same work, timed inside the node) is
reported too.  The service's cost is round trip minus the node's ``solve_time`` (the
transport and the messages: building the 3001-point trajectory and the Plan message,
serialising, publishing the Plan, sending the response, and this Python client
deserialising the response into 3001 point objects, which is timed separately).

Run from the repository root:  .venv/bin/python bench/service.py   (or: make bench)
Target (issue "ROS 2: the planning service"): the service adds at most 20 ms.
"""
from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

REPEATS = 20


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> int:
    from ros_support import NodeProcess, call, pick_domain_id, ros_env

    domain = pick_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    import rclpy
    from rclpy.node import Node

    from robust_traj.planning.planner import Planner
    from robust_traj.planning.request import MotionRequest, plan_motion
    from robust_traj.ros.qos import SERVICE_QOS
    from robust_traj.scenarios import load_scenario
    from robust_traj_interfaces.srv import PlanMotion

    # baseline in this process
    scenarios = {"crane": load_scenario("crane")}
    planner = Planner()
    req_core = MotionRequest("crane", uncertain_parameters=["L1"])
    plan_motion(planner, req_core, scenarios)  # builds and loads the functions
    local = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = plan_motion(planner, req_core, scenarios)
        local.append(time.perf_counter() - t0)
        assert out.success, out.message

    log = Path(os.environ.get("TMPDIR", "/tmp")) / "bench_service_planner.log"
    proc = NodeProcess("planner_node", ["--params-file", str(ROOT / "config/planner.yaml")],
                       ros_env(domain), log)
    rclpy.init()
    node = Node("bench_client")
    client = node.create_client(PlanMotion, "plan_motion", qos_profile=SERVICE_QOS)
    try:
        if not client.wait_for_service(timeout_sec=30):
            print("planner_node did not come up:\n" + proc.output())
            return 1
        req = PlanMotion.Request()
        req.plant = "crane"
        req.uncertain_parameters = ["L1"]
        call(node, client, req)  # first call: builds the problem inside the node
        # a client keeps its executor (rclpy.spin_until_future_complete makes one per call)
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        trips, inside, points = [], [], 0
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            future = client.call_async(req)
            executor.spin_until_future_complete(future, timeout_sec=120)
            res = future.result()
            trips.append(time.perf_counter() - t0)
            assert res.success, res.message
            inside.append(res.solve_time)
            points = len(res.trajectory.points)
        # the same plan with a tenth of the points: what of the cost is per point
        coarse = PlanMotion.Request()
        coarse.plant, coarse.uncertain_parameters, coarse.sample_period = "crane", ["L1"], 0.01
        coarse_over, coarse_points = [], 0
        for _ in range(REPEATS // 2):
            t0 = time.perf_counter()
            future = client.call_async(coarse)
            executor.spin_until_future_complete(future, timeout_sec=120)
            r = future.result()
            coarse_over.append(time.perf_counter() - t0 - r.solve_time)
            coarse_points = len(r.trajectory.points)
        # what this Python client alone pays per response: deserialising it
        from rclpy.serialization import deserialize_message, serialize_message
        raw = serialize_message(res)
        deser = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            deserialize_message(raw, PlanMotion.Response)
            deser.append(time.perf_counter() - t0)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        code = proc.stop()
    med = statistics.median
    overhead = [a - b for a, b in zip(trips, inside)]
    print(f"CPU: {cpu_model()} ({os.cpu_count()} cores); python {platform.python_version()}")
    print(f"robust crane plan (0.3 m in 3 s, robust to L1), {points} trajectory points, "
          f"{REPEATS} calls each")
    print(f"{'':44} {'median ms':>10} {'min ms':>8}")
    print(f"{'in-process plan_motion (baseline)':44} {med(local) * 1e3:10.1f} "
          f"{min(local) * 1e3:8.1f}")
    print(f"{'node: solve_time (same work, in the node)':44} {med(inside) * 1e3:10.1f} "
          f"{min(inside) * 1e3:8.1f}")
    print(f"{'service round trip':44} {med(trips) * 1e3:10.1f} {min(trips) * 1e3:8.1f}")
    print(f"{'round trip - solve_time (the service)':44} {med(overhead) * 1e3:10.1f} "
          f"{min(overhead) * 1e3:8.1f}")
    print(f"{'  of which: this client deserialising':44} {med(deser) * 1e3:10.1f} "
          f"{min(deser) * 1e3:8.1f}   ({len(raw) / 1e3:.0f} kB response)")
    print(f"{'  the rest (node, transport)':44} "
          f"{(med(overhead) - med(deser)) * 1e3:10.1f}")
    print(f"{'same, sample_period 0.01 s (%d points)' % coarse_points:44} "
          f"{med(coarse_over) * 1e3:10.1f} {min(coarse_over) * 1e3:8.1f}")
    print(f"round_trip_over_in_process: {med(trips) / med(local):.3f}")
    print(f"planner_node exit code: {code}")
    print(f"service_adds_ms: {med(overhead) * 1e3:.1f}")
    return 0 if code == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
