"""The demo's fifth move: a new goal mid-move.  The robust crane move 0 -> 0.3 m in 3 s
runs; at 1.2 s the goal becomes 0.5 m, to be reached 2.5 s later.  Three ways, each
executed on the demo's plant (L1 + 20 %), its summary measuring the whole motion:

- ``replan``: a robust re-plan from the running plan's state at 1.2 s (``from_plan_id``,
  ``from_time``), its sensitivities carried; the plant takes it over at the switch;
- ``nominal replan``: the same re-plan without robustness;
- ``finish then move``: the first move to its end, then a robust move from rest
  0.3 -> 0.5 m in 2.5 s (queued: it starts when the first move's residual window ends,
  from the sway the first one left; its ``total_time_s`` counts the two moves, 5.5 s,
  not the plant's wait between them).

The re-plans are requested before the first move is sent (the demo knows when the goal
changes), so that at 10x real time they reach the plant before their switch time; the
plant knows from the plan (``resolved.from_plan_id``, ``from_time``) which move each
replaces and when.
"""
from __future__ import annotations

import time

from .demo_calls import plan_crane, wait_for_summary

MM = 1e3
T_S, GOAL, TF2 = 1.2, 0.5, 2.5
FIRST = {"uncertain_parameters": ["L1"], "start_position": 0.0, "goal_position": 0.3,
         "duration": 3.0}
PLANS_SETTLE_S = 1.0  # wall time for the plant to take the plans' digests


def _plan(node, client, fields, timeout):
    return plan_crane(node, client, fields, timeout, f"re-plan demo: {fields}")


def _done(node, summaries, plan_id, timeout):
    return wait_for_summary(node, summaries, plan_id, timeout,
                            f"plan {plan_id} (re-plan demo)")


def _settle(node, seconds):
    import rclpy

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)


def run_replans(node, client, reset, pub, summaries, timeout):
    """Plan and execute the three ways (module docstring): (their figures, {way: the
    plant's summaries of it, in order}) for ``plot_replans``."""
    import rclpy
    from std_srvs.srv import Trigger

    first = _plan(node, client, FIRST, timeout)
    common = {"from_plan_id": first.plan_id, "from_time": T_S, "goal_position": GOAL,
              "duration": TF2}
    replans = {"replan": _plan(node, client, dict(common, uncertain_parameters=["L1"]),
                               timeout),
               "nominal replan": _plan(node, client, common, timeout)}
    second = _plan(node, client, {"uncertain_parameters": ["L1"], "start_position": 0.3,
                                  "goal_position": GOAL, "duration": TF2}, timeout)
    _settle(node, PLANS_SETTLE_S)
    out, done = {}, {}
    for label, res in replans.items():
        fut = reset.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
        pub.publish(first.trajectory)
        pub.publish(res.trajectory)
        s = _done(node, summaries, res.plan_id, timeout)
        done[label] = [s]
        out[label] = {
            "plan_id": res.plan_id, "total_time_s": T_S + TF2,
            "measured": {"transient_peak_mm": s.transient_peak_sway * MM,
                         "residual_peak_mm": s.residual_peak_sway * MM},
            "predicted_residual_peak_mm": res.predicted_residual_sway * MM,
            "predicted_worst_residual_peak_mm": res.predicted_worst_residual_sway * MM,
            "summary_duration_s": s.duration}
    fut = reset.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
    pub.publish(first.trajectory)
    pub.publish(second.trajectory)
    s1 = _done(node, summaries, first.plan_id, timeout)
    s2 = _done(node, summaries, second.plan_id, timeout)
    done["finish then move"] = [s1, s2]
    out["finish then move"] = {
        "plan_id": second.plan_id, "total_time_s": first.trajectory.points[-1]
        .time_from_start.sec + TF2,
        "measured": {"transient_peak_mm": max(s1.transient_peak_sway,
                                              s2.transient_peak_sway) * MM,
                     "residual_peak_mm": s2.residual_peak_sway * MM},
        "predicted_residual_peak_mm": second.predicted_residual_sway * MM,
        "predicted_worst_residual_peak_mm": second.predicted_worst_residual_sway * MM,
        "summary_duration_s": s1.duration + s2.duration}
    return {"switch_time_s": T_S, "goal": GOAL, "duration_after_switch_s": TF2,
            "first_plan_id": first.plan_id, "ways": out}, done


def print_replans(replan: dict):
    print(f"\n[demo] new goal mid-move: 0 -> 0.3 m in 3 s, at {replan['switch_time_s']:g} s "
          f"the goal becomes {replan['goal']:g} m ({replan['duration_after_switch_s']:g} s "
          f"later); measured on the plant with L1 + 20 %")
    print(f"{'way':18} {'move time':>10} {'transient peak':>15} {'residual peak':>14}")
    for label, m in replan["ways"].items():
        print(f"{label:18} {m['total_time_s']:9.2f}s {m['measured']['transient_peak_mm']:15.3f}"
              f" {m['measured']['residual_peak_mm']:14.4f}")


def plot_replans(path, sway, done, replan):
    """``path`` (PNG): the plant's ``/sway`` stream of each way, on the time since the
    first move started, the moves shaded, the switch marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..ros.convert import seconds

    stamps = np.array([seconds(m.header.stamp) for m in sway])
    fig, axes = plt.subplots(len(done), 1, figsize=(9, 2.9 * len(done)), sharex=True,
                             sharey=True)
    colors = {"replan": "tab:blue", "nominal replan": "tab:red",
              "finish then move": "tab:gray"}
    for ax, (label, summaries) in zip(axes, done.items()):
        first, last = summaries[0], summaries[-1]
        t0 = seconds(first.header.stamp) - (first.duration + first.residual_window)
        t1 = seconds(last.header.stamp)
        keep = (stamps > t0 + 1e-9) & (stamps <= t1)
        values = [m.values[list(m.names).index(last.sway_name)]
                  for m, k in zip(sway, keep) if k]
        ax.plot(stamps[keep] - t0, np.array(values) * MM, ".", ms=2, color=colors[label],
                label="plant_node /sway")
        for s in summaries:
            start = seconds(s.header.stamp) - (s.duration + s.residual_window) - t0
            ax.axvspan(start, start + s.duration, color="0.92", zorder=-1)
        if label != "finish then move":
            ax.axvline(replan["switch_time_s"], color="k", lw=0.8, ls="--",
                       label=f"switch at {replan['switch_time_s']:g} s")
        m = replan["ways"][label]
        wait = " (+ the plant's wait for the first's residual window)" \
            if len(summaries) > 1 else ""
        ax.set_title(f"{label}: moves for {m['total_time_s']:.2f} s{wait}, transient peak "
                     f"{m['measured']['transient_peak_mm']:.1f} mm, residual peak "
                     f"{m['measured']['residual_peak_mm']:.2f} mm", fontsize=10)
        ax.set_ylabel(f"{last.sway_name} sway (mm)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time since the first move started (s); shaded: the moves "
                        "(plant with L1 + 20 %)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
