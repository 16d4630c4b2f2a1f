"""The demo client's calls: a crane plan asked of the planner, and the plant's summary of
a plan waited for (``demo``, ``demo_replan``)."""
from __future__ import annotations

import time


def plan_crane(node, client, fields, timeout, what):
    """The ``PlanMotion`` answer for the crane with the request's ``fields``; RuntimeError
    "``what`` failed: ..." when it fails or does not come within ``timeout`` s."""
    import rclpy

    from robust_traj_interfaces.srv import PlanMotion

    req = PlanMotion.Request()
    req.plant = "crane"
    for name, value in fields.items():
        setattr(req, name, value)
    fut = client.call_async(req)
    rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
    res = fut.result()
    if res is None or not res.success:
        raise RuntimeError(f"{what} failed: {res.message if res else 'timeout'}")
    return res


def wait_for_summary(node, summaries, plan_id, timeout, what, status="done"):
    """The plant's last summary of plan ``plan_id`` but a "replaced" one (the summaries
    ``summaries`` gathers); RuntimeError naming ``what`` when its status is not
    ``status`` or none comes within ``timeout`` s."""
    import rclpy

    end = time.monotonic() + timeout
    while True:
        found = [s for s in summaries if s.plan_id == plan_id and s.status != "replaced"]
        if found:
            s = found[-1]
            if s.status != status:
                raise RuntimeError(f"the plant {s.status} {what}: {s.message}")
            return s
        if time.monotonic() > end:
            raise RuntimeError(f"the plant did not report {what}")
        rclpy.spin_once(node, timeout_sec=0.05)
