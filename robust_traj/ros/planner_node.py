"""``planner_node``: the planning service.

Service ``plan_motion`` (robust_traj_interfaces/srv/PlanMotion; the name is the
``service_name`` parameter, relative to the node's namespace).  Every answered plan is also
published as a ``robust_traj_interfaces/msg/Plan`` on ``plans`` (transient local, so a
late subscriber gets the last ``plan_history`` plans, by default the newest one) and kept
in the plan store (``service.plan_store``: the last ``plan_store_size`` plans, at most
``plan_store_points`` trajectory points in all, the oldest dropped first; held
serialised once published), which service ``get_plan`` (robust_traj_interfaces/srv/GetPlan) answers
from: a plan by id, or the newest of a plant.  Requests are served on a
MultiThreadedExecutor from a reentrant callback group, so a long solve does not block the
next request; built problem structures are kept across calls.  Range plans are planned
in a worker process at lower priority (``service.long_solves``), at most
``long_solve_queue`` of them at once (the rest are refused, saying so), so that ordinary
requests are answered meanwhile; a range request that is refused before solving is
answered by the node itself.

The body of the service is ``robust_traj.service.motion.plan_motion``; this node only
converts messages.  Parameters: ``PARAMETERS`` below and ``config/planner.yaml``; the
solver's ``tolerance`` and ``time_limit`` and the verification gate's tolerances may be
set while it runs (the next request uses them), the others are read-only.  A plan of
more than ``max_points`` trajectory points is refused before solving
(``service.limits``).  Every plan is re-simulated before it is returned and refused
(``success: false`` with the figures) when it misses the goal or rest or leaves a
residual beyond the gate's tolerances.  Every response carries ``error_code``, the
answer's status (``robust_traj.status``) as the srv's constant of the same name: bad
requests, refusals before solving and a full long-solve queue (BUSY) included.
A request with ``from_plan_id`` re-plans from a plan this node answered (kept with the
same bounds as the store, ``sources``), ``from_time`` s after its start; one with
``start_state_names``/``_values`` from a measured state (``service.request``).
"""
from __future__ import annotations

import dataclasses
import itertools
import os
import queue
import socket
import threading
import time

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from rclpy.serialization import deserialize_message, serialize_message

from robust_traj_interfaces.msg import Plan
from robust_traj_interfaces.srv import GetPlan, PlanMotion

from ..errors import InputError, clip
from ..planning.planner import Planner
from ..service.answer import answer_of
from ..service.gate import Gate
from ..service.limits import MAX_POINTS
from ..service.long_solves import LongSolves
from ..service.motion import plan_motion
from ..service.plan_store import STORE_POINTS, STORE_SIZE, PlanStore
from ..service.request import MotionRequest, resolve_request
from ..status import INTERNAL_ERROR, error_code
from ..models.scenarios import builtin_names, load_scenario
from .convert import (default_joint, default_joints, fill_request_msg, request_from_msg,
                      trajectory_msg)
from .parameters import Param, declare_all
from .qos import SERVICE_QOS
from .spin import run_node

PLAN_DELAY = 0.02  # s between a response and its Plan message


def parse_prebuild(items, scenarios) -> list:
    """``prebuild`` entries as (label, MotionRequest); ValueError naming a bad one."""
    out = []
    for item in items:
        item = str(item).strip()
        if not item:
            continue
        plant, _, robust = item.partition(":")
        plant = plant.strip()
        if plant not in scenarios:
            raise ValueError(f"prebuild: unknown plant {plant!r} in {item!r}; known: "
                             f"{', '.join(sorted(scenarios))}")
        names = [n.strip() for n in robust.split(",") if n.strip()]
        out.append((item, MotionRequest(plant, uncertain_parameters=names)))
    return out


def parse_joint_names(items) -> dict:
    """{scenario name: joint} of the 'plant:joint' pairs (the rest: ``default_joint``)."""
    out = {}
    for item in items:
        plant, sep, joint = str(item).partition(":")
        if not sep or not plant or not joint:
            raise ValueError(f"joint_names entries are 'plant:joint', got {item!r}")
        out[plant.strip()] = joint.strip()
    return out


