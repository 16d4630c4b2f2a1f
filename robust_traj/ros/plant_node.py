"""``plant_node``: a simulated plant that executes JointTrajectory messages.

Topics (relative to the node's namespace; names are parameters):
- ``trajectory`` (in, trajectory_msgs/JointTrajectory, reliable): a move to execute.  It
  is driven by the points' accelerations (the quintic through positions, velocities and
  accelerations; for a torque-driven plant, the effort).  A trajectory that arrives
  during a move or its residual window is queued and starts when that window ends
  (``queue_size`` at most).  Refused, never executed, with a "refused" summary naming
  the point and the reason (``trajectory.checks``): more than ``max_points`` points
  (counted before the message is converted); a trajectory for another joint than
  ``joint_name``; a plan (known by its id) made for another plant; times not increasing
  strictly from 0; non-finite values; a first point farther than ``start_tolerance``
  from where the plant will be or not at rest; a last point not at rest (|velocity|
  above ``start_tolerance``, |acceleration| above ``end_acceleration_tolerance``; for
  the torque-driven joint the points are the motor side q1's); points that contradict
  each other (positions, velocities and accelerations that do not integrate to each
  other); a point, or the reference rebuilt between points, beyond the limits
  (``position_min``/``position_max``, ``velocity_max``, ``acceleration_max``, the
  joint's ``effort_max``; defaults: the scenario's ``limits`` section); a full queue;
  and everything after the simulation stopped on an error.  The ros2_control conventions
  it applies: the joint names are its one joint; positions, velocities, accelerations
  (and effort) have one value a point, the joints' number (else INVALID); time_from_start
  strictly increasing; the final velocity zero; the first point where the joint stands.
- Replacement (the joint_trajectory_controller's convention): a trajectory whose
  ``header.stamp`` is non-zero and falls inside the running move (its start to its end,
  on this node's clock: ``epoch`` + simulation seconds, the stamps of ``joint_states``)
  replaces it from that time on (``PlantSimulator.replace``); a stamp already passed is
  refused LATE.  A non-zero stamp outside the running move is handled as a zero one:
  started at once when nothing runs (whatever the stamp: at ``rate_factor`` 0 the
  simulation clock stands still at rest, so a caller's "now" is often in its future),
  else queued.  A trajectory naming a plan whose ``resolved.from_plan_id`` is
  non-empty (a re-plan) replaces the running move of that plan at the time it began
  executing that plan + ``resolved.from_time`` (with a zero stamp; a non-zero stamp is the
  switch), and is refused NOT_JOINING while another plan's move runs.  A replacement
  must join (its first position and velocity within ``start_tolerance`` of the running
  reference's at the switch, nothing queued, the switch inside the running move), else
  NOT_JOINING.  The replaced execution gets a "replaced" summary (REPLACED) when the
  replacement is accepted, with its start and its duration up to the switch; the
  replacing execution's "done" summary measures the whole spliced move (from the
  replaced move's start) and names what it replaced.
- ``plans`` (in, robust_traj_interfaces/msg/Plan, transient local, a history of 5): the
  planner's plans; a trajectory whose ``header.frame_id`` is a plan's ``plan_id`` gets
  that plan's sway measure and predictions in its summary.  Only a digest of each plan
  is kept (plant, sway measure, predictions; never its trajectory), of the last
  ``MAX_PLANS``.
- ``sway`` (out, robust_traj_interfaces/msg/Sway) and ``joint_states`` (out,
  sensor_msgs/JointState, every coordinate), sensor-data QoS, ``publish_rate`` Hz of
  simulation time.
- ``move_summary`` (out, robust_traj_interfaces/msg/MoveSummary, reliable, transient
  local with a history of one: a late joiner gets the last summary only): one per
  received trajectory, with its own ``execution_id`` and the trajectory's stamp:
  ``status`` "done" when the move's residual window ends (its figures), "refused" at
  once with the reason, "replaced" when a replacement cut it, "failed" when the
  simulation stopped during it; also logged.  ``status_code`` is MoveSummary's constant:
  DONE, REPLACED, FAILED, or the refusal's code (``trajectory.refusals``: INVALID,
  WRONG_PLANT, START_MISMATCH, NOT_AT_REST, INCONSISTENT, LIMIT, LATE, NOT_JOINING,
  QUEUE_FULL).
- ``reset`` (service, std_srvs/srv/Trigger): the plant back at rest at
  ``initial_position``, the running move and the queue dropped without summaries.

Time: the simulation runs ``rate_factor`` times faster than the wall clock (0: as fast as
it can while a move runs, paused at rest); a move that falls behind by more than
``MAX_LAG`` s is warned about once (at rest nothing is late).  Stamps are simulation
time: the node's ROS time at start plus the simulated seconds.  Parameters:
``plant_parameters.PARAMETERS`` (and ``config/plant.yaml``); ``rate_factor``,
``publish_rate`` and ``start_tolerance`` may be set while it runs, the others are
read-only.  ``elements`` applies to beam models only (else: ``cannot start``, exit 2).

A plant of several inputs (the hoist: joints ``cart`` and ``hoist``, the model's
``joint_names``) takes trajectories of exactly those joints, in that order, each point
with a position, velocity and acceleration per joint; it checks each joint's start, end
at rest and agreement, and the limits on the first joint (the cart's: the scenario's
``limits`` are of one coordinate); ``joint_states`` carries both joints (and the
pendulum's angles), ``sway`` the cart's position as ``actuated_position``.  Its
``initial_position`` and ``joint_name`` must stay unset (the scenario's start, the
model's joints), and replacements are refused (NOT_JOINING).
"""
from __future__ import annotations

