"""The hoist (two inputs: joints cart and hoist) through the real nodes: the session's
planner_node plans it as a two-joint JointTrajectory and refuses what a two-input plant
cannot take, by name; a plant_node process of its own (``plant:=hoist``, topics under
``NS``) executes the plan, publishes both joints on joint_states and a MoveSummary whose
figures are the planner's prediction, recorded by a bag_recorder whose bag
``analyze-bag`` reads."""
from __future__ import annotations

import math

import pytest

from ros_support import NodeProcess, call, ros_env, spin_until

from robust_traj.models.scenarios import load_scenario

pytestmark = pytest.mark.ros

HOIST = load_scenario("hoist")
NS = "hoist"
START, GOAL = (0.0, 0.8), (0.3, 0.47)


@pytest.fixture(scope="module")
def robust_plan(ros_system):
    """The planner node's robust hoist plan (uncertain L2): the response."""
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="hoist", uncertain_parameters=["L2"]))
    assert res.success, res.message
    return res


def test_the_planner_answers_a_two_joint_trajectory(ros_system, robust_plan):
    """The hoist's plan is a JointTrajectory of joints (cart, hoist): 301 points every
    10 ms, each with a position, velocity and acceleration per joint, the first at rest
    at the start (0, 0.8), the last at the goal (0.3, 0.47) with |velocity| below 1e-9;
    the Plan message's resolved request carries the per-joint start and goal."""
    traj = robust_plan.trajectory
    assert list(traj.joint_names) == ["cart", "hoist"]
    assert len(traj.points) == 301
    for p in traj.points:
        assert len(p.positions) == len(p.velocities) == len(p.accelerations) == 2
        assert len(p.effort) == 0
    first, last = traj.points[0], traj.points[-1]
    assert list(first.positions) == pytest.approx(START, abs=1e-12)
    assert list(first.velocities) == [0.0, 0.0]
    assert list(last.positions) == pytest.approx(GOAL, abs=1e-9)
    assert max(abs(v) for v in last.velocities) < 1e-9
    assert last.time_from_start.sec == 3 and last.time_from_start.nanosec == 0
    assert robust_plan.predicted_residual_sway < 1e-6 < robust_plan.predicted_peak_sway
    assert list(robust_plan.perturbation_labels) == ["L2*0.8", "L2*1.2"]
    plan = spin_until(ros_system.node, lambda: next(
        (m for m in ros_system.plans if m.plan_id == robust_plan.plan_id), None), 10)
    assert plan is not None
    assert list(plan.resolved.start_positions) == list(START)
    assert list(plan.resolved.goal_positions) == list(GOAL)
    assert plan.resolved.start_position == plan.resolved.goal_position == 0.0


@pytest.mark.parametrize("fields, name", [
    ({"start_position": 0.1}, "start_position"),
    ({"start_positions": [0.0, 0.8, 1.0], "goal_positions": [0.3, 0.5, 1.0]},
     "start_positions"),
    ({"max_inputs": [1.0]}, "max_inputs"),
    ({"range_parameters": ["L2"], "range_half_widths": [0.2], "residual_tolerance": 1e-3},
     "range_parameters"),
    ({"method": "zvd"}, "method"),
    ({"from_plan_id": "p-1", "from_time": 1.0}, "from_plan_id"),
    ({"start_state_names": ["y"], "start_state_values": [0.0]}, "start_state_names"),
    ({"max_speed": 0.1}, "max_speed"),
    ({"smooth": True}, "smooth"),
])
def test_the_planner_refuses_what_two_inputs_cannot_take(ros_system, fields, name):
    """Each field the hoist cannot take yet is INVALID_REQUEST, its message naming the
    field, no trajectory."""
    from robust_traj_interfaces.srv import PlanMotion
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="hoist", **fields))
    assert not res.success and res.error_code == PlanMotion.Response.INVALID_REQUEST
    assert res.message.startswith(f"bad request: {name}: "), res.message
    assert len(res.trajectory.points) == 0


