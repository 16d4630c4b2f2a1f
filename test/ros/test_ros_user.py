"""The package as a ROS 2 user meets it: what the ``ros2`` command line does,
done here at the rclpy level against real node processes — ``ros2 param set`` /
``describe`` through the nodes' parameter services, ``-p name:=value`` as typed, a late
``ros2 topic echo``, a fresh ``ros2 bag record`` — and the plant's refusals of what a drive
must not run."""
from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ros_support import (ClientNode, NodeProcess, _param_client, call, describe, get_params,
                         pick_domain_id, plan_request, ros_env, set_params, spin_until)

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
CFG = ROOT / "config"
BIN = Path(sys.executable).parent


def _stamp(sec, nanosec=0):
    from builtin_interfaces.msg import Time
    return Time(sec=sec, nanosec=nanosec)


def _summary_of(summaries, stamp):
    """The summary of the trajectory sent with ``stamp`` (the plant echoes it)."""
    return next((s for s in summaries if (s.trajectory_stamp.sec, s.trajectory_stamp.nanosec)
                 == (stamp.sec, stamp.nanosec)), None)


_sent = iter(range(1000, 10**6))


def send(system, traj, timeout=60):
    """Publish ``traj`` stamped uniquely and wait for the plant's summary of it."""
    stamp = _stamp(next(_sent))
    traj.header.stamp = stamp
    system.trajectory_pub.publish(traj)
    got = spin_until(system.node, lambda: _summary_of(system.summaries, stamp), timeout)
    assert got is not None, system.plant.output()[-3000:]
    return got


def plan(system, **fields):
    res = call(system.node, system.client, system.request(**fields))
    assert res.success, res.message
    return res


def _copy(traj):
    from rclpy.serialization import deserialize_message, serialize_message
    return deserialize_message(serialize_message(traj), type(traj))


# ------------------------------------------------------------------ refusals
def _points(traj, **change):
    """A copy of ``traj`` with per-point field functions applied (``positions=f``...)."""
    out = _copy(traj)
    for name, f in change.items():
        if name == "time_from_start":
            f(out.points)
            continue
        for k, p in enumerate(out.points):
            setattr(p, name, [f(k, getattr(p, name)[0])])
    return out


def _swap_times(points):
    points[3].time_from_start, points[4].time_from_start = \
        points[4].time_from_start, points[3].time_from_start


REFUSALS = [
    ("joint plan", lambda s: plan(s, plant="joint").trajectory,
     "this plant's actuated joint is 'cart'"),
    ("beam plan", lambda s: plan(s, plant="beam").trajectory,
     "is for joint(s) ['beam_cart']"),
    ("wrong start", lambda s: _points(plan(s, plant="crane").trajectory,
                                      positions=lambda k, p: p + 0.05),
     "starts at 0.05, the plant will be at 0"),
    ("times", lambda s: _points(plan(s, plant="crane").trajectory,
                                time_from_start=_swap_times), "increase strictly"),
    ("nan", lambda s: _points(plan(s, plant="crane").trajectory,
                              accelerations=lambda k, a: math.nan if k == 7 else a),
     "non-finite accelerations at point 7"),
]


@pytest.mark.parametrize("make, words", [r[1:] for r in REFUSALS], ids=[r[0] for r in REFUSALS])
def test_plant_refuses_what_is_not_for_it_and_says_so(ros_system, make, words):
    """A trajectory of another machine, not starting where the plant stands, with times
    out of order or a NaN is not executed: the sender gets a ``refused`` summary with the
    reason (its own execution id and the trajectory's stamp), the plant does not move,
    and a good trajectory runs right after."""
    ros_system.reset_plant()
    from robust_traj.ros.convert import seconds
    traj = make(ros_system)
    got = send(ros_system, traj)
    assert got.status == "refused" and words in got.message, got.message
    assert got.execution_id and got.plant == "crane"
    assert math.isnan(got.residual_peak_sway)
    ok_plan = plan(ros_system, plant="crane")
    # no motion after the refusal: the plant stayed at rest at its start
    at = seconds(got.header.stamp)
    assert all(abs(m.actuated_position) < 1e-9 for m in ros_system.sway
               if seconds(m.header.stamp) > at)
    ok = send(ros_system, ok_plan.trajectory)
    assert ok.status == "done" and ok.execution_id != got.execution_id
    assert ros_system.plant.alive()