import itertools
from collections import OrderedDict
from dataclasses import dataclass
import os
import socket
import threading
import time

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from robust_traj_interfaces.msg import MoveSummary, Plan, Sway

from ..errors import InputError, clip
from ..simulation.plant_simulator import FinishedMove, PlantSimulator, ReplacedMove
from ..models import make_plant
from ..models.scenarios import load_scenario
from ..trajectory.checks import check_count, scenario_limits
from ..trajectory.refusals import FAILED, INVALID, WRONG_PLANT, Refusal, code_of
from .convert import default_joint, default_joints, samples_from_msg, seconds
from .parameters import declare_all
from .plant_parameters import PARAMETERS
from .qos import LAST_ONE_QOS
from .spin import run_node

MAX_LAG = 0.5  # s of simulation behind the wall clock before real-time pacing restarts
MAX_PLANS = 200  # plans remembered (their digests), the oldest forgotten first
# the plans topic's subscription: transient local like LATCHED_QOS, but a short history,
# since each waiting Plan holds its whole trajectory until the callback takes it
PLAN_QOS = QoSProfile(depth=5, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                      reliability=ReliabilityPolicy.RELIABLE)
MAX_ID = 256  # characters: a plan with a longer plan_id is not remembered
STATUS_CODES = {"done": MoveSummary.DONE, "replaced": MoveSummary.REPLACED}


def _id(plan_id: str) -> str:
    """A trajectory's plan id (its ``header.frame_id``, user input) as a log line or
    message repeats it: cut to ``errors.ECHO_LIMIT`` characters."""
    return clip(plan_id) if plan_id else "(no id)"