PARAMETERS = (
    Param("service_name", "plan_motion", "robust_traj_interfaces/PlanMotion service"),
    Param("plan_topic", "plans", "robust_traj_interfaces/Plan out, every answered plan "
          "(transient local)"),
    Param("plan_history", 1, "plans a late subscriber receives (the newest ones)", low=1),
    Param("get_plan_service", "get_plan", "robust_traj_interfaces/GetPlan service: a "
          "stored plan by id, or the newest of a plant"),
    Param("plan_store_size", STORE_SIZE, "plans the plan store keeps (get_plan), the "
          "oldest dropped first", low=1),
    Param("plan_store_points", STORE_POINTS, "trajectory points the plan store keeps in "
          "all (get_plan), the oldest plans dropped first", low=1),
    Param("max_points", MAX_POINTS, "a plan of more trajectory points (duration / "
          "sample_period + 1) is refused before solving", low=2),
    Param("long_solve_queue", 2, "range plans in the long-solve worker process at once "
          "(solving or waiting); more are refused; below threads", low=1),
    Param("scenario_files", [""], "extra scenario YAML files, served under their name"),
    Param("joint_names", [""], "'plant:joint' pairs naming the trajectory's joint per "
          "scenario (default the model's: crane cart, beam beam_cart, joint motor)"),
    Param("tolerance", 1e-6, "TPBVP collocation tolerance (relative)", low=0.0,
          low_open=True, high=1e-2, live=True),
    Param("time_limit", 60.0, "wall-clock limit per solve (of a shortest request or a "
          "range plan: the whole of it); a request that runs out is answered as unknown, "
          "never refused", "s", low=0.0, low_open=True, live=True),
    Param("goal_tolerance", Gate.goal_tolerance, "a plan is refused when, re-simulated, "
          "it ends farther than this from the goal", "m or rad", low=0.0, low_open=True,
          live=True),
    Param("rest_tolerance", Gate.rest_tolerance, "a plan is refused when, re-simulated, "
          "its actuated coordinate ends moving faster than this", "m/s or rad/s", low=0.0,
          low_open=True, live=True),
    Param("residual_tolerance", Gate.residual_tolerance, "a plan is refused when its "
          "re-simulated residual sway on its own model exceeds this fraction of its "
          "transient peak", low=0.0, low_open=True, live=True),
    Param("shaped_residual_tolerance", Gate.shaped_residual_tolerance, "the same for a "
          "shaped baseline (an EI shaper leaves 5 % of the unshaped residual by design)",
          low=0.0, low_open=True, live=True),
    Param("threads", 4, "executor threads (requests served at once)", low=1),
    Param("prebuild", [""], "problems planned once at start-up, in the background, so "
          "that the first request finds them built: 'plant' (nominal) or "
          "'plant:P1,P2' (robust to P1 and P2), the scenario's defaults otherwise"),
)
_GATE_FIELDS = ("goal_tolerance", "rest_tolerance", "residual_tolerance",
                "shaped_residual_tolerance")


class PlannerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("planner", **kwargs)
        p = declare_all(self, PARAMETERS, self.on_parameter)
        self.scenarios = {n: load_scenario(n) for n in builtin_names()}
        for path in p["scenario_files"]:
            if path:
                sc = load_scenario(path)
                self.scenarios[sc.name] = sc
        self.joint_names = parse_joint_names(j for j in p["joint_names"] if j)
        self.tolerance = p["tolerance"]
        self.time_limit = p["time_limit"]
        self.gate = Gate(**{f: p[f] for f in _GATE_FIELDS})
        self.threads = p["threads"]
        if p["long_solve_queue"] >= max(2, self.threads):
            raise InputError("long_solve_queue", f"must be below the executor's threads "
                             f"({max(2, self.threads)}): a request in the long-solve "
                             f"worker holds a thread while it waits, and one must stay "
                             f"free for the others, got {p['long_solve_queue']}")
        self.max_points = p["max_points"]
        self.planner = Planner()
        self.store = PlanStore(p["plan_store_points"], p["plan_store_size"])
        # the answered plans themselves (service.motion.MotionPlan: the solution, the
        # points, what they replaced), for re-plans by from_plan_id; the same bounds
        self.sources = PlanStore(p["plan_store_points"], p["plan_store_size"])
        self.long_solves = LongSolves(p["long_solve_queue"],
                                      [f for f in p["scenario_files"] if f])
        # first, so that it is done (or well on its way) when the service appears
        self._prebuild = parse_prebuild(p["prebuild"], self.scenarios)
        if self._prebuild:
            threading.Thread(target=self._prebuild_all, name="prebuild",
                             daemon=True).start()
        self._ids = itertools.count(1)
        self._id_prefix = f"{socket.gethostname()}-{os.getpid()}"
        self._plans = queue.Queue()
        self._publisher = threading.Thread(target=self._publish_plans, name="plans",
                                           daemon=True)
        qos = QoSProfile(depth=p["plan_history"],
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.plan_pub = self.create_publisher(Plan, p["plan_topic"], qos)
        self.service = self.create_service(PlanMotion, p["service_name"], self.on_request,
                                           qos_profile=SERVICE_QOS,
                                           callback_group=ReentrantCallbackGroup())
        self.get_plan = self.create_service(GetPlan, p["get_plan_service"],
                                            self.on_get_plan, qos_profile=SERVICE_QOS,
                                            callback_group=ReentrantCallbackGroup())
        self._publisher.start()
        self.get_logger().info(
            f"serving {self.service.srv_name} for plants {', '.join(sorted(self.scenarios))};"
            f" plans on {self.plan_pub.topic_name}, kept for {self.get_plan.srv_name}; "
            f"range plans in a worker process (at most {self.long_solves.limit})")

    def _prebuild_all(self):
        """Plan each ``prebuild`` request once (builds or loads the problem, the mapped
        functions, the plant's stepper), off the executor: requests are served meanwhile
        (one lock per problem structure)."""
        for label, req in self._prebuild:
            t0 = time.perf_counter()
            try:
                out = self._plan(req)
                what = "ok" if out.success else f"failed: {out.message}"
            except Exception as exc:  # noqa: BLE001 - a prebuild must never kill the node
                what = f"failed: {exc!r}"
            self.get_logger().info(f"prebuilt {label} in "
                                   f"{(time.perf_counter() - t0) * 1e3:.0f} ms ({what})")

    def on_parameter(self, name, value):
        """A live parameter changed (already checked); the next request uses it."""
        if name in _GATE_FIELDS:
            self.gate = dataclasses.replace(self.gate, **{name: value})
        else:
            setattr(self, name, value)
        self.get_logger().info(f"{name} set to {value:g}")

    def _publish_plans(self):
        while True:
            msg = self._plans.get()
            if msg is None:
                return
            # let the response go out first: serialising the Plan holds the interpreter
            # (0.7 s for 20000 points).  The message is published as a message: its
            # serialised bytes published raw reach a raw subscriber (a bag recorder)
            # with trailing bytes that rosbags refuses.  The store then keeps the bytes
            # (it held the message itself meanwhile)
            time.sleep(PLAN_DELAY)
            try:
                self.plan_pub.publish(msg)
                self.store.replace(msg.plan_id, serialize_message(msg))
            except Exception as exc:  # noqa: BLE001 - e.g. during shutdown
                self.get_logger().warn(f"plan {msg.plan_id} not published: {exc!r}")

    def stop(self):
        self.long_solves.stop()
        self._plans.put(None)
        self._publisher.join(timeout=5.0)

    def on_get_plan(self, request, response):
        """A stored plan by id, or the newest (of ``plant`` when given)."""
        data = self.store.get(request.plan_id, request.plant)
        if data is None:
            what = (f"no plan {clip(request.plan_id)}" if request.plan_id else
                    f"no plan{' of ' + clip(request.plant) if request.plant else ''}")
            response.success = False
            response.message = f"{what}; {self.store.describe()}"
            return response
        response.plan = data if isinstance(data, Plan) else deserialize_message(data, Plan)
        response.success = True
        response.message = f"plan {response.plan.plan_id} ({response.plan.resolved.plant})"
        return response

    def on_request(self, request, response):
        try:
            return self._answer(request, response)
        except Exception as exc:  # noqa: BLE001 - a request must never kill the node
            self.get_logger().error(f"request failed unexpectedly: {clip(repr(exc), 1000)}")
            response = PlanMotion.Response()
            response.success = False
            response.error_code = error_code(INTERNAL_ERROR)
            response.message = f"internal error: {clip(repr(exc), 1000)}"
            return response

    def _plan(self, req: MotionRequest):
        """``plan_motion`` with the node's current (live) tolerance, limits and gate."""
        return plan_motion(self.planner, req, self.scenarios, plans=self.sources,
                           **self._limits())

    def _limits(self) -> dict:
        """``plan_motion``'s keyword arguments from the node's current parameters."""
        return dict(tol=self.tolerance, time_limit=self.time_limit, gate=self.gate,
                    max_points=self.max_points)

    def _solve(self, req: MotionRequest):
        """(answer, MotionPlan or None): a range plan in the long-solve worker (no
        MotionPlan here: a range plan is no start for a re-plan), unless refused before
        solving; the others here."""
        if req.range_parameters:
            try:
                resolve_request(req, self.scenarios, max_points=self.max_points,
                                plans=self.sources)
            except InputError:
                pass  # plan_motion refuses it here at once, with the same message
            else:
                return self.long_solves.run(req, on_queued=self._queued,
                                            **self._limits()), None
        motion = self._plan(req)
        return answer_of(motion), motion

    def _queued(self, n):
        """Log that a range plan went to the worker (``n`` requests in it now)."""
        self.get_logger().info(f"range plan in the long-solve worker: {n} in it (at most "
                               f"{self.long_solves.limit}; pid {self.long_solves.pid})")

    def _answer(self, request, response):
        req = request_from_msg(request)
        result, motion = self._solve(req)
        response.success = result.success
        response.error_code = error_code(result.status)
        response.message = result.message
        response.solve_time = float(result.solve_time)
        response.range_worst_residual_sway = float(result.range_worst_residual)  # NaN: none
        response.switch_time = float(result.switch_time)  # NaN: not a re-plan of a plan
        if not result.success:
            self.get_logger().warn(f"plan refused: {result.message}")
            return response
        plan_id = f"{self._id_prefix}-{next(self._ids)}"
        stamp = self.get_clock().now().to_msg()
        # the trajectory's stamp stays zero, "start on receipt" (joint_trajectory_controller
        # takes a non-zero stamp as the start time, and one already past would skip the
        # start of the move); the Plan message's header says when it was answered
        sc = self.scenarios[result.plant]
        # a plant of several inputs: its joints (the hoist: cart, hoist), in the columns'
        # order; one joint: the joint_names parameter's, else the model's
        joints = default_joints(sc) if result.samples.joints > 1 else \
            self.joint_names.get(result.plant) or default_joint(sc)
        traj = trajectory_msg(result.samples, joints, frame_id=plan_id)
        response.trajectory = traj
        response.effort = result.effort
        response.cost = result.cost
        response.predicted_peak_sway = result.predicted_peak
        response.predicted_residual_sway = result.predicted_residual
        response.predicted_worst_residual_sway = result.predicted_worst_residual
        response.sway_name = result.sway
        response.sway_unit = result.sway_unit
        response.perturbation_labels = list(result.perturbed)
        response.perturbed_residual_sway = [float(v) for v in result.perturbed.values()]
        response.residual_window = float(result.residual_window)
        response.plan_id = plan_id
        response.redundant_parameters = list(result.redundant)
        response.start_state_names = list(result.start_state_names)
        response.start_state_values = [float(v) for v in result.start_state_values]
        msg = Plan()
        msg.header.stamp = stamp
        msg.plan_id = plan_id
        fill_request_msg(msg.request, req)
        fill_request_msg(msg.resolved, result.resolved)
        msg.trajectory = traj
        for f in ("effort", "cost", "solve_time", "sway_name", "sway_unit",
                  "residual_window", "predicted_peak_sway", "predicted_residual_sway",
                  "predicted_worst_residual_sway", "perturbation_labels",
                  "perturbed_residual_sway"):
            setattr(msg, f, getattr(response, f))
        msg.predicted_rms_sway = float(result.predicted_rms)
        self.store.add(plan_id, result.plant, len(traj.points), msg)
        if motion is not None:  # kept for a re-plan from it (from_plan_id)
            self.sources.add(plan_id, result.plant, motion.points, motion)
        # published after the response is sent (off the caller's critical path)
        self._plans.put(msg)
        self.get_logger().info(f"plan {plan_id}: {result.message} "
                               f"({result.solve_time * 1e3:.0f} ms)")
        return response


def main(args=None):
    run_node(PlannerNode, args, threads=lambda node: node.threads)


if __name__ == "__main__":
    main()
