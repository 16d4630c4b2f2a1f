"""The end-to-end demo (``make demo``): planner and plant nodes as separate processes, a
robust crane plan, the ZVD-shaped move users run today (``method: zvd``), a nominal plan
and a plan robust over L1 +- 20 % with a residual tolerance of 1 mm (``range_parameters``),
executed one after another on a plant whose upper cable is 20 % longer than the
planner's model, the measured sway printed beside the predictions; then a new goal
mid-move, re-planned robustly, beside a nominal re-plan and finishing the first move
before a second (``demo_replan``).

Writes ``OUT/metrics.json``, ``OUT/sway.png`` and ``OUT/replan.png``, and records the run
(``bag_recorder``, a third child process) to the bag ``OUT/bag/``, whose ``robust-traj
analyze-bag`` figures are printed beside the plant's.  The plant runs at 10x real time
(``--rate-factor``) and publishes at its default 100 Hz of simulation time (its summary
uses every 1 ms step).  As fast as it can, it publishes a move's samples in bursts that
overrun the best-effort stream's transport queue when the recorder is slow to take them
(the demo warns if the bag has gaps).  Every
process is stopped with SIGINT and must exit cleanly.  Exit code 0 on success, 1 when a step fails.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

from ..ros.processes import NodeProcess
from .demo_calls import plan_crane, wait_for_summary
from .demo_replan import plot_replans, print_replans, run_replans

ROOT = Path(__file__).resolve().parents[2]
MM = 1e3
# (label, the PlanMotion request's fields besides plant: crane): the moves, in order
MOVES = (("robust", {"uncertain_parameters": ["L1"]}),
         ("zvd", {"uncertain_parameters": ["L1"], "method": "zvd"}),
         ("nominal", {}),
         ("range", {"range_parameters": ["L1"], "range_half_widths": [0.2],
                    "residual_tolerance": 0.001}))
COLORS = {"robust": "tab:blue", "zvd": "tab:green", "nominal": "tab:red",
          "range": "tab:purple"}


def _share_config() -> Path:
    """config/ of the source tree, else of the installed package."""
    if (ROOT / "config" / "planner.yaml").is_file():
        return ROOT / "config"
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory("robust_traj")) / "config"


def run(out: Path, rate_factor: float, timeout: float) -> dict:
    """Start the nodes, plan and execute MOVES, stop the nodes; the metrics (and
    ``OUT/sway.png``)."""
    import rclpy
    from rclpy.node import Node
    from trajectory_msgs.msg import JointTrajectory

    from robust_traj_interfaces.msg import MoveSummary, Sway
    from robust_traj_interfaces.srv import PlanMotion

    from ..ros.qos import LATCHED_QOS, SERVICE_QOS, STREAM_QOS

    bag = out / "bag"
    children = _start_children(out, bag, rate_factor)
    rclpy.init()
    node = Node("demo_client")
    summaries, sway = [], []
    node.create_subscription(MoveSummary, "move_summary", summaries.append, LATCHED_QOS)
    node.create_subscription(Sway, "sway", sway.append, STREAM_QOS)  # for the plot
    client = node.create_client(PlanMotion, "plan_motion", qos_profile=SERVICE_QOS)
    pub = node.create_publisher(JointTrajectory, "trajectory", 10)
    codes = {}
    try:
        reset = _wait_until_ready(node, client, pub)
        moves, done = _execute_moves(node, client, reset, pub, summaries, timeout)
        _drain_sway(node, sway, done)
        replan, replan_done = run_replans(node, client, reset, pub, summaries, timeout)
        _drain_sway(node, sway, replan_done["finish then move"][-1])
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for name, child in children.items():
            codes[name] = child.stop()

    by_id = {s.plan_id: s for s in summaries if s.status == "done"}
    metrics, curves = _metrics(moves, by_id)
    metrics["process_exit_codes"] = codes
    metrics["sway_samples_received"] = len(sway)
    metrics["replan"] = replan
    _bag_figures(metrics, bag)
    _plot(out / "sway.png", curves, sway, moves, by_id)
    plot_replans(out / "replan.png", sway, replan_done, replan)
    return metrics


def _start_children(out: Path, bag: Path, rate_factor: float) -> dict:
    """The planner, plant and recorder nodes started (by module name: the keys of the
    exit codes and of the logs), the recorder into a fresh ``bag``."""
    cfg = _share_config()
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    children = {
        "planner_node": NodeProcess("planner_node", ["--params-file",
                                                     str(cfg / "planner.yaml")], env,
                                    out / "planner_node.log", module="planner_node"),
        "plant_node": NodeProcess("plant_node", ["--params-file", str(cfg / "plant.yaml"),
                                                 "-p", f"rate_factor:={rate_factor}"], env,
                                  out / "plant_node.log", module="plant_node")}
    shutil.rmtree(bag, ignore_errors=True)
    children["recorder_node"] = NodeProcess(
        "bag_recorder", ["-p", f"output:={bag}", "-p", "storage:=mcap"], env,
        out / "recorder_node.log", module="recorder_node")
    return children


def _wait_until_ready(node, client, pub):
    """Wait (30 s each) for the planning service, the plant's trajectory subscription,
    its reset service and the recorder's subscriptions; the reset client."""
    import rclpy
    from std_srvs.srv import Trigger

    if not client.wait_for_service(timeout_sec=30):
        raise RuntimeError("the planning service did not appear")
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            raise RuntimeError("the plant node did not subscribe to the trajectory topic")
        rclpy.spin_once(node, timeout_sec=0.1)
    reset = node.create_client(Trigger, "reset")
    if not reset.wait_for_service(timeout_sec=30):
        raise RuntimeError("the plant's reset service did not appear")
    deadline = time.monotonic() + 30
    while not all(any(i.node_name == "bag_recorder"
                      for i in node.get_subscriptions_info_by_topic(t))
                  for t in ("/sway", "/joint_states", "/plans", "/move_summary")):
        if time.monotonic() > deadline:
            raise RuntimeError("the recorder did not subscribe to every topic")
        rclpy.spin_once(node, timeout_sec=0.1)
    return reset