@dataclass(frozen=True)
class PlanDigest:
    """What the plant keeps of a Plan message: never its trajectory; its names cut to
    MAX_ID characters."""

    plant: str  # the resolved request's plant (scenario name)
    sway_name: str
    predicted_peak_sway: float
    predicted_residual_sway: float
    predicted_worst_residual_sway: float
    from_plan_id: str = ""  # a re-plan: the plan whose running move it replaces
    from_time: float = 0.0  # s after that plan's start: the switch

    @classmethod
    def of(cls, msg: Plan) -> "PlanDigest":
        return cls(str(msg.resolved.plant)[:MAX_ID], str(msg.sway_name)[:MAX_ID],
                   float(msg.predicted_peak_sway), float(msg.predicted_residual_sway),
                   float(msg.predicted_worst_residual_sway),
                   str(msg.resolved.from_plan_id)[:MAX_ID], float(msg.resolved.from_time))


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__("plant", **kwargs)
        p = declare_all(self, PARAMETERS, self.on_parameter)
        sc = load_scenario(p["plant"])
        options = dict(sc.model_options)
        if p["model"] == "evaluation":
            options.update(sc.evaluation_options or {})
        if p["elements"] > 0:
            if sc.model != "beam":
                raise InputError("elements", f"applies only to beam models (the scenario "
                                             f"{clip(sc.name, 80)!r} is a {sc.model})")
            options["elements"] = p["elements"]
        self.plant = make_plant(sc.model, **options)
        names = [n for n in p["parameter_names"] if n]
        values = list(p["parameter_values"])[:len(names)] if names else []
        if len(names) != len(values):
            raise InputError("parameter_values", f"{len(names)} names, {len(values)} values")
        params = dict(sc.parameters)
        params.update(zip(names, values))
        self.pvals = self.plant.parameter_vector(params)
        self.params = self.plant.parameter_dict(self.pvals)
        self.scenario = sc
        window = p["residual_window"] or sc.residual_window
        x0 = self._joints(p, sc)
        several = len(self.joint_names) > 1
        self.limits = scenario_limits(sc, max_points=p["max_points"], **{
            k: p[k] for k in ("position_min", "position_max", "velocity_max",
                              "acceleration_max", "effort_max")},
            end_acceleration=p["end_acceleration_tolerance"])
        self.sim = PlantSimulator(self.plant, self.pvals, window, p["step"], x0,
                                  p["queue_size"], p["start_tolerance"], self.limits)
        self.rate_factor = p["rate_factor"]
        self.publish_period = 1.0 / p["publish_rate"]
        self.coordinates = self.plant.coordinates()
        self.plans: OrderedDict[str, PlanDigest] = OrderedDict()  # plan_id -> digest
        self.max_points = p["max_points"]
        self.lock = threading.Lock()
        self.epoch = self.get_clock().now()
        self.fault = ""  # why the simulation stopped; then everything is refused
        self._executions = itertools.count(1)
        self._id_prefix = f"{socket.gethostname()}-{os.getpid()}-move"
        self._pacing_changed = False

        group = MutuallyExclusiveCallbackGroup()
        self.create_subscription(JointTrajectory, p["trajectory_topic"], self.on_trajectory,
                                 10, callback_group=group)
        self.create_subscription(Plan, p["plan_topic"], self.on_plan, PLAN_QOS,
                                 callback_group=group)
        self.sway_pub = self.create_publisher(Sway, p["sway_topic"], qos_profile_sensor_data)
        self.state_pub = self.create_publisher(JointState, p["joint_state_topic"],
                                               qos_profile_sensor_data)
        self.summary_pub = self.create_publisher(MoveSummary, p["summary_topic"],
                                                 LAST_ONE_QOS)
        self.initial_position = x0
        self.create_service(Trigger, p["reset_service"], self.on_reset, callback_group=group)
        self.sim.warm_up()  # compile or load the integrator before pacing starts
        self._running = True
        self._thread = threading.Thread(target=self._run, name="plant-sim", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"simulating {self.plant.name} ({p['model']} model, "
            f"{len(self.coordinates)} coordinates; "
            f"{', '.join(f'{k}={v:g}' for k, v in self.params.items())}) "
            f"{self.pace_text(self.rate_factor)}; trajectories for "
            f"{self._joints_text()} on {self.resolve_topic_name(p['trajectory_topic'])}; "
            f"limits: {self.limits.describe(self.plant, self.sim.use_effort)}"
            + (f" (of joint {self.joint_names[0]})" if several else ""))

    def _joints(self, p, sc):
        """Set ``joint_name`` and ``joint_names`` (the joints a trajectory must name, in
        order: one unless several inputs); returns the position at rest at start-up."""
        x0 = p["initial_position"]
        if self.plant.n_inputs > 1 and (x0 == x0 or p["joint_name"]):
            raise InputError("initial_position" if x0 == x0 else "joint_name",
                             f"the {self.plant.name} has {self.plant.n_inputs} joints: it "
                             f"rests at the scenario's start and names the model's joints "
                             f"({', '.join(self.plant.joint_names)}); leave it unset")
        self.joint_name = p["joint_name"] or default_joint(sc)
        self.joint_names = default_joints(sc) if self.plant.n_inputs > 1 else \
            (self.joint_name,)
        return sc.start if x0 != x0 else x0

    def _joints_text(self) -> str:
        if len(self.joint_names) == 1:
            return f"joint {self.joint_name!r}"
        return f"joints {list(self.joint_names)!r}"

    @staticmethod
    def pace_text(rate: float) -> str:
        return "as fast as it can while a move runs" if rate <= 0 else \
            f"at {rate:g}x real time"

    def on_parameter(self, name, value):
        """A live parameter changed (already checked)."""
        with self.lock:
            if name == "rate_factor":
                self.rate_factor = value
                self._pacing_changed = True
            elif name == "publish_rate":
                self.publish_period = 1.0 / value
            elif name == "start_tolerance":
                self.sim.start_tolerance = value
        self.get_logger().info(f"{name} set to {value:g}")

    # ------------------------------------------------------------- callbacks
    def on_plan(self, msg: Plan):
        """Remember the plan's digest (at most MAX_PLANS, the oldest forgotten first)."""
        if len(msg.plan_id) > MAX_ID:
            return
        digest = PlanDigest.of(msg)
        with self.lock:
            self.plans[msg.plan_id] = digest
            self.plans.move_to_end(msg.plan_id)
            while len(self.plans) > MAX_PLANS:
                self.plans.popitem(last=False)

    def on_trajectory(self, msg: JointTrajectory):
        plan_id = msg.header.frame_id
        execution = f"{self._id_prefix}{next(self._executions)}"
        try:
            if self.fault:
                raise Refusal(FAILED, f"the simulation stopped ({self.fault}); nothing is "
                                      f"executed until the node restarts")
            # the count before anything is converted (a long message costs seconds)
            check_count(len(msg.points), self.max_points)
            if list(msg.joint_names) != list(self.joint_names):
                mine = f"actuated joint is {self.joint_name!r}" if len(self.joint_names) \
                    == 1 else f"actuated joints are {list(self.joint_names)!r}, in order"
                raise Refusal(WRONG_PLANT, f"is for joint(s) {clip(list(msg.joint_names))}, "
                                           f"this plant's {mine}")
            with self.lock:
                plan = self.plans.get(plan_id)
            if plan is not None and plan.plant != self.scenario.name:
                raise Refusal(WRONG_PLANT, f"plan {_id(plan_id)} was made for {plan.plant!r}, "
                                           f"this plant is {self.scenario.name!r}")
            try:
                samples = samples_from_msg(msg, len(self.joint_names))
            except ValueError as exc:
                raise Refusal(INVALID, str(exc)) from None
            tag = (execution, msg.header.stamp)
            with self.lock:
                status = self._execute(samples, plan_id, tag, msg.header.stamp, plan)
        except (ValueError, InputError) as exc:
            self.get_logger().error(f"trajectory {_id(plan_id)} refused: {exc}")
            self.publish_refusal(msg, execution, "refused", str(exc), code=code_of(exc))
            return
        if isinstance(status, ReplacedMove):
            self.publish_replaced(status)
            status = (f"replaces {status.tag[0]} (plan {_id(status.plan_id)}) at "
                      f"t = {status.switch_time:.6g} s")
        self.get_logger().info(f"trajectory {_id(plan_id)} ({execution}) of "
                               f"{samples.duration:g} s: {status}")

    def _execute(self, samples, plan_id, tag, stamp, plan):
        """Start, queue or splice in the trajectory (the module docstring's rules; under
        the lock): ``submit``'s text, or the ReplacedMove of a replacement."""
        sim = self.sim
        replaces = plan.from_plan_id if plan is not None and plan.from_plan_id else None
        t_s = self.sim_time(stamp)
        if t_s is not None:
            move = sim.active
            if replaces is not None or (move is not None and move.start <= t_s < move.end):
                return sim.replace(samples, t_s, plan_id, tag, replaces)
            return sim.submit(samples, plan_id, tag)
        if replaces is not None:
            since = sim.running_since(replaces)
            switch = (sim.t if since is None else since) + plan.from_time
            return sim.replace(samples, switch, plan_id, tag, replaces)
        return sim.submit(samples, plan_id, tag)

    def sim_time(self, stamp) -> float | None:
        """A header stamp in simulation seconds (``stamp``'s inverse); None for a zero
        stamp."""
        if stamp.sec == 0 and stamp.nanosec == 0:
            return None
        return seconds(stamp) - self.epoch.nanoseconds * 1e-9

    def on_reset(self, request, response):
        if self.fault:
            response.success = False
            response.message = f"the simulation stopped ({self.fault}); restart the node"
            return response
        with self.lock:
            dropped = self.sim.reset(self.initial_position)
        response.success = True
        where = ", ".join(f"{float(v):g}" for v in np.atleast_1d(self.initial_position))
        response.message = (f"at rest at {where}; dropped {dropped} "
                            f"running or queued move(s)")
        self.get_logger().info(f"reset: {response.message}")
        return response

    # ------------------------------------------------------------- simulation
    def stamp(self, t: float):
        return (self.epoch + Duration(nanoseconds=int(round(t * 1e9)))).to_msg()

    def _run(self):
        wall0, sim0 = time.monotonic(), 0.0
        next_pub = 0.0
        warned = was_moving = False
        try:
            while self._running:
                with self.lock:
                    moving = self.sim.active is not None
                    # a new rate_factor, or a move starting (whatever lag the plant had at
                    # rest): pace from here
                    if self._pacing_changed or (moving and not was_moving):
                        wall0, sim0, self._pacing_changed = time.monotonic(), self.sim.t, False
                    was_moving = moving
                    rate = self.rate_factor
                target = None if rate <= 0 else sim0 + (time.monotonic() - wall0) * rate
                budget = time.monotonic() + 0.05
                while self._running and (self.sim.busy if target is None
                                         else self.sim.t < target):
                    with self.lock:
                        finished = self.sim.step()
                        t, x = self.sim.t, self.sim.x.copy()
                        sways = self.sim.sways() if t >= next_pub - 1e-9 else None
                        period = self.publish_period
                    for f in finished:
                        self.publish_summary(f)
                    if sways is not None:
                        self.publish_state(t, x, sways)
                        next_pub = max(next_pub + period, t)
                    if time.monotonic() > budget:
                        break
                if target is not None and target - self.sim.t > MAX_LAG * rate:
                    # behind the wall clock: a real lag only when a move ran all along
                    # (at rest, e.g. at start-up, nothing is late); pace from here on
                    if moving and self.sim.active is not None and not warned:
                        self.get_logger().warn(
                            f"the simulation cannot keep up with {rate:g}x real time: "
                            f"{target - self.sim.t:.3g} s behind during a move")
                        warned = True
                    wall0, sim0 = time.monotonic(), self.sim.t
                time.sleep(0.0 if target is None and self.sim.busy else 0.002)
        except Exception as exc:  # noqa: BLE001 - refuse everything from now on, visibly
            if not self._running or not rclpy.ok():
                return  # shutting down: the publishers' context is gone, not a fault
            self.fault = f"{type(exc).__name__}: {exc}"
            self.get_logger().fatal(f"simulation stopped: {self.fault}; every trajectory "
                                    f"and reset is refused until the node restarts")
            with self.lock:
                lost = ([self.sim.active] if self.sim.active else []) + list(self.sim.queue)
            for move in lost:
                try:
                    self.publish_refusal(None, move.tag[0], "failed", self.fault,
                                         plan_id=move.plan_id, stamp=move.tag[1],
                                         code=FAILED)
                except Exception:  # noqa: BLE001 - the fault is logged already
                    pass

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
        joints = dict(zip((a[0] for a in self.plant.actuated), self.joint_names)) \
            if len(self.joint_names) > 1 else {self.plant.position_index: self.joint_name}
        js.name = [joints.get(i, n) for n, i, _ in self.coordinates]
        js.position = [float(x[i]) for _, i, _ in self.coordinates]
        js.velocity = [float(x[j]) for _, _, j in self.coordinates]
        self.state_pub.publish(js)

    def _summary(self, plan_id, execution, trajectory_stamp, status, message="",
                 code=INVALID):
        """A MoveSummary; ``status_code`` from ``status`` ("done", "replaced") or, for a
        refusal or failure, the refusal ``code``'s MoveSummary constant."""
        msg = MoveSummary()
        msg.status_code = STATUS_CODES.get(status, getattr(MoveSummary, code,
                                                            MoveSummary.INVALID))
        msg.header.stamp = self.stamp(self.sim.t)
        msg.plan_id = clip(plan_id, MAX_ID)  # user input: a 1 MB frame_id comes back cut
        msg.execution_id = execution
        if trajectory_stamp is not None:
            msg.trajectory_stamp = trajectory_stamp
        msg.status, msg.message = status, message
        msg.plant = self.scenario.name
        msg.parameter_names = list(self.params)
        msg.parameter_values = [float(v) for v in self.params.values()]
        return msg

    def publish_refusal(self, traj, execution, status, why, plan_id=None, stamp=None,
                        code=INVALID):
        """A summary saying the trajectory was not executed (``refused``) or its move was
        lost (``failed``), and why (``code``: a refusal code): the sender sees it on the
        summary topic."""
        if traj is not None:
            plan_id, stamp = traj.header.frame_id, traj.header.stamp
        msg = self._summary(plan_id, execution, stamp, status, why, code)
        msg.transient_peak_sway = msg.transient_rms_sway = msg.residual_peak_sway = \
            float("nan")
        self.summary_pub.publish(msg)

    def publish_replaced(self, cut: ReplacedMove):
        """The "replaced" summary of an execution cut by a replacement, published when the
        replacement is accepted: it ran from ``start_time`` for ``duration`` s; its
        figures are the replacing execution's (NaN here)."""
        execution, trajectory_stamp = cut.tag
        by = cut.by_tag[0]
        why = (f"replaced at t = {cut.switch_time:.6g} s (simulation time) by execution "
               f"{by} (plan {_id(cut.by_plan_id)}), whose summary measures the "
               f"spliced move")
        msg = self._summary(cut.plan_id, execution, trajectory_stamp, "replaced", why)
        msg.start_time, msg.duration = cut.start, cut.switch_time - cut.start
        msg.transient_peak_sway = msg.transient_rms_sway = msg.residual_peak_sway = \
            float("nan")
        self.summary_pub.publish(msg)
        self.get_logger().info(f"move {_id(cut.plan_id)} ({execution}) {why}")

    def publish_summary(self, done: FinishedMove):
        with self.lock:
            plan = self.plans.get(done.plan_id)
        # the plan's sway measure when the plan is known, else the plant's default
        sway = plan.sway_name if plan is not None and plan.sway_name in done.figures \
            else self.plant.cost_sway
        f = done.figures[sway]
        unit = self.plant.sways[sway].unit
        execution, trajectory_stamp = done.tag
        spliced = "; ".join(f"replaced execution {r.tag[0]} (plan {_id(r.plan_id)}"
                            f") at t = {r.switch_time:.6g} s" for r in done.replaced)
        if spliced:
            spliced += ": the figures measure the spliced move"
        msg = self._summary(done.plan_id, execution, trajectory_stamp, "done", spliced)
        msg.header.stamp = self.stamp(f.start + f.duration + f.window)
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
            f"move {_id(done.plan_id)} ({execution}) done: {sway} sway transient "
            f"peak {f.transient_peak:.4g} {unit}, RMS {f.transient_rms:.4g} {unit}, "
            f"residual peak {f.residual_peak:.4g} {unit} over {f.window:g} s{note}")

    def stop(self):
        self._running = False
        self._thread.join(timeout=2.0)


def main(args=None):
    run_node(PlantNode, args)


if __name__ == "__main__":
    main()
