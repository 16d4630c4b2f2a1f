"""Conversions between the core's objects and ROS messages (no logic of their own)."""
from __future__ import annotations

from array import array

import numpy as np
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..errors import clip
from ..models import MODELS
from ..trajectory.sampling import TrajectorySamples
from ..service.request import MotionRequest

REQUEST_FIELDS = ("plant", "parameter_names", "parameter_values", "uncertain_parameters",
                  "start_position", "goal_position", "duration", "beta", "gamma",
                  "max_input", "sample_period", "smooth", "sway_measure", "method", "shortest",
                  "range_parameters", "range_half_widths", "residual_tolerance", "max_speed",
                  "from_plan_id", "from_time", "start_state_names", "start_state_values",
                  "start_positions", "goal_positions", "max_inputs")
_LISTS = ("parameter_names", "parameter_values", "uncertain_parameters", "range_parameters",
          "range_half_widths", "start_state_names", "start_state_values", "start_positions",
          "goal_positions", "max_inputs")
_FLOAT_LISTS = ("parameter_values", "range_half_widths", "start_state_values",
                "start_positions", "goal_positions", "max_inputs")
# the trajectory's joint per single-input model (a scenario's ``model``: beam5 is a beam;
# planner_node's joint_names, per scenario name, and plant_node's joint_name override it):
# distinct, so that a plant refuses another machine's plan; the models' ``joint_names``
# (crane cart, beam beam_cart, joint motor)
DEFAULT_JOINTS = {name: cls.joint_names[0] for name, cls in MODELS.items()
                  if cls.n_inputs == 1}


def default_joint(scenario) -> str:
    """The actuated joint's name for ``scenario``'s model ("actuated" for another)."""
    return DEFAULT_JOINTS.get(scenario.model, "actuated")


def default_joints(scenario) -> tuple:
    """The trajectory's joints for ``scenario``'s model: the model's ``joint_names`` for
    a plant of several inputs (the hoist: cart, hoist), else ``(default_joint,)``."""
    cls = MODELS.get(scenario.model)
    if cls is not None and cls.n_inputs > 1:
        return tuple(cls.joint_names)
    return (default_joint(scenario),)


def request_from_msg(msg) -> MotionRequest:
    """A PlanMotion request (or a MotionRequest message) as the core's MotionRequest."""
    return MotionRequest(**{f: list(getattr(msg, f)) if f in _LISTS else getattr(msg, f)
                            for f in REQUEST_FIELDS})


def fill_request_msg(msg, req: MotionRequest):
    """Copy a MotionRequest into a MotionRequest message (or a PlanMotion request)."""
    for f in REQUEST_FIELDS:
        value = getattr(req, f)
        if f in _LISTS:
            value = [float(v) for v in value] if f in _FLOAT_LISTS else \
                [str(v) for v in value]
        elif f in ("smooth", "shortest"):
            value = bool(value)
        elif not isinstance(value, str):
            value = float(value)
        setattr(msg, f, value)
    return msg