def _execute_moves(node, client, reset, pub, summaries, timeout):
    """Plan each of MOVES, reset the plant to rest, publish the plan and wait for the
    plant's summary; ({label: PlanMotion response}, the last move's summary)."""
    import rclpy
    from std_srvs.srv import Trigger

    moves = {}
    for label, fields in MOVES:
        t0 = time.monotonic()
        res = plan_crane(node, client, fields, timeout, f"{label} plan")
        print(f"[demo] {label} plan {res.plan_id}: {res.message} "
              f"(round trip {time.monotonic() - t0:.2f} s)")
        # each move from rest: the undamped crane keeps the last move's residual sway
        fut = reset.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
        pub.publish(res.trajectory)
        moves[label] = res
        done = wait_for_summary(node, summaries, res.plan_id, timeout, f"the {label} move")
    return moves, done


def _drain_sway(node, sway, done):
    """The plot's stream: take the samples up to the last move's end (best effort, at
    rest the plant publishes too, so a backlog may still be queued behind them)."""
    import rclpy

    from ..ros.convert import seconds

    last = seconds(done.header.stamp)
    end = time.monotonic() + 15
    while time.monotonic() < end and not (
            sway and seconds(sway[-1].header.stamp) >= last - 1e-6):
        rclpy.spin_once(node, timeout_sec=0.05)


