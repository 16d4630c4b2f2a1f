"""The planner's trajectories pass ros2_control's joint_trajectory_controller validation.

The rules, restated from the controller's ``validate_trajectory_msg`` (ros2_controllers,
Jazzy) rather than from the plant's own checks: joint names non-empty and the
controller's; at least one point; a non-zero header stamp that does not end in the past;
the last point's velocity within float epsilon of zero (unless
``allow_nonzero_velocity_at_trajectory_end``); ``time_from_start`` strictly increasing;
positions of the joints' size, velocities and accelerations empty or of that size; no
effort.  Each answer of the service's core (``plan_motion``) is made into the message
the planner node sends (``convert.trajectory_msg``) and checked.  The torque-driven
joint's trajectories carry the torque reference in ``effort``, which the controller
refuses: that exception is documented in the README and checked here to be the only one.
"""
import numpy as np
import pytest

from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import Planner
from robust_traj.ros.convert import trajectory_msg
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest

FLOAT_EPS = float(np.finfo(np.float32).eps)  # std::numeric_limits<float>::epsilon()


def controller_refusal(msg, joints, now_s=None) -> str:
    """Why joint_trajectory_controller would refuse ``msg`` ("" when it accepts it)."""
    names = list(msg.joint_names)
    if len(names) != len(joints):
        return "joints on incoming trajectory don't match the controller joints"
    if not names:
        return "empty joint names"
    if not msg.points:
        return "empty trajectory"
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    last = msg.points[-1].time_from_start
    if stamp != 0.0 and now_s is not None and \
            stamp + last.sec + 1e-9 * last.nanosec < now_s:
        return "non-zero start time that ends in the past"
    for name in names:
        if name not in joints:
            return f"joint {name} is not the controller's"
    for v in msg.points[-1].velocities:
        if abs(v) > FLOAT_EPS:
            return f"velocity of the last point is not zero: {v!r}"
    previous = -1
    for i, p in enumerate(msg.points):
        t = p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec
        if i > 0 and t <= previous:
            return f"time between points {i - 1} and {i} is not strictly increasing"
        previous = t
        if len(p.positions) != len(names):
            return f"positions of point {i} are not of the joints' size"
        for field in ("velocities", "accelerations"):
            values = getattr(p, field)
            if len(values) and len(values) != len(names):
                return f"{field} of point {i} are not of the joints' size"
        if len(p.effort):
            return "trajectories with effort fields are not supported"
    return ""


REQUESTS = {
    "crane robust": MotionRequest("crane", uncertain_parameters=["L1"]),
    "crane nominal": MotionRequest("crane"),
    "crane zvd": MotionRequest("crane", uncertain_parameters=["L1"], method="zvd"),
    "crane shortest": MotionRequest("crane", uncertain_parameters=["L1"], max_input=0.5,
                                    shortest=True),
    "crane smooth": MotionRequest("crane", uncertain_parameters=["L1"], smooth=True),
    "crane speed": MotionRequest("crane", uncertain_parameters=["L1"], max_speed=0.15),
    "beam robust": MotionRequest("beam", uncertain_parameters=["m_p"]),
    "joint robust": MotionRequest("joint", uncertain_parameters=["k"]),
}


@pytest.fixture(scope="module")
def answers():
    scenarios = {n: load_scenario(n) for n in ("crane", "beam", "joint")}
    planner = Planner()
    return {label: plan_motion(planner, req, scenarios) for label, req in REQUESTS.items()}


@pytest.mark.parametrize("label", list(REQUESTS))
def test_the_controller_accepts_the_planners_trajectories(answers, label):
    out = answers[label]
    assert out.success, out.message
    msg = trajectory_msg(out.samples, "rail", frame_id="p1")
    why = controller_refusal(msg, ["rail"])
    if label.startswith("joint"):  # torque-driven: the documented exception
        assert why == "trajectories with effort fields are not supported"
        msg2 = trajectory_msg(out.samples, "rail")
        for p in msg2.points:
            p.effort = []
        assert controller_refusal(msg2, ["rail"]) == ""
    else:
        assert why == "", why


def test_the_rules_refuse_what_the_controller_refuses(answers):
    """The restatement can fail: each rule broken once."""
    good = trajectory_msg(answers["crane robust"].samples, "rail")
    assert controller_refusal(good, ["rail"]) == ""
    assert "match" in controller_refusal(good, ["rail", "other"])
    assert "not the controller's" in controller_refusal(good, ["hoist"])
    bad = trajectory_msg(answers["crane robust"].samples, "rail")
    bad.points[-1].velocities = [1e-3]
    assert "last point" in controller_refusal(bad, ["rail"])
    bad = trajectory_msg(answers["crane robust"].samples, "rail")
    bad.points[3].time_from_start = bad.points[2].time_from_start
    assert "strictly increasing" in controller_refusal(bad, ["rail"])
    bad = trajectory_msg(answers["crane robust"].samples, "rail")
    bad.points[5].positions = [0.0, 1.0]
    assert "positions" in controller_refusal(bad, ["rail"])
    bad = trajectory_msg(answers["crane robust"].samples, "rail")
    bad.header.stamp.sec = 100
    assert "past" in controller_refusal(bad, ["rail"], now_s=1000.0)