def test_plant_refuses_a_known_plan_made_for_another_plant(ros_system):
    """Renamed to the crane's joint, a beam plan is still refused: the plant knows the
    plan by its id (the planner's latched plans) and the plan names the beam."""
    ros_system.reset_plant()
    res = plan(ros_system, plant="beam")
    spin_until(ros_system.node, lambda: any(p.plan_id == res.plan_id
                                            for p in ros_system.plans), 10)
    traj = _copy(res.trajectory)
    traj.joint_names = ["cart"]
    got = send(ros_system, traj)
    assert got.status == "refused" and "was made for 'beam'" in got.message, got.message


# ------------------------------------------------------------------ parameters
def test_read_only_parameters_are_refused_with_a_reason(ros_system):
    """``ros2 param set /plant plant beam`` is refused (it cannot take effect while the
    crane runs) and the value stays; so are the planner's structural parameters."""
    for node_name, name, value in (("plant", "plant", "beam"), ("plant", "step", 0.002),
                                   ("plant", "model", "evaluation"),
                                   ("planner", "plan_history", 5),
                                   ("planner", "service_name", "x")):
        (result,) = set_params(ros_system, node_name, **{name: value})
        assert not result.successful and "read-only" in result.reason, result
    assert get_params(ros_system, "plant", "plant")[0][1] == "crane"


def test_live_parameters_take_effect_and_accept_whole_numbers(ros_system):
    """rate_factor set at run time (as a whole number, as ``ros2 param set`` types it)
    paces the next move; the planner's time_limit applies to the next request; a value
    out of range is refused with the parameter's rule."""
    from rcl_interfaces.msg import ParameterType
    ros_system.reset_plant()
    traj = plan(ros_system, plant="crane").trajectory
    try:
        (ok,) = set_params(ros_system, "plant", rate_factor=3)
        assert ok.successful, ok.reason
        assert get_params(ros_system, "plant", "rate_factor") == \
            [(ParameterType.PARAMETER_DOUBLE, 3.0)]
        t0 = time.monotonic()
        assert send(ros_system, traj).status == "done"
        paced = time.monotonic() - t0
        assert paced > 0.8 * (3.0 + 3.0) / 3  # move + residual window at 3x
    finally:
        assert set_params(ros_system, "plant", rate_factor=0)[0].successful
    ros_system.reset_plant()
    t0 = time.monotonic()
    assert send(ros_system, traj).status == "done"
    assert time.monotonic() - t0 < paced / 2  # as fast as it can again
    (bad,) = set_params(ros_system, "plant", rate_factor=-1.0)  # rclpy's range
    assert not bad.successful and "rate_factor" in bad.reason and "range" in bad.reason
    (bad,) = set_params(ros_system, "plant", start_tolerance=0)  # the strict bound: ours
    assert not bad.successful and "start_tolerance: must be > 0" in bad.reason
    try:
        assert set_params(ros_system, "planner", time_limit=0.001)[0].successful
        res = call(ros_system.node, ros_system.client,
                   ros_system.request(plant="crane", uncertain_parameters=["L1"], beta=20.0))
        assert not res.success and "time" in res.message.lower(), res.message
    finally:
        assert set_params(ros_system, "planner", time_limit=60)[0].successful
    assert plan(ros_system, plant="crane", uncertain_parameters=["L1"])