def seconds(stamp) -> float:
    """A builtin_interfaces Time or Duration in seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def duration_msg(t: float) -> Duration:
    sec = int(np.floor(t))
    nanosec = int(round((t - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return Duration(sec=sec, nanosec=nanosec)


def _point_fast(pos, vel, acc, eff, sec, nanosec):
    """A JointTrajectoryPoint filled through its slots: the generated setters check and
    convert every field, which for thousands of points costs more than the solve's
    sampling.  ``_FAST_POINTS`` is only True when this gives the same message as the
    public constructor (checked once at import)."""
    d = Duration.__new__(Duration)
    d._sec, d._nanosec, d._check_fields = sec, nanosec, False
    p = JointTrajectoryPoint.__new__(JointTrajectoryPoint)
    p._positions = array("d", pos if isinstance(pos, list) else (pos,))
    p._velocities = array("d", vel if isinstance(vel, list) else (vel,))
    p._accelerations = array("d", acc if isinstance(acc, list) else (acc,))
    p._effort = array("d", () if eff is None else (eff,))
    p._time_from_start = d
    p._check_fields = False
    return p


def _point_public(pos, vel, acc, eff, sec, nanosec):
    def row(v):
        return v if isinstance(v, list) else [v]
    return JointTrajectoryPoint(positions=row(pos), velocities=row(vel),
                                accelerations=row(acc),
                                effort=[] if eff is None else [eff],
                                time_from_start=Duration(sec=sec, nanosec=nanosec))


def _fast_points_work() -> bool:
    try:
        from rclpy.serialization import deserialize_message, serialize_message
        args = (0.25, -1.5, 3.0, 0.5, 2, 125)
        a, b = _point_fast(*args), _point_public(*args)
        # (the serialised bytes may differ in their alignment padding)
        return a == b and deserialize_message(serialize_message(a),
                                              JointTrajectoryPoint) == b
    except Exception:  # noqa: BLE001 - another message layout: use the public path
        return False


_FAST_POINTS = _fast_points_work()


def trajectory_msg(samples: TrajectorySamples, joint_name, stamp=None,
                   frame_id: str = "") -> JointTrajectory:
    """JointTrajectory of ``samples`` (``effort`` only when torque-driven): one joint
    named ``joint_name``, or for samples of several joints (2-D arrays) one value per
    joint at every point, ``joint_name`` then the joints' names in the columns' order."""
    msg = JointTrajectory()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    names = [joint_name] if isinstance(joint_name, str) else [str(n) for n in joint_name]
    if len(names) != samples.joints:
        raise ValueError(f"{samples.joints} joint(s) of samples, {len(names)} names")
    msg.joint_names = names
    t = np.asarray(samples.t, float)
    sec = np.floor(t).astype(np.int64)
    nanosec = np.round((t - sec) * 1e9).astype(np.int64)
    carry = nanosec >= 1_000_000_000
    sec[carry] += 1
    nanosec[carry] -= 1_000_000_000
    eff = [None] * len(t) if samples.effort is None else np.asarray(samples.effort).tolist()
    make = _point_fast if _FAST_POINTS else _point_public
    msg.points = [make(p, v, a, e, s, n) for p, v, a, e, s, n in zip(
        np.asarray(samples.positions, float).tolist(),
        np.asarray(samples.velocities, float).tolist(),
        np.asarray(samples.accelerations, float).tolist(), eff, sec.tolist(),
        nanosec.tolist())]
    return msg


def samples_from_msg(msg: JointTrajectory, joints: int = 1) -> TrajectorySamples:
    """The points of a trajectory of ``joints`` joints (2-D arrays, one column per joint,
    for more than one); ValueError says what is missing or of the wrong size (as
    ros2_control's controllers, positions, velocities, accelerations and effort each have
    one value a point per joint, the joints' number, or, where optional, none)."""
    pts = msg.points
    if joints > 1:
        return _joints_samples(msg, joints)
    if len(msg.joint_names) != 1:
        raise ValueError(f"expected one joint, got {clip(list(msg.joint_names))}")
    if len(pts) < 2:
        raise ValueError(f"needs at least two points, got {len(pts)}")
    t = np.array([seconds(p.time_from_start) for p in pts])

    def column(name, required):
        rows = [getattr(p, name) for p in pts]
        sizes = [len(r) for r in rows]
        if all(n == 1 for n in sizes):
            return np.array([r[0] for r in rows], float)
        if not required and not any(sizes):
            return None
        k = next(k for k, n in enumerate(sizes) if n != 1)
        raise ValueError(f"every point needs one value in {name!r} (one joint): point {k} "
                         f"has {sizes[k]}")
    eff = column("effort", False)
    acc = column("accelerations", eff is None)
    pos = column("positions", eff is None)
    vel = column("velocities", eff is None)
    return TrajectorySamples(t, pos, vel, acc, eff)


def _joints_samples(msg: JointTrajectory, joints: int) -> TrajectorySamples:
    """``samples_from_msg`` of several joints: positions, velocities and accelerations
    each of ``joints`` values at every point (effort none)."""
    pts = msg.points
    if len(msg.joint_names) != joints:
        raise ValueError(f"expected {joints} joints, got {clip(list(msg.joint_names))}")
    if len(pts) < 2:
        raise ValueError(f"needs at least two points, got {len(pts)}")
    t = np.array([seconds(p.time_from_start) for p in pts])
    columns = {}
    for name in ("positions", "velocities", "accelerations"):
        rows = [getattr(p, name) for p in pts]
        bad = next((k for k, r in enumerate(rows) if len(r) != joints), None)
        if bad is not None:
            raise ValueError(f"every point needs {joints} values in {name!r} (one per "
                             f"joint): point {bad} has {len(rows[bad])}")
        columns[name] = np.array([list(r) for r in rows], float)
    if any(len(p.effort) for p in pts):
        k = next(k for k, p in enumerate(pts) if len(p.effort))
        raise ValueError(f"effort is not taken for these joints (acceleration-driven): "
                         f"point {k} has {len(pts[k].effort)}")
    return TrajectorySamples(t, columns["positions"], columns["velocities"],
                             columns["accelerations"])
