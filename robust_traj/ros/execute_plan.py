"""``execute_plan [PLAN_ID]``: send a plan the planner published to the plant.

Waits for the latched ``plans`` topic, takes the plan with ``PLAN_ID`` (default: the
newest), publishes its trajectory on ``trajectory`` and, with ``--wait``, waits for the
plant's ``move_summary`` of that move and prints it.  This is the command-line path from
``ros2 service call`` to a move, since a service response cannot be piped into a topic.
Exit code 0 on success, 1 when no such plan (or no summary) arrives in time.
"""
from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from trajectory_msgs.msg import JointTrajectory

from robust_traj_interfaces.msg import MoveSummary, Plan

from .qos import LATCHED_QOS


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="execute_plan", description=__doc__.splitlines()[0])
    ap.add_argument("plan_id", nargs="?", default="", help="default: the newest plan")
    ap.add_argument("--wait", action="store_true", help="wait for the move's summary")
    ap.add_argument("--timeout", type=float, default=60.0)
    args = ap.parse_args(remove_ros_args(["execute_plan", *argv])[1:])
    rclpy.init(args=["execute_plan", *argv])
    node = Node("execute_plan")
    plans, summaries = [], []
    node.create_subscription(Plan, "plans", plans.append, LATCHED_QOS)
    node.create_subscription(MoveSummary, "move_summary", summaries.append, LATCHED_QOS)
    pub = node.create_publisher(JointTrajectory, "trajectory", 10)
    code = 1
    try:
        end = time.monotonic() + args.timeout
        chosen = None
        while time.monotonic() < end and chosen is None:
            rclpy.spin_once(node, timeout_sec=0.1)
            matching = [p for p in plans if not args.plan_id or p.plan_id == args.plan_id]
            # the newest: give the latched history a moment to arrive in full
            if matching and (args.plan_id or time.monotonic() > end - args.timeout + 1.0):
                chosen = matching[-1]
        if chosen is None:
            print(f"no plan {args.plan_id or ''} on {node.resolve_topic_name('plans')}",
                  file=sys.stderr)
            return 1
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        pub.publish(chosen.trajectory)
        print(f"sent plan {chosen.plan_id} ({len(chosen.trajectory.points)} points, "
              f"{chosen.resolved.duration:g} s) to {pub.topic_name}")
        code = 0
        if args.wait:
            code = 1
            while time.monotonic() < end + chosen.resolved.duration + chosen.residual_window:
                rclpy.spin_once(node, timeout_sec=0.1)
                done = [s for s in summaries if s.plan_id == chosen.plan_id]
                if done:
                    s = done[-1]
                    print(f"{s.sway_name} sway ({s.sway_unit}): transient peak "
                          f"{s.transient_peak_sway:.4g}, residual peak "
                          f"{s.residual_peak_sway:.4g}; predicted residual "
                          f"{chosen.predicted_residual_sway:.3g}, worst at +-20 % "
                          f"{chosen.predicted_worst_residual_sway:.3g}")
                    code = 0
                    break
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