def test_every_parameter_is_described(ros_system):
    """``ros2 param describe``: every parameter in config/*.yaml is declared with a
    description, read-only unless it is live, and ranges where it has them; and every
    declared parameter appears in the YAML file."""
    import yaml
    from rcl_interfaces.srv import ListParameters
    for node_name, path in (("plant", CFG / "plant.yaml"), ("planner", CFG / "planner.yaml")):
        in_yaml = set(yaml.safe_load(path.read_text())[node_name]["ros__parameters"])
        client = _param_client(ros_system, node_name, ListParameters, "list_parameters")
        listed = set(call(ros_system.node, client, ListParameters.Request(),
                          timeout=20).result.names) - {"use_sim_time",
                                                       "start_type_description_service"}
        assert listed == in_yaml, (node_name, listed ^ in_yaml)
        for d in describe(ros_system, node_name, *sorted(listed)):
            assert len(d.description) > 10, d
    rate, plant, tol = describe(ros_system, "plant", "rate_factor", "plant", "start_tolerance")
    assert not rate.read_only and plant.read_only and not tol.read_only
    assert rate.floating_point_range[0].from_value == 0.0
    assert "[m or rad]" in tol.description and "> 0" in tol.additional_constraints


def test_recorder_parameters_are_its_yaml_and_described(tmp_path):
    """bag_recorder started as a user would with config/recorder.yaml: every declared
    parameter is in the file, each with a description, all read-only."""
    import yaml
    from rcl_interfaces.srv import DescribeParameters, ListParameters
    domain = pick_domain_id()
    proc = NodeProcess("bag_recorder", ["--params-file", str(CFG / "recorder.yaml"), "-p",
                                        f"output:={tmp_path / 'bag'}"], ros_env(domain),
                       tmp_path / "rec.log")
    try:
        with ClientNode(domain) as probe:
            listed = probe.call(ListParameters, "/bag_recorder/list_parameters",
                                ListParameters.Request())
            names = set(listed.result.names) - {"use_sim_time",
                                                "start_type_description_service"}
            descriptors = probe.call(DescribeParameters, "/bag_recorder/describe_parameters",
                                     DescribeParameters.Request(names=sorted(names))
                                     ).descriptors
    finally:
        code = proc.stop()
    assert code == 0, proc.log_path.read_text()
    in_yaml = yaml.safe_load((CFG / "recorder.yaml").read_text())["bag_recorder"]
    assert names == set(in_yaml["ros__parameters"])
    assert all(d.read_only and len(d.description) > 10 for d in descriptors)


# ------------------------------------------------------------------ start-up values
@pytest.mark.parametrize("executable, params, check", [
    ("plant_node", ["-p", "rate_factor:=0", "-p", "residual_window:=3",
                    "-p", "publish_rate:=50"], ("rate_factor", 0.0)),
    ("planner_node", ["-p", "time_limit:=60", "-p", "goal_tolerance:=1"],
     ("time_limit", 60.0)),
    ("bag_recorder", ["-p", "drain_time:=1"], ("drain_time", 1.0)),
], ids=["plant", "planner", "recorder"])
def test_whole_numbers_for_doubles_at_start_up(tmp_path, executable, params, check):
    """``--ros-args -p time_limit:=60`` (an INTEGER to ROS) starts the node, which then
    holds the double."""
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    domain = pick_domain_id()
    extra = ["-p", f"output:={tmp_path / 'bag'}"] if executable == "bag_recorder" else []
    proc = NodeProcess(executable, params + extra, ros_env(domain), tmp_path / "node.log")
    name = {"plant_node": "plant", "planner_node": "planner"}.get(executable, "bag_recorder")
    try:
        with ClientNode(domain) as probe:
            (value,) = probe.call(GetParameters, f"/{name}/get_parameters",
                                  GetParameters.Request(names=[check[0]])).values
    finally:
        code = proc.stop()
    assert value.type == ParameterType.PARAMETER_DOUBLE
    assert parameter_value_to_python(value) == check[1]
    text = proc.log_path.read_text()
    assert code == 0 and "Traceback" not in text, text


# ------------------------------------------------------------------ latched history
def test_a_late_subscriber_gets_only_the_last_summary_and_plan(ros_system):
    """After several moves, a newcomer (``ros2 topic echo --once``) gets the last move's
    summary and the newest plan, not an old history."""
    from robust_traj.ros.qos import LATCHED_QOS
    from robust_traj_interfaces.msg import MoveSummary, Plan
    for _ in range(2):
        ros_system.reset_plant()
        send(ros_system, plan(ros_system, plant="crane").trajectory)
    last = plan(ros_system, plant="crane", uncertain_parameters=["L1"])
    spin_until(ros_system.node, lambda: any(p.plan_id == last.plan_id
                                            for p in ros_system.plans), 10)
    last_summary = ros_system.summaries[-1]
    summaries, plans = [], []
    with ClientNode(ros_system.domain_id, "late_joiner") as late:
        late.node.create_subscription(MoveSummary, "move_summary", summaries.append,
                                      LATCHED_QOS)
        late.node.create_subscription(Plan, "plans", plans.append, LATCHED_QOS)
        late.spin(lambda: False, 5.0)
    assert [s.execution_id for s in summaries] == [last_summary.execution_id]
    assert [p.plan_id for p in plans] == [last.plan_id]


