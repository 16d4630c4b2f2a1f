"""``execute_plan [PLAN_ID] [--plant NAME] [--wait]``: send a plan the planner published to
the plant.

Subscribes to the latched ``plans`` topic, waits until a publisher is matched and its
kept history has arrived (no new plan for ``--settle`` s; while nothing has arrived, for
``EMPTY_SETTLE`` s at least, since a loaded machine delivers the history late), and takes
the plan with ``PLAN_ID``, or else the newest plan by stamp (of plant ``--plant`` when
given).  It stamps the trajectory with the time it sends it, so the plant's
``move_summary`` of this very execution (which echoes the stamp) is told apart from
earlier executions of the same plan, and publishes it on ``trajectory``.  With
``--wait`` it waits for that summary and prints it; without, it waits briefly for a
refusal.  This is the command-line path from ``ros2 service call`` to a move, since a
service response cannot be piped into a topic.
Exit code 0 on success; 1 when no such plan, no matching planner (a publisher whose QoS
does not match is named as such), the plant refused the trajectory (the reason is
printed) or no summary arrived in time; 2 for bad arguments.
"""
from __future__ import annotations

import argparse
import sys
import time

REFUSAL_WAIT = 1.0  # s: without --wait, how long a refusal is waited for
EMPTY_SETTLE = 5.0  # s after the match: how long an empty history is waited for


def _stamp_key(stamp) -> tuple:
    return (int(stamp.sec), int(stamp.nanosec))


def choose_plan(plans, plan_id: str = "", plant: str = ""):
    """The plan with ``plan_id``; else the newest (by header stamp) of ``plant`` (any
    when empty).  Returns (plan or None, why not)."""
    if plan_id:
        match = [p for p in plans if p.plan_id == plan_id]
        return (match[-1], "") if match else (None, f"no plan {plan_id}")
    match = [p for p in plans if not plant or p.resolved.plant == plant]
    if not match:
        return None, f"no plan{' for ' + plant if plant else ''}"
    newest = max(_stamp_key(p.header.stamp) for p in match)
    top = [p for p in match if _stamp_key(p.header.stamp) == newest]
    if len({p.plan_id for p in top}) > 1:
        return None, (f"cannot tell the newest plan: {', '.join(p.plan_id for p in top)} "
                      f"have the same stamp; name one")
    return top[-1], ""


def main(argv=None) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.utilities import remove_ros_args
    from trajectory_msgs.msg import JointTrajectory

    from robust_traj_interfaces.msg import MoveSummary, Plan

    from .qos import LATCHED_QOS

    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="execute_plan", description=__doc__.splitlines()[0])
    ap.add_argument("plan_id", nargs="?", default="", help="default: the newest plan")
    ap.add_argument("--plant", default="", help="the newest plan of this plant (crane, "
                                                "beam, joint, ...)")
    ap.add_argument("--wait", action="store_true", help="wait for the move's summary")
    ap.add_argument("--timeout", type=float, default=60.0, help="s to find the plan and "
                                                                "the plant")
    ap.add_argument("--settle", type=float, default=0.5,
                    help="s without a new plan after which the latched history is in")
    args = ap.parse_args(remove_ros_args(["execute_plan", *argv])[1:])
    if not (args.timeout > 0 and args.settle > 0):
        print("execute_plan: --timeout and --settle must be > 0", file=sys.stderr)
        return 2
    rclpy.init(args=["execute_plan", *argv])
    node = Node("execute_plan")
    plans, summaries = [], []
    last_plan = [time.monotonic()]

    def on_plan(msg):
        plans.append(msg)
        last_plan[0] = time.monotonic()
    sub = node.create_subscription(Plan, "plans", on_plan, LATCHED_QOS)
    node.create_subscription(MoveSummary, "move_summary", summaries.append, LATCHED_QOS)
    pub = node.create_publisher(JointTrajectory, "trajectory", 10)
    topic = node.resolve_topic_name("plans")
    code = 1
    try:
        end = time.monotonic() + args.timeout
        # the history: from every matched publisher (the counts of rclpy's publisher and
        # subscription are of matched endpoints), until none arrived for --settle s;
        # the history follows the match, late on a loaded machine
        while time.monotonic() < end and sub.get_publisher_count() == 0:
            rclpy.spin_once(node, timeout_sec=0.05)
        last_plan[0] = time.monotonic()

        def settling():
            quiet = time.monotonic() - last_plan[0]
            return (quiet < (args.settle if plans else max(args.settle, EMPTY_SETTLE))
                    or (args.plan_id and not any(p.plan_id == args.plan_id for p in plans)))
        while time.monotonic() < end and settling():
            rclpy.spin_once(node, timeout_sec=0.05)
        if sub.get_publisher_count() == 0:
            if node.count_publishers(topic):  # in the graph, but not matched
                print(f"the publishers on {topic} do not match this subscription (their "
                      f"QoS must be reliable and transient local)", file=sys.stderr)
            else:
                print(f"no planner publishes on {topic}", file=sys.stderr)
            return 1
        chosen, why = choose_plan(plans, args.plan_id, args.plant)
        if chosen is None:
            print(f"{why} on {topic} ({len(plans)} received)", file=sys.stderr)
            return 1
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        if pub.get_subscription_count() == 0:
            print(f"no plant subscribes to {pub.topic_name}", file=sys.stderr)
            return 1
        traj = chosen.trajectory
        traj.header.stamp = node.get_clock().now().to_msg()  # this execution's identity
        sent = _stamp_key(traj.header.stamp)
        pub.publish(traj)
        print(f"sent plan {chosen.plan_id} ({chosen.resolved.plant}, "
              f"{len(traj.points)} points, {chosen.resolved.duration:g} s) to "
              f"{pub.topic_name}", flush=True)
        wait = (chosen.resolved.duration + chosen.residual_window + args.timeout
                if args.wait else REFUSAL_WAIT)
        deadline = time.monotonic() + wait
        mine = None
        while time.monotonic() < deadline and mine is None:
            rclpy.spin_once(node, timeout_sec=0.05)
            mine = next((s for s in summaries if s.plan_id == chosen.plan_id
                         and _stamp_key(s.trajectory_stamp) == sent), None)
        if mine is not None and mine.status != "done":
            print(f"the plant {mine.status} plan {chosen.plan_id}: {mine.message}",
                  file=sys.stderr)
            return 1
        if not args.wait:
            return 0
        if mine is None:
            print(f"no summary of plan {chosen.plan_id} within {wait:g} s", file=sys.stderr)
            return 1
        print(f"{mine.execution_id}: {mine.sway_name} sway ({mine.sway_unit}): transient "
              f"peak {mine.transient_peak_sway:.4g}, residual peak "
              f"{mine.residual_peak_sway:.4g}; predicted residual "
              f"{chosen.predicted_residual_sway:.3g}, worst at +-20 % "
              f"{chosen.predicted_worst_residual_sway:.3g}")
        code = 0
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
