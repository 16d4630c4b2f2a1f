"""``execute_plan [PLAN_ID] [--plant NAME] [--wait]``: send a plan the planner published to
the plant.

With ``PLAN_ID`` or ``--plant`` it asks the planner's ``get_plan`` service
(robust_traj_interfaces/srv/GetPlan) for that plan, or the newest of that plant, from
the planner's plan store (many more plans than the latched topic's history): once the
service is found the answer comes at once, and an unknown id is refused with what the
store keeps (the planner answers within ``GET_PLAN_WAIT`` s).  Otherwise it subscribes
to the latched ``plans`` topic, waits until a publisher is matched and its kept history
has arrived (no new plan for ``--settle`` s; while nothing has arrived, for
``EMPTY_SETTLE`` s at least, since a loaded machine delivers the history late), and takes
the newest plan by stamp.  It publishes the trajectory on ``trajectory`` with a zero
stamp (start on receipt: a stamp inside a running move would be a replacement), and
tells the plant's ``move_summary`` of this very execution from earlier ones of the same
plan: it subscribes to the summaries without their latched history (volatile), waits
until the plant's summary publisher is matched before it sends, and takes the first
summary of the plan with an ``execution_id`` it had not seen before sending.  With
``--wait`` it waits for that summary and prints it; without, it waits briefly for a
refusal.  This is the command-line path from ``ros2 service call`` to a move, since a
service response cannot be piped into a topic.

With ``--replan GOAL --at T_S [--tf T]`` it re-plans the plan found that way (the move
running on the plant) instead of sending it: it asks the planner's ``plan_motion`` for a
move from where that plan is ``T_S`` s after its start to ``GOAL`` in ``T`` s
(``from_plan_id``, ``from_time``; robust to what the running plan was, or ``--robust``),
and sends the answered trajectory, its ``frame_id`` the new plan id and its stamp left
zero: the plant splices it into the running move at that move's start + ``T_S``, since
the new plan's resolved ``from_plan_id`` names it.  Send it before the plant reaches the
switch (a late one is refused, LATE).
Exit code 0 on success; 1 when no such plan, no planner (no ``get_plan`` service; on the
topic no matching publisher, one whose QoS does not match named as such), the plant
refused the trajectory (the reason is printed) or no summary arrived in time; 2 for bad
arguments.
"""
from __future__ import annotations

import argparse
import sys
import time

from ..errors import clip

REFUSAL_WAIT = 1.0  # s: without --wait, how long a refusal is waited for
EMPTY_SETTLE = 5.0  # s after the match: how long an empty history is waited for
GET_PLAN_WAIT = 10.0  # s for the planner's get_plan answer, once the service is found


ACK_WAIT = 10.0  # s at most for every subscriber to acknowledge the trajectory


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


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="execute_plan", description=__doc__.splitlines()[0])
    ap.add_argument("plan_id", nargs="?", default="", help="default: the newest plan")
    ap.add_argument("--plant", default="", help="the newest plan of this plant (crane, "
                                                "beam, joint, ...)")
    ap.add_argument("--wait", action="store_true", help="wait for the move's summary")
    ap.add_argument("--timeout", type=float, default=60.0, help="s to find the plan and "
                                                                "the plant")
    ap.add_argument("--settle", type=float, default=0.5,
                    help="s without a new plan after which the latched history is in")
    ap.add_argument("--replan", type=float, default=None, metavar="GOAL",
                    help="re-plan the running plan (the one chosen as above) to GOAL and "
                         "send that instead: the plant switches to it --at s into the "
                         "running plan")
    ap.add_argument("--at", type=float, default=None, metavar="T_S",
                    help="with --replan: s after the running plan's start to switch at "
                         "(inside it, still ahead of the plant)")
    ap.add_argument("--tf", type=float, default=0.0, metavar="T",
                    help="with --replan: the new move's duration in s (0: the scenario's)")
    ap.add_argument("--robust", default=None, metavar="P1,P2",
                    help="with --replan: the uncertain parameters (default: the running "
                         "plan's; '' for a nominal re-plan)")
    return ap


def main(argv=None) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.utilities import remove_ros_args
    from trajectory_msgs.msg import JointTrajectory

    from robust_traj_interfaces.msg import MoveSummary

    from .qos import LIVE_QOS

    argv = sys.argv[1:] if argv is None else argv
    args = _parser().parse_args(remove_ros_args(["execute_plan", *argv])[1:])
    if not (args.timeout > 0 and args.settle > 0):
        print("execute_plan: --timeout and --settle must be > 0", file=sys.stderr)
        return 2
    if (args.replan is None) != (args.at is None):
        print("execute_plan: --replan GOAL and --at T_S go together", file=sys.stderr)
        return 2
    rclpy.init(args=["execute_plan", *argv])
    node = Node("execute_plan")
    summaries = []
    # volatile: the plant's summaries from now on, never the latched one of an earlier
    # execution (which a transient-local subscription may get after this one is sent)
    node.summary_sub = node.create_subscription(MoveSummary, "move_summary",
                                                summaries.append, LIVE_QOS)
    pub = node.create_publisher(JointTrajectory, "trajectory", 10)
    code = 1
    try:
        code = _execute(node, pub, summaries, args)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


