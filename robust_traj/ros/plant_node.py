"""``plant_node``: a simulated plant that executes JointTrajectory messages.

Topics (relative to the node's namespace; names are parameters):
- ``trajectory`` (in, trajectory_msgs/JointTrajectory, reliable): a move to execute.  It
  is driven by the points' accelerations (the quintic through positions, velocities and
  accelerations; for a torque-driven plant, the effort).  A trajectory that arrives
  during a move or its residual window is queued and starts when that window ends
  (``queue_size`` at most; more are refused with an error in the log).
- ``plans`` (in, robust_traj_interfaces/msg/Plan, transient local): the planner's plans;
  a trajectory whose ``header.frame_id`` is a plan's ``plan_id`` gets that plan's sway
  measure and predictions in its summary.
- ``sway`` (out, robust_traj_interfaces/msg/Sway) and ``joint_states`` (out,
  sensor_msgs/JointState, every coordinate), sensor-data QoS, ``publish_rate`` Hz of
  simulation time.
- ``move_summary`` (out, robust_traj_interfaces/msg/MoveSummary, reliable, transient
  local): one per move when its residual window ends; also logged.
- ``reset`` (service, std_srvs/srv/Trigger): the plant back at rest at
  ``initial_position``, the running move and the queue dropped without summaries.

Time: the simulation runs ``rate_factor`` times faster than the wall clock (0: as fast as
it can while a move runs, paused at rest).  Stamps are simulation time: the node's ROS time at start plus the simulated
seconds.  Parameters: plant (scenario name or file), parameter_names/parameter_values
(the simulated plant's parameters, which may differ from the planner's), elements (beam
elements of the simulated model; 0 = the scenario's), residual_window (0 = the
scenario's), initial_position, step, publish_rate, rate_factor, queue_size,
topic names.
"""
from __future__ import annotations

import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from robust_traj_interfaces.msg import MoveSummary, Plan, Sway

from ..errors import InputError, check_number
from ..evaluation.plant_simulator import FinishedMove, PlantSimulator
from ..models import make_plant
from ..scenarios import load_scenario
from .convert import DEFAULT_JOINTS, samples_from_msg
from .qos import LATCHED_QOS
from .spin import run_node