def test_a_fresh_bag_after_earlier_moves_holds_only_its_own(ros_system, tmp_path):
    """A bag started after earlier moves (whose last summary is latched) analyses as the
    one move made while it recorded."""
    from robust_traj.bags.analysis import analyze_bag
    ros_system.reset_plant()
    send(ros_system, plan(ros_system, plant="crane").trajectory)  # an earlier move
    bag = tmp_path / "bag"
    rec = NodeProcess("bag_recorder", ["-p", f"output:={bag}"],
                      ros_env(ros_system.domain_id), tmp_path / "rec.log")
    try:
        def recording():
            return all(any(i.node_name == "bag_recorder" for i in
                           ros_system.node.get_subscriptions_info_by_topic(t))
                       for t in ("/sway", "/move_summary", "/plans"))
        assert spin_until(ros_system.node, recording, 20), rec.output()
        assert set_params(ros_system, "plant", rate_factor=10)[0].successful
        ros_system.reset_plant()
        res = plan(ros_system, plant="crane", uncertain_parameters=["L1"])
        done = send(ros_system, res.trajectory)
        spin_until(ros_system.node, lambda: False, 1.0)
    finally:
        set_params(ros_system, "plant", rate_factor=0)
        assert rec.stop() == 0, rec.output()
    out = analyze_bag(bag)
    assert out["earlier_summaries"] == 1
    assert [m["plan_id"] for m in out["moves"]] == [res.plan_id]
    assert out["moves"][0]["residual_peak_mm"] == pytest.approx(
        done.residual_peak_sway * 1e3, rel=0.02)


# ------------------------------------------------------------------ a system of its own
class OwnSystem:
    """planner_node (a history of 10 plans) and plant_node on a domain of their own, for
    tests that leave the plant unusable or need the plan history."""

    def __init__(self, tmp: Path):
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory

        from robust_traj.ros.qos import LATCHED_QOS, SERVICE_QOS
        from robust_traj_interfaces.msg import MoveSummary
        from robust_traj_interfaces.srv import PlanMotion
        self.domain_id = pick_domain_id()
        self.env = ros_env(self.domain_id)
        self.planner = NodeProcess("planner_node", ["--params-file", str(CFG / "planner.yaml"),
                                                    "-p", "plan_history:=10"],
                                   self.env, tmp / "planner.log")
        # limits out of the way: the fault test's trajectory must reach the simulation
        wide = [a for k in ("position_max", "velocity_max", "acceleration_max")
                for a in ("-p", f"{k}:=1e300")] + ["-p", "position_min:=-1e300"]
        self.plant = NodeProcess("plant_node", ["--params-file", str(CFG / "plant.yaml"),
                                                "-p", "rate_factor:=0", *wide],
                                 self.env, tmp / "plant.log")
        self.probe = ClientNode(self.domain_id, "own_client")
        self.node = self.probe.node
        self.client = self.node.create_client(PlanMotion, "plan_motion",
                                              qos_profile=SERVICE_QOS)
        self.reset = self.node.create_client(Trigger, "reset")
        self.trajectory_pub = self.node.create_publisher(JointTrajectory, "trajectory", 10)
        self.summaries = []
        self.node.create_subscription(MoveSummary, "move_summary", self.summaries.append,
                                      LATCHED_QOS)
        assert self.client.wait_for_service(timeout_sec=20), self.planner.output()
        assert self.reset.wait_for_service(timeout_sec=20), self.plant.output()

    def request(self, **fields):
        return plan_request(**fields)

    def spin(self, predicate, timeout):
        return self.probe.spin(predicate, timeout)

    def close(self):
        self.probe.close()
        return {"planner": self.planner.stop(), "plant": self.plant.stop()}