def _metrics(moves, by_id):
    """(metrics, curves): each move's measured, predicted and offline re-simulated
    figures, the robust move's at the top; the offline sway curves for the plot."""
    from ..models.scenarios import load_scenario

    plant = load_scenario("crane").plant()
    metrics = {"scenario": "crane", "sway_measure": None, "unit": "mm", "moves": {}}
    curves = {}
    for label, res in moves.items():
        s = by_id[res.plan_id]
        params = dict(zip(s.parameter_names, s.parameter_values))
        metrics["sway_measure"] = s.sway_name
        metrics["plant_parameters"] = params
        metrics["moves"][label], curves[label] = _move_metrics(plant, label, res, s, params)
    rob = metrics["moves"]["robust"]
    metrics.update(transient_peak_mm=rob["measured"]["transient_peak_mm"],
                   residual_peak_mm=rob["measured"]["residual_peak_mm"],
                   predicted_transient_peak_mm=rob["predicted"]["transient_peak_mm"],
                   predicted_residual_peak_mm=rob["predicted"]["residual_peak_mm"])
    return metrics, curves


def _move_metrics(plant, label, res, s, params):
    """(the figures of one move, (t, offline sway, summary)): ``res`` the planner's
    answer, ``s`` the plant's summary, the trajectory re-simulated offline on the plant's
    ``params``."""
    from ..measures.metrics import sway_metrics
    from ..ros.convert import samples_from_msg
    from ..simulation.simulate import simulate
    from ..trajectory.rebuild import SampledReference

    fields = dict(MOVES)[label]
    pv = plant.parameter_vector(params)
    samples = samples_from_msg(res.trajectory)
    ref = SampledReference(samples, use_effort=False)
    sim = simulate(plant, pv, lambda t: float(ref(t)), samples.duration,
                   t_end=samples.duration + s.residual_window,
                   x0=plant.rest_state(samples.positions[0], pv), dt=1e-3,
                   breakpoints=list(samples.t))
    offline = plant.sway_numeric(sim.x.T, s.sway_name, pv)
    figures = sway_metrics(sim.t, offline, samples.duration, s.residual_window)
    labels = list(res.perturbation_labels)
    entry = {
        "plan_id": res.plan_id,
        "method": fields.get("method") or "tpbvp",
        "robust_to": list(fields.get("uncertain_parameters", []))
        if label == "robust" else [],
        "range": {"parameters": fields["range_parameters"],
                  "half_widths": fields["range_half_widths"],
                  "residual_tolerance_mm": fields["residual_tolerance"] * MM,
                  "worst_residual_mm": res.range_worst_residual_sway * MM}
        if "range_parameters" in fields else None,
        "measured": {"transient_peak_mm": s.transient_peak_sway * MM,
                     "transient_rms_mm": s.transient_rms_sway * MM,
                     "residual_peak_mm": s.residual_peak_sway * MM},
        "predicted": {"transient_peak_mm": res.predicted_peak_sway * MM,
                      "residual_peak_mm": res.predicted_residual_sway * MM,
                      "worst_residual_peak_mm": res.predicted_worst_residual_sway * MM,
                      "perturbed_residual_peak_mm": {
                          k: v * MM for k, v in zip(labels, res.perturbed_residual_sway)},
                      "model": "the planner's model (nominal L1)"},
        "offline_on_plant": {"transient_peak_mm": figures["transient_peak"] * MM,
                             "residual_peak_mm": figures["residual_peak"] * MM,
                             "model": "solve_ivp (rtol 1e-10) of the same trajectory on "
                                      "the plant's parameters"},
        "solve_time_s": res.solve_time,
    }
    return entry, (sim.t, offline, s)


def _bag_figures(metrics, bag: Path):
    """``analyze_bag``'s figures of each move added to ``metrics``; a warning when the
    bag misses sway samples of a move."""
    from ..bags.analysis import analyze_bag

    analysed = {m["plan_id"]: m for m in analyze_bag(bag)["moves"]}
    metrics["bag"] = str(bag)
    for label, m in metrics["moves"].items():
        a = analysed[m["plan_id"]]
        m["analyze_bag"] = {k: a[k] for k in ("transient_peak_mm", "transient_rms_mm",
                                              "residual_peak_mm", "settling_time_s",
                                              "samples_transient", "samples_residual",
                                              "max_gap_s", "covered_residual_s")}
        if a["max_gap_s"] > 1.5 / 100 or \
                a["covered_residual_s"] < a["residual_window_s"] - 1.5 / 100:
            print(f"[demo] warning: the bag misses sway samples of the {label} move (largest "
                  f"gap {a['max_gap_s'] * 1e3:.1f} ms, residual window covered "
                  f"{a['covered_residual_s']:.3f} of {a['residual_window_s']:.3f} s)")


