#!/usr/bin/env python3
"""Benchmark: what the ROS service adds to a plan.

In one run: ``planner_node`` is started as a separate process (LOCALHOST discovery, a
domain id of its own); this process calls ``plan_motion`` for the robust crane plan
(the default scenario, robust to L1) REPEATS times in a row and takes the median round
trip (call to response, response deserialised).  As the baseline, the same request is
answered in this process by ``robust_traj.service.motion.plan_motion`` (solve,
sampling and the re-simulated predictions, exactly what the node runs) REPEATS times,
median; the node also reports its own ``solve_time`` for that work.  The service's cost
is the round trip minus the in-process median (the target's definition) and, per call,
the round trip minus the node's ``solve_time`` (which takes out the difference between
the two processes' solve times); ``service_adds_ms`` is the larger of the two.  Both
cover building the trajectory and the Plan message, serialising, publishing the Plan,
sending the response, and this Python client deserialising the response into point
objects (timed separately).

Both spacings are measured: the default request (the scenario's ``move.sample_period``,
10 ms: 301 points; the target's figure) and ``sample_period = 0.001`` (3001 points).

Run from the repository root:  .venv/bin/python bench/service.py   (or: make bench)
Target: the service adds at most 20 ms.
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
sys.path.insert(0, str(ROOT / "test" / "ros"))  # ros_support
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

REPEATS = 20
TARGET_MS = 20.0


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def in_process(planner, req, scenarios) -> list:
    from robust_traj.service.motion import plan_motion
    plan_motion(planner, req, scenarios)  # builds and loads the functions
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = plan_motion(planner, req, scenarios)
        times.append(time.perf_counter() - t0)
        assert out.success, out.message
    return times


def through_service(executor, client, req) -> tuple:
    """(round trips, the node's solve_time per call, points, the last response)"""
    trips, inside, res = [], [], None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        future = client.call_async(req)
        executor.spin_until_future_complete(future, timeout_sec=120)
        res = future.result()
        trips.append(time.perf_counter() - t0)
        assert res is not None and res.success, res.message if res else "no answer"
        inside.append(res.solve_time)
    return trips, inside, len(res.trajectory.points), res


def main() -> int:
    from ros_support import NodeProcess, call, pick_domain_id, ros_env

    domain = pick_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message, serialize_message

    from robust_traj.planning.planner import Planner
    from robust_traj.service.request import MotionRequest
    from robust_traj.ros.qos import SERVICE_QOS
    from robust_traj.models.scenarios import load_scenario
    from robust_traj_interfaces.srv import PlanMotion

    cases = [("default spacing", 0.0), ("sample_period 0.001", 0.001)]
    scenarios = {"crane": load_scenario("crane")}
    planner = Planner()
    local = {name: in_process(planner, MotionRequest("crane", uncertain_parameters=["L1"],
                                                     sample_period=dt), scenarios)
             for name, dt in cases}

    log = Path(os.environ.get("TMPDIR", "/tmp")) / "bench_service_planner.log"
    proc = NodeProcess("planner_node", ["--params-file", str(ROOT / "config/planner.yaml")],
                       ros_env(domain), log)
    rclpy.init()
    node = Node("bench_client")
    client = node.create_client(PlanMotion, "plan_motion", qos_profile=SERVICE_QOS)
    served = {}
    try:
        if not client.wait_for_service(timeout_sec=30):
            print("planner_node did not come up:\n" + proc.output())
            return 1
        # a client keeps its executor (rclpy.spin_until_future_complete makes one per call)
        executor = SingleThreadedExecutor()
        for name, dt in cases:
            req = PlanMotion.Request()
            req.plant, req.uncertain_parameters, req.sample_period = "crane", ["L1"], dt
            call(node, client, req)  # first call: builds the problem inside the node
            executor.add_node(node)
            trips, inside, points, res = through_service(executor, client, req)
            executor.remove_node(node)
            # what this Python client alone pays per response: deserialising it
            raw = serialize_message(res)
            deser = []
            for _ in range(REPEATS):
                t0 = time.perf_counter()
                deserialize_message(raw, PlanMotion.Response)
                deser.append(time.perf_counter() - t0)
            served[name] = (trips, inside, points, deser, len(raw))
    finally:
        node.destroy_node()
        rclpy.shutdown()
        code = proc.stop()
    print_report(cases, local, served, code)
    return 0 if code == 0 else 1


def print_report(cases, local, served, code):
    """The figures of each case: in process, in the node, the round trip and what it
    adds (the last lines: the ratio, the node's exit code, ``service_adds_ms``)."""
    med = statistics.median
    ms = lambda x: f"{x * 1e3:8.1f}"
    print(f"CPU: {cpu_model()} ({os.cpu_count()} cores); python {platform.python_version()}")
    print(f"robust crane plan (0.3 m in 3 s, robust to L1), {REPEATS} calls each; "
          f"medians (min) in ms")
    adds = {}
    for name, _ in cases:
        trips, inside, points, deser, size = served[name]
        per_call = [a - b for a, b in zip(trips, inside)]
        # the larger of the two definitions (they differ by the processes' solve times)
        adds[name] = max(med(trips) - med(local[name]), med(per_call))
        print(f"{name}: {points} points, {size / 1e3:.0f} kB response")
        rows = [("in-process plan_motion (baseline)", local[name]),
                ("node: solve_time (same work, in the node)", inside),
                ("service round trip", trips),
                ("per call: round trip - solve_time", per_call),
                ("  of which: this client deserialising", deser)]
        for label, xs in rows:
            print(f"  {label:44} {ms(med(xs))} ({ms(min(xs)).strip()})")
        print(f"  {'round trip - in-process':44} {ms(med(trips) - med(local[name]))}")
    main_case = cases[0][0]
    print(f"round_trip_over_in_process: "
          f"{med(served[main_case][0]) / med(local[main_case]):.3f}")
    print(f"planner_node exit code: {code}")
    print(f"service_adds_ms: {adds[main_case] * 1e3:.1f} (target {TARGET_MS:g}; "
          f"{adds[cases[1][0]] * 1e3:.1f} with 1 ms points)")


if __name__ == "__main__":
    sys.exit(main())