MAX_LAG = 0.5  # s of simulation behind the wall clock before real-time pacing restarts


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__("plant", **kwargs)
        d = self.declare_parameter
        d("plant", "crane")
        d("parameter_names", [""])
        d("parameter_values", [0.0])
        d("elements", 0)
        d("residual_window", 0.0)
        d("initial_position", float("nan"))
        d("step", 0.001)
        d("publish_rate", 100.0)
        d("rate_factor", 1.0)
        d("queue_size", 10)
        d("joint_name", "")
        d("trajectory_topic", "trajectory")
        d("plan_topic", "plans")
        d("sway_topic", "sway")
        d("joint_state_topic", "joint_states")
        d("summary_topic", "move_summary")
        d("reset_service", "reset")
        gp = lambda n: self.get_parameter(n).value
        sc = load_scenario(gp("plant"))
        options = dict(sc.model_options)
        if int(gp("elements")) > 0:
            options["elements"] = int(gp("elements"))
        self.plant = make_plant(sc.model, **options)
        names = [n for n in gp("parameter_names") if n]
        values = list(gp("parameter_values"))[:len(names)] if names else []
        if len(names) != len(values):
            raise InputError("parameter_values", f"{len(names)} names, {len(values)} values")
        params = dict(sc.parameters)
        params.update(zip(names, values))
        self.pvals = self.plant.parameter_vector(params)
        self.params = self.plant.parameter_dict(self.pvals)
        self.scenario = sc
        window = check_number("residual_window", gp("residual_window"),
                              nonnegative=True) or sc.residual_window
        x0 = float(gp("initial_position"))
        x0 = sc.start if x0 != x0 else x0
        self.sim = PlantSimulator(self.plant, self.pvals, window,
                                  check_number("step", gp("step"), positive=True),
                                  x0, int(gp("queue_size")))
        self.rate_factor = check_number("rate_factor", gp("rate_factor"), nonnegative=True)
        self.publish_period = 1.0 / check_number("publish_rate", gp("publish_rate"),
                                                 positive=True)
        self.joint_name = gp("joint_name") or DEFAULT_JOINTS.get(sc.name, "actuated")
        self.coordinates = self.plant.coordinates()
        self.plans = {}
        self.lock = threading.Lock()
        self.epoch = self.get_clock().now()

        group = MutuallyExclusiveCallbackGroup()
        self.create_subscription(JointTrajectory, gp("trajectory_topic"), self.on_trajectory,
                                 10, callback_group=group)
        self.create_subscription(Plan, gp("plan_topic"), self.on_plan, LATCHED_QOS,
                                 callback_group=group)
        self.sway_pub = self.create_publisher(Sway, gp("sway_topic"), qos_profile_sensor_data)
        self.state_pub = self.create_publisher(JointState, gp("joint_state_topic"),
                                               qos_profile_sensor_data)
        self.summary_pub = self.create_publisher(MoveSummary, gp("summary_topic"), LATCHED_QOS)
        self.initial_position = x0
        self.create_service(Trigger, gp("reset_service"), self.on_reset, callback_group=group)
        self._running = True
        self._thread = threading.Thread(target=self._run, name="plant-sim", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"simulating {self.plant.name} ({', '.join(f'{k}={v:g}' for k, v in self.params.items())})"
            f" at {self.rate_factor:g}x real time; trajectories on "
            f"{self.resolve_topic_name(gp('trajectory_topic'))}")

    # ------------------------------------------------------------- callbacks
    def on_plan(self, msg: Plan):
        with self.lock:
            self.plans[msg.plan_id] = msg
            while len(self.plans) > 200:
                self.plans.pop(next(iter(self.plans)))

    def on_trajectory(self, msg: JointTrajectory):
        plan_id = msg.header.frame_id
        try:
            samples = samples_from_msg(msg)
            with self.lock:
                status = self.sim.submit(samples, plan_id)
                start = self.sim.position
        except (ValueError, InputError) as exc:
            self.get_logger().error(f"trajectory {plan_id or '(no id)'} refused: {exc}")
            return
        if samples.positions is not None and abs(samples.positions[0] - start) > 1e-3:
            self.get_logger().warn(f"trajectory {plan_id} starts at {samples.positions[0]:g}, "
                                   f"the plant is at {start:g}: executed from here")
        self.get_logger().info(f"trajectory {plan_id or '(no id)'} of "
                               f"{samples.duration:g} s: {status}")

    def on_reset(self, request, response):
        with self.lock:
            dropped = self.sim.reset(self.initial_position)
        response.success = True
        response.message = (f"at rest at {self.initial_position:g}; dropped {dropped} "
                            f"running or queued move(s)")
        self.get_logger().info(f"reset: {response.message}")
        return response

    # ------------------------------------------------------------- simulation
    def stamp(self, t: float):
        return (self.epoch + Duration(nanoseconds=int(round(t * 1e9)))).to_msg()

    def _run(self):
        wall0, sim0 = time.monotonic(), 0.0
        next_pub = 0.0
        warned = False
        try:
            while self._running and rclpy.ok():
                target = None if self.rate_factor <= 0 else \
                    sim0 + (time.monotonic() - wall0) * self.rate_factor
                budget = time.monotonic() + 0.05
                while self._running and (self.sim.busy if target is None
                                         else self.sim.t < target):
                    with self.lock:
                        finished = self.sim.step()
                        t, x = self.sim.t, self.sim.x.copy()
                        sways = self.sim.sways() if t >= next_pub - 1e-9 else None
                    for f in finished:
                        self.publish_summary(f)
                    if sways is not None:
                        self.publish_state(t, x, sways)
                        next_pub = max(next_pub + self.publish_period, t)
                    if time.monotonic() > budget:
                        break
                if target is not None and target - self.sim.t > MAX_LAG * self.rate_factor:
                    if not warned:
                        self.get_logger().warn("the simulation cannot keep up with "
                                               f"{self.rate_factor:g}x real time")
                        warned = True
                    wall0, sim0 = time.monotonic(), self.sim.t
                time.sleep(0.0 if target is None and self.sim.busy else 0.002)
        except Exception as exc:  # noqa: BLE001 - report, keep the node alive and visible
            self.get_logger().fatal(f"simulation stopped: {exc!r}")

    def publish_state(self, t, x, sways):
        stamp = self.stamp(t)
        msg = Sway()
        msg.header.stamp = stamp
        msg.names = list(sways)
        msg.values = [float(v) for v in sways.values()]
        msg.units = [self.plant.sways[n].unit for n in sways]
        msg.actuated_position = float(x[self.plant.position_index])
        self.sway_pub.publish(msg)
        js = JointState()
        js.header.stamp = stamp
        js.name = [self.joint_name if i == self.plant.position_index else n
                   for n, i, _ in self.coordinates]
        js.position = [float(x[i]) for _, i, _ in self.coordinates]
        js.velocity = [float(x[j]) for _, _, j in self.coordinates]
        self.state_pub.publish(js)

    def publish_summary(self, done: FinishedMove):
        with self.lock:
            plan = self.plans.get(done.plan_id)
        # the plan's sway measure when the plan is known, else the plant's default
        sway = plan.sway_name if plan is not None and plan.sway_name in done.figures \
            else self.plant.cost_sway
        f = done.figures[sway]
        unit = self.plant.sways[sway].unit
        msg = MoveSummary()
        msg.header.stamp = self.stamp(f.start + f.duration + f.window)
        msg.plan_id = done.plan_id
        msg.plant = self.scenario.name
        msg.parameter_names = list(self.params)
        msg.parameter_values = [float(v) for v in self.params.values()]
        msg.sway_name, msg.sway_unit = sway, unit
        msg.start_time, msg.duration, msg.residual_window = f.start, f.duration, f.window
        msg.transient_peak_sway = f.transient_peak
        msg.transient_rms_sway = f.transient_rms
        msg.residual_peak_sway = f.residual_peak
        note = ""
        if plan is not None:
            msg.has_prediction = True
            msg.predicted_peak_sway = plan.predicted_peak_sway
            msg.predicted_residual_sway = plan.predicted_residual_sway
            msg.predicted_worst_residual_sway = plan.predicted_worst_residual_sway
            note = (f" (predicted on the planning model: peak {plan.predicted_peak_sway:.4g},"
                    f" residual {plan.predicted_residual_sway:.3g}; worst at +-20 % "
                    f"{plan.predicted_worst_residual_sway:.3g})")
        self.summary_pub.publish(msg)
        self.get_logger().info(
            f"move {done.plan_id or '(no id)'} done: {sway} sway transient peak "
            f"{f.transient_peak:.4g} {unit}, RMS {f.transient_rms:.4g} {unit}, residual peak "
            f"{f.residual_peak:.4g} {unit} over {f.window:g} s{note}")

    def stop(self):
        self._running = False
        self._thread.join(timeout=2.0)


def main(args=None):
    run_node(PlantNode, args)


if __name__ == "__main__":
    main()