@pytest.fixture(scope="module")
def own(tmp_path_factory):
    system = OwnSystem(tmp_path_factory.mktemp("own"))
    yield system
    codes = system.close()
    assert codes == {"planner": 0, "plant": 0}, codes


def _call(system, req, timeout=120):
    fut = system.client.call_async(req)
    system.spin(fut.done, timeout)
    assert fut.done()
    return fut.result()


def execute_plan(system, *args, timeout=120):
    return subprocess.run([str(BIN / "execute_plan"), *args], env=system.env,
                          capture_output=True, text=True, timeout=timeout)


class CpuHog:
    """Busy processes on every core (a loaded machine)."""

    def __init__(self, n=None):
        code = "while True: pass"
        self.procs = [subprocess.Popen([sys.executable, "-c", code])
                      for _ in range(n or os.cpu_count() or 2)]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.kill()
            p.wait()


def test_execute_plan_sends_the_newest_plan_under_load(own):
    """With ten latched plans and the machine loaded, ``execute_plan`` without an id
    sends the newest plan (by stamp); ``--plant joint`` the newest joint plan, which this
    crane plant refuses visibly (exit 1, the reason)."""
    ids = {}
    for plant in ("joint", "crane", "joint", "crane"):
        res = _call(own, own.request(plant=plant))
        assert res.success, res.message
        ids[plant] = res.plan_id
    fut = own.reset.call_async(own.reset.srv_type.Request())
    own.spin(fut.done, 20)
    with CpuHog():
        out = execute_plan(own, "--wait")
        joint = execute_plan(own, "--plant", "joint")
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"sent plan {ids['crane']} (crane" in out.stdout, out.stdout
    assert joint.returncode == 1, joint.stdout + joint.stderr
    assert f"sent plan {ids['joint']} (joint" in joint.stdout
    assert "refused" in joint.stderr and "actuated joint is 'cart'" in joint.stderr


