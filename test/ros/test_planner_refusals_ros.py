"""Through the session's real planner node: requests refused before solving (too many
points for max_points, a range that moves a mode too far, a range tolerance below what
the verification resolves) answer INVALID_REQUEST naming the field and the limit, with
no trajectory; a smooth plan's message says it is smooth."""
from __future__ import annotations

import pytest

from ros_support import call

pytestmark = pytest.mark.ros

REFUSED = [
    ({"plant": "crane", "sample_period": 0.0001},
     "bad request: sample_period: 0.0001 s gives 30001 points, above max_points 20000"),
    ({"plant": "crane", "range_parameters": ["L1"], "range_half_widths": [0.99],
      "residual_tolerance": 0.001},
     "bad request: range_half_widths: at L1 x 0.01 mode 2's linearised frequency is 7.29 "
     "times nominal"),
    ({"plant": "crane", "range_parameters": ["L1"], "range_half_widths": [0.2],
      "residual_tolerance": 1e-9},
     "bad request: residual_tolerance: 1e-09 m is below 1e-06 of the 0.3 move"),
]


@pytest.mark.parametrize("fields, words", REFUSED,
                         ids=["max_points", "range-mode-shift", "range-tolerance-floor"])
def test_a_request_beyond_the_planners_limits_is_refused_by_the_node(ros_system, fields,
                                                                      words):
    """Each is answered at once (no solve, no long-solve worker): success false,
    INVALID_REQUEST, the message naming the field and the limit (max_points 20000 from
    config/planner.yaml; the mode's frequency beyond 1 +- 0.5 of nominal; 1e-6 of the
    move), no trajectory."""
    from robust_traj_interfaces.srv import PlanMotion
    res = call(ros_system.node, ros_system.client, ros_system.request(**fields),
               timeout=60)
    assert not res.success, res.message
    assert res.error_code == PlanMotion.Response.INVALID_REQUEST, (res.error_code,
                                                                   res.message)
    assert res.message.startswith(words), res.message
    if "range_half_widths" in words:
        assert "beyond 1 +- 0.5" in res.message, res.message
    assert len(res.trajectory.points) == 0
    assert res.solve_time < 5, res.solve_time


def test_a_smooth_plan_says_so(ros_system):
    """A smooth robust crane plan through the node: its message says "smooth robust to
    L1", and its trajectory starts and ends with a zero reference (|a| < 1e-9)."""
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="crane", uncertain_parameters=["L1"], smooth=True))
    assert res.success, res.message
    assert "smooth robust to L1" in res.message, res.message
    points = res.trajectory.points
    assert abs(points[0].accelerations[0]) < 1e-9 and abs(points[-1].accelerations[0]) < 1e-9
