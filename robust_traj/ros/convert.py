"""Conversions between the core's objects and ROS messages (no logic of their own)."""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..evaluation.trajectory import TrajectorySamples
from ..planning.request import MotionRequest

REQUEST_FIELDS = ("plant", "parameter_names", "parameter_values", "uncertain_parameters",
                  "start_position", "goal_position", "duration", "beta", "gamma",
                  "max_input", "sample_period", "smooth", "sway_measure")
_LISTS = ("parameter_names", "parameter_values", "uncertain_parameters")


def request_from_msg(msg) -> MotionRequest:
    """A PlanMotion request (or a MotionRequest message) as the core's MotionRequest."""
    return MotionRequest(**{f: list(getattr(msg, f)) if f in _LISTS else getattr(msg, f)
                            for f in REQUEST_FIELDS})


def fill_request_msg(msg, req: MotionRequest):
    """Copy a MotionRequest into a MotionRequest message (or a PlanMotion request)."""
    for f in REQUEST_FIELDS:
        value = getattr(req, f)
        if f in _LISTS:
            value = [float(v) for v in value] if f == "parameter_values" else \
                [str(v) for v in value]
        elif f == "smooth":
            value = bool(value)
        elif not isinstance(value, str):
            value = float(value)
        setattr(msg, f, value)
    return msg


def duration_msg(t: float) -> Duration:
    sec = int(np.floor(t))
    nanosec = int(round((t - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return Duration(sec=sec, nanosec=nanosec)


def trajectory_msg(samples: TrajectorySamples, joint_name: str, stamp=None,
                   frame_id: str = "") -> JointTrajectory:
    """One-joint JointTrajectory of ``samples`` (``effort`` only when torque-driven)."""
    msg = JointTrajectory()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.joint_names = [joint_name]
    eff = samples.effort
    points = []
    for k, t in enumerate(samples.t.tolist()):
        pt = JointTrajectoryPoint()
        pt.positions = [float(samples.positions[k])]
        pt.velocities = [float(samples.velocities[k])]
        pt.accelerations = [float(samples.accelerations[k])]
        if eff is not None:
            pt.effort = [float(eff[k])]
        pt.time_from_start = duration_msg(t)
        points.append(pt)
    msg.points = points
    return msg


def samples_from_msg(msg: JointTrajectory) -> TrajectorySamples:
    """The points of a one-joint trajectory; ValueError says what is missing."""
    if len(msg.joint_names) != 1:
        raise ValueError(f"expected one joint, got {list(msg.joint_names)}")
    pts = msg.points
    if len(pts) < 2:
        raise ValueError(f"needs at least two points, got {len(pts)}")
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts])

    def column(name, required):
        rows = [getattr(p, name) for p in pts]
        if all(len(r) == 1 for r in rows):
            return np.array([r[0] for r in rows], float)
        if required:
            raise ValueError(f"every point needs one value in {name!r}")
        return None
    eff = column("effort", False)
    acc = column("accelerations", eff is None)
    pos = column("positions", eff is None)
    vel = column("velocities", eff is None)
    return TrajectorySamples(t, pos, vel, acc, eff)