def test_execute_plan_waits_for_a_history_that_is_late(own):
    """A planner whose latched history is still empty when ``execute_plan`` matches it
    (it is computing its first plan, or a loaded machine delivers the history late): the
    plan that arrives 2 s later is sent, not "no plan" after the 0.5 s settle window."""
    from robust_traj.ros.qos import LAST_ONE_QOS, LATCHED_QOS
    from robust_traj_interfaces.msg import Plan
    res = _call(own, own.request(plant="crane"))
    assert res.success, res.message
    seen = []
    own.node.create_subscription(Plan, "plans", seen.append, LATCHED_QOS)
    own.spin(lambda: any(p.plan_id == res.plan_id for p in seen), 20)
    plan_msg = next(p for p in seen if p.plan_id == res.plan_id)
    later = own.node.create_publisher(Plan, "plans_later", LAST_ONE_QOS)
    fut = own.reset.call_async(own.reset.srv_type.Request())
    own.spin(fut.done, 20)
    proc = subprocess.Popen([str(BIN / "execute_plan"), "--ros-args", "-r",
                             "plans:=plans_later"], env=own.env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        own.spin(lambda: later.get_subscription_count() > 0, 20)
        assert later.get_subscription_count() == 1
        own.spin(lambda: proc.poll() is not None, 2.0)
        assert proc.poll() is None, proc.communicate()
        later.publish(plan_msg)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        own.node.destroy_publisher(later)
    assert proc.returncode == 0, out + err
    assert f"sent plan {res.plan_id} (crane" in out, out


def test_execute_plan_names_a_plans_publisher_whose_qos_does_not_match(own):
    """A publisher on the plans topic that is in the graph but volatile (a latched reader
    cannot match it): ``execute_plan`` says so after its timeout, exit 1, instead of
    "no plan"."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from robust_traj_interfaces.msg import Plan
    volatile = own.node.create_publisher(
        Plan, "plans_volatile", QoSProfile(depth=1, durability=DurabilityPolicy.VOLATILE,
                                           reliability=ReliabilityPolicy.RELIABLE))
    try:
        # 10 s: within 3 s a loaded machine (two test workers) had not yet shown
        # execute_plan's node the publisher in the graph ("no planner publishes")
        out = execute_plan(own, "--timeout", "10", "--ros-args", "-r",
                           "plans:=plans_volatile")
    finally:
        own.node.destroy_publisher(volatile)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "do not match this subscription" in out.stderr, out.stderr


def test_execute_plan_wait_reports_this_execution_not_an_earlier_one(own):
    """``execute_plan ID --wait`` twice on the same plan: each waits for the summary of
    its own execution (a different execution id each time, both seen on the summary
    topic), not the latched summary of the first."""
    res = _call(own, own.request(plant="crane"))
    assert res.success
    runs = []
    for _ in range(2):
        fut = own.reset.call_async(own.reset.srv_type.Request())
        own.spin(fut.done, 20)
        out = execute_plan(own, res.plan_id, "--wait")
        assert out.returncode == 0, out.stdout + out.stderr
        runs.append(out.stdout.strip().splitlines()[-1].split(":")[0])
    assert runs[0] != runs[1] and all("-move" in r for r in runs), runs
    def done():
        return sorted({s.execution_id for s in own.summaries
                       if s.plan_id == res.plan_id and s.status == "done"})
    own.spin(lambda: len(done()) == 2, 10)
    assert done() == sorted(runs)


def test_a_fault_in_the_simulation_refuses_everything_after(own):
    """A trajectory whose accelerations (1e250, finite; this plant's limits set out of the
    way, else it is refused) make the simulated state overflow stops the simulation: the
    move is reported ``failed`` with the reason, and from then on every trajectory is
    refused and ``reset`` answers false; the node does not keep
    serving as if nothing happened (run last: it leaves this plant unusable)."""
    from std_srvs.srv import Trigger
    res = _call(own, own.request(plant="crane"))
    fut = own.reset.call_async(Trigger.Request())
    own.spin(fut.done, 20)
    wild = _copy(res.trajectory)
    for p in wild.points[1:-1]:
        p.accelerations = [1e250]
    wild.header.stamp = _stamp(7)
    own.trajectory_pub.publish(wild)
    failed = own.spin(lambda: _summary_of(own.summaries, wild.header.stamp), 30)
    assert failed and failed.status == "failed", own.plant.output()[-2000:]
    assert "no longer finite" in failed.message
    good = _copy(res.trajectory)
    good.header.stamp = _stamp(8)
    own.trajectory_pub.publish(good)
    refused = own.spin(lambda: _summary_of(own.summaries, good.header.stamp), 30)
    assert refused and refused.status == "refused"
    assert "simulation stopped" in refused.message, refused.message
    fut = own.reset.call_async(Trigger.Request())
    own.spin(fut.done, 20)
    assert not fut.result().success and "restart" in fut.result().message
    assert own.plant.alive() and "[FATAL]" in own.plant.output()


@pytest.mark.parametrize("model, coordinates", [
    ("planning", ["q1", "q2", "qs", "beam_cart"]),
    ("evaluation", [f"{c}{i}" for i in range(1, 6) for c in "wr"] + ["beam_cart"]),
])
def test_the_plant_simulates_the_model_it_is_told(tmp_path, model, coordinates):
    """``plant: beam5`` simulates the two-mode reduction its plans are made on, or with
    ``model: evaluation`` the full five-element beam the scenario judges them on (every
    coordinate on joint_states; the actuated one under the beam's joint name)."""
    from sensor_msgs.msg import JointState

    from robust_traj.ros.qos import STREAM_QOS
    domain = pick_domain_id()
    plant = NodeProcess("plant_node", ["-p", "plant:=beam5", "-p", f"model:={model}"],
                        ros_env(domain), tmp_path / "plant.log")
    try:
        with ClientNode(domain) as probe:
            got = []
            probe.node.create_subscription(JointState, "joint_states", got.append, STREAM_QOS)
            assert probe.spin(lambda: got, 30), plant.output()
            assert list(got[-1].name) == coordinates
    finally:
        assert plant.stop() == 0, plant.output()