def _execute(node, pub, summaries, args) -> int:
    """Find the plan, send it to the plant once one subscribes, and wait for its summary
    (``--wait``) or briefly for a refusal; the exit code."""
    import rclpy

    end = time.monotonic() + args.timeout
    if args.plan_id or args.plant:
        chosen, why = _from_service(node, args, end)
    else:
        chosen, why = _from_topic(node, args, end)
    if chosen is None:
        print(why, file=sys.stderr)
        return 1
    if args.replan is not None:
        chosen, why = _replanned(node, chosen, args, end)
        if chosen is None:
            print(why, file=sys.stderr)
            return 1
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    if pub.get_subscription_count() == 0:
        print(f"no plant subscribes to {pub.topic_name}", file=sys.stderr)
        return 1
    _await_subscribers(node, pub, args.settle, end)
    # the summary of this execution must reach us: the plant's summary publisher matched
    while node.summary_sub.get_publisher_count() == 0 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    if node.summary_sub.get_publisher_count() == 0:
        print(f"no plant publishes {node.summary_sub.topic_name}", file=sys.stderr)
        return 1
    traj = chosen.trajectory
    # stamp zero: start on receipt (a re-plan: the plant splices it by its from_plan_id)
    traj.header.stamp.sec, traj.header.stamp.nanosec = 0, 0
    rclpy.spin_once(node, timeout_sec=0.05)
    sent = {s.execution_id for s in summaries}  # executions before this one
    pub.publish(traj)
    # every matched subscriber has the one message before this process (and its writer)
    # may end: a reader that matched late would otherwise lose it
    from rclpy.duration import Duration
    pub.wait_for_all_acked(Duration(seconds=max(0.0, min(ACK_WAIT, end - time.monotonic()))))
    print(f"sent plan {clip(chosen.plan_id)} ({chosen.resolved.plant}, "
          f"{len(traj.points)} points, {chosen.resolved.duration:g} s) to "
          f"{pub.topic_name}", flush=True)
    wait = (chosen.resolved.duration + chosen.residual_window + args.timeout
            if args.wait else REFUSAL_WAIT)
    mine = _summary_of(node, summaries, chosen.plan_id, sent, wait)
    if mine is not None and mine.status != "done":
        print(f"the plant {mine.status} plan {clip(chosen.plan_id)}: {clip(mine.message, 1000)}",
              file=sys.stderr)
        return 1
    if not args.wait:
        return 0
    if mine is None:
        print(f"no summary of plan {clip(chosen.plan_id)} within {wait:g} s", file=sys.stderr)
        return 1
    print(f"{mine.execution_id}: {mine.sway_name} sway ({mine.sway_unit}): transient "
          f"peak {mine.transient_peak_sway:.4g}, residual peak "
          f"{mine.residual_peak_sway:.4g}; predicted residual "
          f"{chosen.predicted_residual_sway:.3g}, worst at +-20 % "
          f"{chosen.predicted_worst_residual_sway:.3g}")
    return 0


def _await_subscribers(node, pub, settle, end):
    """Until every subscriber of the trajectory topic in the graph (a recorder, a
    monitor beside the plant) has matched and none appeared for ``settle`` s: the one
    message is not resent, and discovery of the other processes follows the first
    match, late on a loaded machine."""
    import rclpy

    seen, since = -1, time.monotonic()
    while time.monotonic() < end:
        known = node.count_subscribers(pub.topic_name)
        if known != seen:
            seen, since = known, time.monotonic()
        if pub.get_subscription_count() >= known and time.monotonic() - since >= settle:
            return
        rclpy.spin_once(node, timeout_sec=0.05)