def _plot(path, curves, sway, moves, by_id):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..ros.convert import seconds

    labels = [m[0] for m in MOVES]
    fig, axes = plt.subplots(len(labels), 1, figsize=(9, 3.1 * len(labels)), sharex=True,
                             sharey=True)
    for ax, label in zip(axes, labels):
        t, offline, s = curves[label]
        # the plant node's stream, on the move's own clock
        stamps, values = [], []
        for m in sway:
            tt = seconds(m.header.stamp)
            stamps.append(tt)
            values.append(m.values[list(m.names).index(s.sway_name)])
        ax.plot(t, offline * MM, color="0.6", lw=2.5, label="offline re-simulation")
        if stamps:
            stamps = np.array(stamps)
            t0 = seconds(s.header.stamp) - (s.duration + s.residual_window)
            keep = (stamps > t0 + 1e-9) & (stamps <= t0 + s.duration + s.residual_window)
            ax.plot(stamps[keep] - t0, np.array(values)[keep] * MM, ".", ms=2,
                    color=COLORS[label], label="plant_node /sway")
        ax.axvspan(0, s.duration, color="0.92", zorder=-1)
        ax.axvline(s.duration, color="k", lw=0.8)
        ax.set_ylabel(f"{s.sway_name} sway (mm)")
        name = {"zvd": "ZVD-shaped poly5 move (method zvd)",
                "range": "plan robust over L1 +-20 % within 1 mm"}.get(label, f"{label} plan")
        ax.set_title(f"{name} on the plant with L1 + 20 %: transient peak "
                     f"{s.transient_peak_sway * MM:.1f} mm, residual peak "
                     f"{s.residual_peak_sway * MM:.2f} mm", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time since the move started (s); shaded: the move")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="demo_output", help="output directory")
    ap.add_argument("--rate-factor", type=float, default=10.0,
                    help="plant speed in simulated seconds per wall second (0: fastest)")
    ap.add_argument("--timeout", type=float, default=240.0,
                    help="s per step")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        metrics = run(out, args.rate_factor, args.timeout)
    except Exception as exc:  # noqa: BLE001 - report and fail the job
        print(f"[demo] FAILED: {exc}", file=sys.stderr)
        for log in sorted(out.glob("*_node.log")):
            print(f"--- {log.name}\n{log.read_text()[-3000:]}", file=sys.stderr)
        return 1
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    print(f"\n[demo] crane 0.3 m in 3 s, plant with L1 = {metrics['plant_parameters']['L1']:g} m"
          f" (planner's model: 0.47 m); {metrics['sway_measure']} sway in mm")
    print(f"{'plan':8} {'':22} {'transient peak':>15} {'residual peak':>14}")
    for label, m in metrics["moves"].items():
        for kind, name in (("measured", "measured by plant_node"),
                           ("offline_on_plant", "offline, same plant"),
                           ("analyze_bag", "analyze-bag, the bag"),
                           ("predicted", "predicted, model L1")):
            print(f"{label:8} {name:22} {m[kind]['transient_peak_mm']:15.3f} "
                  f"{m[kind]['residual_peak_mm']:14.4f}")
        worst = m["predicted"]["worst_residual_peak_mm"]
        print(f"{label:8} {'predicted worst +-20%':22} {'':15} {worst:14.4f}")
    print_replans(metrics["replan"])
    print(f"[demo] wrote {out / 'metrics.json'}, {out / 'sway.png'} and {metrics['bag']}; "
          f"exit codes {metrics['process_exit_codes']}")
    bad = {k: v for k, v in metrics["process_exit_codes"].items() if v != 0}
    if bad:
        print(f"[demo] FAILED: processes did not exit cleanly: {bad}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
