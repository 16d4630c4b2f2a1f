"""Bags recorded from live nodes (both storage formats) against the move summaries and the
demo's report.  Slow (a module set-up of about 20 s): run by make test-slow and .ci/run;
the default run records live bags in test_ros_user."""
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin

from robust_traj.bags.analysis import analyze_bag

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}


# ------------------------------------------------------------------ live nodes
class LiveRun:
    """planner_node, plant_node (L1 + 20 %, 10x real time, publishing at its default
    100 Hz of simulation time: every tenth 1 ms step, which changes the figures by far less
    than 1 %; as fast as it can, or publishing every step, the plant overruns the
    best-effort stream when the Python recorders are slow on a busy machine, and samples
    are dropped) and two bag_recorders (mcap, sqlite3) as separate processes; a robust and a
    nominal crane move, the plant reset before each; the MoveSummary messages received
    here, live."""

    def __init__(self, tmp: Path):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory

        from robust_traj.ros.qos import LATCHED_QOS, SERVICE_QOS
        from robust_traj_interfaces.msg import MoveSummary
        from robust_traj_interfaces.srv import PlanMotion
        from ros_support import NodeProcess, pick_domain_id, ros_env

        self.domain_id = pick_domain_id()
        env = ros_env(self.domain_id)
        cfg = ROOT / "config"
        self.bags = {s: tmp / f"bag_{s}" for s in STORAGES}
        self.procs = {
            "planner": NodeProcess("planner_node", ["--params-file", str(cfg / "planner.yaml")],
                                   env, tmp / "planner.log"),
            "plant": NodeProcess("plant_node", ["--params-file", str(cfg / "plant.yaml"), "-p",
                                                "rate_factor:=10.0", "-p",
                                                "publish_rate:=100.0"], env, tmp / "plant.log")}
        for s, bag in self.bags.items():
            self.procs[f"recorder_{s}"] = NodeProcess(
                "bag_recorder", ["-r", f"__node:=rec_{s}", "-p", f"output:={bag}",
                                 "-p", f"storage:={s}"], env, tmp / f"rec_{s}.log")
        # a context of our own, on the run's domain (the session's ros_system has another)
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=self.domain_id)
        self.node = Node("bag_test_client", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.summaries, self.plans, self.robust_of = [], {}, {}
        self.node.create_subscription(MoveSummary, "move_summary", self.summaries.append,
                                      LATCHED_QOS)
        client = self.node.create_client(PlanMotion, "plan_motion", qos_profile=SERVICE_QOS)
        reset = self.node.create_client(Trigger, "reset")
        pub = self.node.create_publisher(JointTrajectory, "trajectory", 10)
        try:
            assert client.wait_for_service(timeout_sec=20), self.procs["planner"].output()
            assert reset.wait_for_service(timeout_sec=20), self.procs["plant"].output()
            assert self.spin_until(lambda: pub.get_subscription_count() > 0, 20)

            def recorders_ready():
                return all(sum(i.node_name.startswith("rec_") for i in
                               self.node.get_subscriptions_info_by_topic(t)) == 2
                           for t in ("/sway", "/joint_states", "/plans", "/move_summary"))
            assert self.spin_until(recorders_ready, 20), self.procs["recorder_mcap"].output()
            for robust in (["L1"], []):
                req = PlanMotion.Request()
                req.plant, req.uncertain_parameters = "crane", robust
                res = self.call(client, req)
                assert res.success, res.message
                self.plans[res.plan_id] = res
                self.robust_of[res.plan_id] = tuple(robust)
                self.call(reset, Trigger.Request())
                n = len(self.summaries)
                pub.publish(res.trajectory)
                assert self.spin_until(lambda: len(self.summaries) > n, 60), \
                    self.procs["plant"].output()
        finally:
            self.node.destroy_node()
            self.executor.shutdown()
            rclpy.shutdown(context=self.ctx)
            # recorders first: SIGINT drains their queues and closes the bags
            self.codes = {k: p.stop() for k, p in sorted(self.procs.items(),
                                                         key=lambda kv: "recorder" not in kv[0])}

    def spin_until(self, predicate, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return bool(predicate())

    def call(self, client, request, timeout=120):
        fut = client.call_async(request)
        self.spin_until(fut.done, timeout)
        assert fut.done(), "no answer"
        return fut.result()



@pytest.fixture(scope="module")
def live(tmp_path_factory):
    run = LiveRun(tmp_path_factory.mktemp("live"))
    assert all(c == 0 for c in run.codes.values()), run.codes  # SIGINT: clean exits
    return run



def _offline_peaks(summary) -> dict:
    """{robust tuple: (transient peak, residual peak)} of the crane plans of LiveRun,
    planned in this process and integrated by solve_ivp (DOP853, rtol 1e-10) on the
    plant's parameters (from the summary), peaks by numpy over [0, T] and [T, T + W]."""
    from robust_traj.models.scenarios import load_scenario
    from robust_traj.planning.planner import Planner
    from robust_traj.simulation.verify import run_plan
    sc = load_scenario("crane")
    plant = sc.plant()
    params = dict(zip(summary.parameter_names, summary.parameter_values))
    pv = plant.parameter_vector(params)
    out = {}
    for robust in (("L1",), ()):
        plan = Planner().plan(plant, sc.parameters, start=sc.start, goal=sc.goal,
                              duration=sc.duration_for(robust), robust=robust)
        sim = run_plan(plant, pv, plan, summary.residual_window)
        sway = plant.sway_numeric(sim.x.T, "physical", pv)
        during = sim.t <= plan.duration
        out[robust] = (float(np.max(np.abs(sway[during]))),
                       float(np.max(np.abs(sway[~during | (sim.t == plan.duration)]))))
    return out



@pytest.mark.parametrize("storage", list(STORAGES))
def test_live_bag_matches_move_summary(live, storage):
    """The analyser's figures of the recorded bag are the plant node's MoveSummary
    figures (received live here) within 1 % (the plant's from every 1 ms step, the bag's
    from every 10 ms), and those of an independent offline computation (solve_ivp)."""
    r = analyze_bag(live.bags[storage])
    assert r["skipped_messages"] == 0 and len(r["moves"]) == 2
    by_id = {m["plan_id"]: m for m in r["moves"]}
    for k, s in enumerate(live.summaries):
        m = by_id[s.plan_id]
        assert m["source"] == "move_summary" and s.sway_name == r["sway_measure"] == "physical"
        for key, value in (("transient_peak_mm", s.transient_peak_sway),
                           ("transient_rms_mm", s.transient_rms_sway),
                           ("residual_peak_mm", s.residual_peak_sway)):
            assert m[key] == pytest.approx(value * 1e3, rel=0.01), (key, m[key], value)
        # nothing lost: a sample every 10 ms through the move and its window
        assert m["samples_transient"] >= 300 and m["samples_residual"] >= 300
        assert m["max_gap_s"] == pytest.approx(0.01, abs=1e-6)
        plan = live.plans[s.plan_id]
        assert m["predicted_residual_peak_mm"] == pytest.approx(
            plan.predicted_residual_sway * 1e3)
    # and an independent computation: the same plans planned here, re-simulated with
    # solve_ivp on the plant's parameters, their peaks taken with plain numpy
    independent = _offline_peaks(live.summaries[0])
    for s in live.summaries:
        m = by_id[s.plan_id]
        peak, residual = independent[live.robust_of[s.plan_id]]
        assert m["transient_peak_mm"] == pytest.approx(peak * 1e3, rel=0.01)
        assert m["residual_peak_mm"] == pytest.approx(residual * 1e3, rel=0.01)
    print(f"{storage}: " + "; ".join(
        f"{m['plan_id']}: peak {m['transient_peak_mm']:.4f}, rms {m['transient_rms_mm']:.4f},"
        f" residual {m['residual_peak_mm']:.4f} mm (plant: "
        f"{m['plant_reported']['transient_peak_mm']:.4f}, "
        f"{m['plant_reported']['transient_rms_mm']:.4f}, "
        f"{m['plant_reported']['residual_peak_mm']:.4f})" for m in r["moves"]))



def test_live_bag_moves_from_plans_and_motion(live):
    """Without the summaries (--topics /sway /plans, then /sway alone) the moves are found
    from the cart's motion, matched to their plans, and the figures agree within 1 %."""
    by_plan = {m["plan_id"]: m for m in
               analyze_bag(live.bags["mcap"], topics=["/sway", "/plans"])["moves"]}
    motion = analyze_bag(live.bags["mcap"], topics=["/sway"])["moves"]
    assert len(motion) == 2
    for s, mo in zip(live.summaries, motion):
        m = by_plan[s.plan_id]
        assert m["source"] == "plan+motion" and mo["source"] == "motion"
        for r in (m, mo):
            for key, value in (("transient_peak_mm", s.transient_peak_sway),
                               ("transient_rms_mm", s.transient_rms_sway),
                               ("residual_peak_mm", s.residual_peak_sway)):
                assert r[key] == pytest.approx(value * 1e3, rel=0.01), (key, r, value)



def test_live_bag_is_a_rosbag2_bag(live):
    """Version 9, cdr, each format's storage; the message definitions and the type hashes
    rosidl generated for robust_traj_interfaces; readable with rosbags' AnyReader from
    the bag's own definitions (no typestore given)."""
    import yaml
    from rosbags.highlevel import AnyReader
    for storage, bag in live.bags.items():
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert meta["version"] == 9 and meta["storage_identifier"] == storage
        topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
        assert set(topics) == {"/plans", "/sway", "/joint_states", "/move_summary"}
        # published in pairs (the moves' completeness is checked on /sway elsewhere)
        n_sway, n_js = topics["/sway"]["message_count"], topics["/joint_states"]["message_count"]
        assert n_sway >= 1000 and abs(n_sway - n_js) <= 0.05 * n_sway
        share = Path(sys.prefix) / "share" / "robust_traj_interfaces" / "msg"
        for name, msg in (("/sway", "Sway"), ("/plans", "Plan"), ("/move_summary",
                                                                   "MoveSummary")):
            tm = topics[name]["topic_metadata"]
            assert tm["serialization_format"] == "cdr"
            rosidl = json.loads((share / f"{msg}.json").read_text())["type_hashes"][0]
            assert tm["type_description_hash"] == rosidl["hash_string"]
        offered = topics["/sway"]["topic_metadata"]["offered_qos_profiles"]
        assert offered[0]["reliability"] == "best_effort"
        with AnyReader([bag]) as reader:
            conns = [c for c in reader.connections if c.topic == "/move_summary"]
            got = [reader.deserialize(raw, c.msgtype).plan_id
                   for c, _, raw in reader.messages(connections=conns)]
        assert sorted(got) == sorted(s.plan_id for s in live.summaries)



# ------------------------------------------------------------------ the demo
@pytest.mark.slow  # the whole demo, its range plan included: 50 s on the shared 2 cores
def test_demo_bag_residual_is_the_demo_report(tmp_path):
    """``make demo``'s run (here into tmp_path): ``robust-traj analyze-bag`` on its bag
    prints the residual peaks of the demo's own report (its analyze-bag row, to the printed
    4 decimals), and they are the plant node's measured ones within 1 % (the bag holds the
    100 Hz stream, the plant's summary every 1 ms step)."""
    from ros_support import pick_domain_id, ros_env
    env = ros_env(pick_domain_id())
    out = tmp_path / "demo"
    p = subprocess.run([sys.executable, "-m", "robust_traj.apps.demo", "--out", str(out)],
                       env=env, capture_output=True, text=True, timeout=600, cwd=str(ROOT))
    assert p.returncode == 0, p.stdout + p.stderr
    demo = {m.group(1): m.group(2) for m in re.finditer(
        r"^(robust|zvd|nominal|range)\s+measured by plant_node\s+\S+\s+(\S+)$", p.stdout,
        re.M)}
    beside = {m.group(1): m.group(2) for m in re.finditer(
        r"^(robust|zvd|nominal|range)\s+analyze-bag, the bag\s+\S+\s+(\S+)$", p.stdout,
        re.M)}
    assert set(demo) == {"robust", "zvd", "nominal", "range"} and set(beside) == set(demo), \
        p.stdout
    for label in demo:
        assert float(beside[label]) == pytest.approx(float(demo[label]), rel=0.01), p.stdout
    a = subprocess.run([str(BIN / "robust-traj"), "analyze-bag", str(out / "bag")],
                       capture_output=True, text=True, timeout=60)
    assert a.returncode == 0, a.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    rows = {}
    for line in a.stdout.splitlines()[2:-1]:
        cols = line.split()
        rows[cols[1]] = cols[6]  # plan id -> residual (mm, 4 decimals)
    for label, m in metrics["moves"].items():
        assert rows[m["plan_id"]] == beside[label], (a.stdout, p.stdout)
    print("demo residual (plant_node, demo's analyze-bag row) vs analyze-bag:",
          {k: (demo[k], beside[k], rows[metrics["moves"][k]["plan_id"]]) for k in demo})