class HoistPlant:
    """plant_node as a process simulating the hoist, its topics and reset service under
    ``NS``, and a bag_recorder of them (and the planner's plans)."""

    def __init__(self, system, tmp):
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory

        from robust_traj.ros.qos import LATCHED_QOS, STREAM_QOS
        from robust_traj_interfaces.msg import MoveSummary
        self.system = system
        self.codes = None
        env = ros_env(system.domain_id)
        self.bag = tmp / "hoist_bag"
        self.proc = NodeProcess("plant_node", [
            # 10x real time: at 0 the plant stands still (publishing nothing) at rest, and a
            # bag's first sample would come after the move's start
            "-r", f"__node:={NS}_plant", "-p", "plant:=hoist", "-p", "rate_factor:=10.0",
            "-p", f"trajectory_topic:={NS}/trajectory", "-p", f"sway_topic:={NS}/sway",
            "-p", f"joint_state_topic:={NS}/joint_states",
            "-p", f"summary_topic:={NS}/move_summary", "-p", f"reset_service:={NS}/reset",
        ], env, tmp / "hoist_plant.log")
        topics = [f"{NS}/sway", f"{NS}/joint_states", "plans", f"{NS}/move_summary"]
        self.recorder = NodeProcess("bag_recorder", [
            "-r", f"__node:={NS}_rec", "-p", f"output:={self.bag}",
            "-p", f"topics:={topics!r}".replace("'", '"')], env, tmp / "hoist_rec.log")
        node = system.node
        self.summaries, self.joint_states = [], []
        self.pub = node.create_publisher(JointTrajectory, f"{NS}/trajectory", 10)
        self.subs = [node.create_subscription(MoveSummary, f"{NS}/move_summary",
                                              self.summaries.append, LATCHED_QOS),
                     node.create_subscription(JointState, f"{NS}/joint_states",
                                              self.joint_states.append, STREAM_QOS)]
        self.reset = node.create_client(Trigger, f"{NS}/reset")
        if not self.reset.wait_for_service(timeout_sec=60):
            raise RuntimeError("the hoist plant's reset service did not appear:\n"
                               + self.proc.output())

        def recording():
            return all(any(i.node_name == f"{NS}_rec" for i in
                           node.get_subscriptions_info_by_topic(f"/{t}")) for t in topics)
        if not spin_until(node, recording, 30):
            raise RuntimeError("the recorder did not subscribe:\n" + self.recorder.output())

    def execute(self, trajectory, plan_id, timeout=60.0):
        """Reset, publish, and the summary of ``plan_id`` (None if none came)."""
        from std_srvs.srv import Trigger
        node = self.system.node
        assert call(node, self.reset, Trigger.Request(), timeout=30).success
        before = len(self.summaries)
        self.pub.publish(trajectory)
        return spin_until(node, lambda: next(
            (m for m in self.summaries[before:] if m.plan_id == plan_id), None), timeout)

    def close(self):
        """Stop the recorder (its bag closed), then the plant; their exit codes (once)."""
        if self.codes is None:
            node = self.system.node
            node.destroy_publisher(self.pub)
            for sub in self.subs:
                node.destroy_subscription(sub)
            node.destroy_client(self.reset)
            self.codes = {"recorder": self.recorder.stop(), "plant": self.proc.stop()}
        return self.codes


@pytest.fixture(scope="module")
def hoist_plant(ros_system, tmp_path_factory):
    plant = HoistPlant(ros_system, tmp_path_factory.mktemp("hoist_plant"))
    yield plant
    plant.close()


# the plant node's figures against the planner's prediction: both are the plant
# simulator's execution of the same points (1 ms RK4 segments on the nominal hoist); only
# the message's rounding of the points' times to 1 ns and the node's stepping segment by
# segment (the prediction runs them in one pass) differ, which moves them by round-off:
# measured 2.2e-16 m on a residual of 5.6e-8 m, 4e-17 m on the 0.036 m peak
TOLERANCE = 1e-12  # m


@pytest.mark.slow  # a plant and a recorder process of their own: about 11 s
def test_the_hoist_plant_executes_the_plan_as_predicted(ros_system, hoist_plant,
                                                        robust_plan):
    """The hoist plant node executes the planner's two-joint trajectory: its MoveSummary
    ("done", the plan's prediction attached) measures the predicted residual and transient
    peak within 1e-12 m (``TOLERANCE``); joint_states carries both joints (cart, hoist)
    and the pendulum's angles, the joints at their goals after the move; the bag recorded
    meanwhile is read by analyze-bag as one move of the plan, whose figures are the
    summary's."""
    from robust_traj.bags.analysis import analyze_bag
    summary = hoist_plant.execute(robust_plan.trajectory, robust_plan.plan_id)
    assert summary is not None, hoist_plant.proc.output()[-3000:]
    assert summary.status == "done", summary.message
    assert summary.plant == "hoist" and summary.has_prediction
    assert summary.predicted_residual_sway == robust_plan.predicted_residual_sway
    assert abs(summary.residual_peak_sway - robust_plan.predicted_residual_sway) \
        <= TOLERANCE, (summary.residual_peak_sway,
                                robust_plan.predicted_residual_sway)
    assert abs(summary.transient_peak_sway - robust_plan.predicted_peak_sway) \
        <= TOLERANCE
    print(f"hoist: residual measured {summary.residual_peak_sway!r} m, predicted "
          f"{robust_plan.predicted_residual_sway!r} m; transient peak measured "
          f"{summary.transient_peak_sway!r} m, predicted "
          f"{robust_plan.predicted_peak_sway!r} m")
    # the joint states still queued arrive (best effort; the plant keeps publishing at
    # rest): the latest by stamp is after the move
    spin_until(ros_system.node, lambda: False, 1.0)
    last = max(hoist_plant.joint_states, key=lambda m: (m.header.stamp.sec,
                                                        m.header.stamp.nanosec))
    assert list(last.name) == ["th1", "th2", "cart", "hoist"]
    position = dict(zip(last.name, last.position))
    assert position["cart"] == pytest.approx(GOAL[0], abs=1e-6)
    assert position["hoist"] == pytest.approx(GOAL[1], abs=1e-6)
    moving = [dict(zip(m.name, m.velocity)) for m in hoist_plant.joint_states]
    assert max(abs(v["hoist"]) for v in moving) > 0.1  # the cable was reeled in
    codes = hoist_plant.close()
    assert codes == {"recorder": 0, "plant": 0}, codes
    report = analyze_bag(hoist_plant.bag)
    assert report["skipped_messages"] == 0 and len(report["moves"]) == 1, report
    move = report["moves"][0]
    assert move["source"] == "move_summary" and move["plan_id"] == robust_plan.plan_id
    assert move["transient_peak_mm"] == pytest.approx(
        summary.transient_peak_sway * 1e3, rel=0.01)
    assert math.isfinite(move["residual_peak_mm"])