def _replanned(node, running, args, end):
    """(the answered re-plan of ``running`` as a Plan-like object, or None, why not):
    PlanMotion from ``running`` at ``args.at`` to ``args.replan`` in ``args.tf``."""
    import types

    import rclpy

    from robust_traj_interfaces.srv import PlanMotion

    from .qos import SERVICE_QOS
    client = node.create_client(PlanMotion, "plan_motion", qos_profile=SERVICE_QOS)
    if not client.wait_for_service(timeout_sec=max(0.0, end - time.monotonic())):
        return None, f"no planner serves {client.srv_name} (waited {args.timeout:g} s)"
    from robust_traj_interfaces.msg import Plan

    from .qos import LATCHED_QOS
    # the plant splices the re-plan by its Plan (resolved.from_plan_id), which the planner
    # publishes on ``plans`` as it answers: the trajectory goes out once that Plan has
    # reached us too, so that it does not overtake the Plan on a loaded machine
    published = set()
    plans_sub = node.create_subscription(Plan, "plans",
                                         lambda msg: published.add(msg.plan_id), LATCHED_QOS)
    robust = list(running.resolved.uncertain_parameters) if args.robust is None else \
        [n.strip() for n in args.robust.split(",") if n.strip()]
    req = PlanMotion.Request(plant=running.resolved.plant, uncertain_parameters=robust,
                             goal_position=float(args.replan), duration=float(args.tf),
                             from_plan_id=running.plan_id, from_time=float(args.at))
    fut = client.call_async(req)
    rclpy.spin_until_future_complete(node, fut,
                                     timeout_sec=max(0.0, end - time.monotonic()))
    if not fut.done():
        return None, f"the planner did not answer {client.srv_name} in time"
    res = fut.result()
    if not res.success:
        return None, f"re-plan of {clip(running.plan_id)} refused: {clip(res.message, 400)}"
    while res.plan_id not in published and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_subscription(plans_sub)
    res.trajectory.header.stamp.sec, res.trajectory.header.stamp.nanosec = 0, 0
    resolved = types.SimpleNamespace(plant=running.resolved.plant,
                                     duration=float(res.trajectory.points[-1]
                                                    .time_from_start.sec
                                                    + 1e-9 * res.trajectory.points[-1]
                                                    .time_from_start.nanosec))
    print(f"re-planned {clip(running.plan_id)} at {args.at:g} s: plan {res.plan_id}: "
          f"{res.message}", flush=True)
    return types.SimpleNamespace(plan_id=res.plan_id, trajectory=res.trajectory,
                                 resolved=resolved, residual_window=res.residual_window,
                                 predicted_residual_sway=res.predicted_residual_sway,
                                 predicted_worst_residual_sway=(
                                     res.predicted_worst_residual_sway)), ""


def _summary_of(node, summaries, plan_id, seen, wait):
    """The plant's summary of this execution (plan ``plan_id``, an execution not among
    ``seen``, those summarised before it was sent; a "replaced" summary is not the last
    word), or None after ``wait`` s."""
    import rclpy

    deadline = time.monotonic() + wait
    mine = None
    while time.monotonic() < deadline and mine is None:
        rclpy.spin_once(node, timeout_sec=0.05)
        mine = next((s for s in summaries if s.plan_id == plan_id
                     and s.execution_id not in seen and s.status != "replaced"), None)
    return mine


def _from_service(node, args, end):
    """(the plan ``args.plan_id``, or the newest of ``args.plant``, from the planner's
    ``get_plan`` service, or None, why not)."""
    import rclpy

    from robust_traj_interfaces.srv import GetPlan

    from .qos import SERVICE_QOS
    client = node.create_client(GetPlan, "get_plan", qos_profile=SERVICE_QOS)
    name = client.srv_name
    if not client.wait_for_service(timeout_sec=max(0.0, end - time.monotonic())):
        return None, f"no planner serves {name} (waited {args.timeout:g} s)"
    fut = client.call_async(GetPlan.Request(plan_id=args.plan_id, plant=args.plant))
    rclpy.spin_until_future_complete(node, fut, timeout_sec=GET_PLAN_WAIT)
    if not fut.done():
        return None, f"the planner did not answer {name} within {GET_PLAN_WAIT:g} s"
    res = fut.result()
    if not res.success:
        return None, clip(res.message, 400)
    return res.plan, ""


def _from_topic(node, args, end):
    """(the newest plan of the latched ``plans`` topic's history, or None, why not)."""
    import rclpy

    from robust_traj_interfaces.msg import Plan

    from .qos import LATCHED_QOS
    plans = []
    last_plan = [time.monotonic()]

    def on_plan(msg):
        plans.append(msg)
        last_plan[0] = time.monotonic()
    sub = node.create_subscription(Plan, "plans", on_plan, LATCHED_QOS)
    topic = node.resolve_topic_name("plans")
    # the history: from every matched publisher (the counts of rclpy's publisher and
    # subscription are of matched endpoints), until none arrived for --settle s;
    # the history follows the match, late on a loaded machine
    while time.monotonic() < end and sub.get_publisher_count() == 0:
        rclpy.spin_once(node, timeout_sec=0.05)
    last_plan[0] = time.monotonic()

    def settling():
        quiet = time.monotonic() - last_plan[0]
        return quiet < (args.settle if plans else max(args.settle, EMPTY_SETTLE))
    while time.monotonic() < end and settling():
        rclpy.spin_once(node, timeout_sec=0.05)
    if sub.get_publisher_count() == 0:
        if node.count_publishers(topic):  # in the graph, but not matched
            return None, (f"the publishers on {topic} do not match this subscription "
                          f"(their QoS must be reliable and transient local)")
        return None, f"no planner publishes on {topic}"
    chosen, why = choose_plan(plans)
    if chosen is None:
        return None, f"{why} on {topic} ({len(plans)} received)"
    return chosen, ""


if __name__ == "__main__":
    sys.exit(main())
