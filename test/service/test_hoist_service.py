"""The planning service for a plant of two inputs (the hoist: cart and hoist joints):
per-joint start, goal and bounds, the sampled two-joint trajectory re-simulated by the
plant simulator and gated per joint, and the fields it cannot take refused by name."""
from __future__ import annotations

import numpy as np
import pytest

from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import Planner
from robust_traj.service.answer import answer_of
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest
from robust_traj.simulation.plant_simulator import execute
from robust_traj.simulation.verify import sway_peaks
from robust_traj.status import INFEASIBLE, INVALID_REQUEST

SCENARIOS = {n: load_scenario(n) for n in ("hoist", "crane")}


@pytest.fixture(scope="module")
def planner():
    return Planner()


@pytest.fixture(scope="module")
def robust(planner):
    return plan_motion(planner, MotionRequest(plant="hoist", uncertain_parameters=["L2"]),
                       SCENARIOS)


def test_the_scenarios_move_as_two_joints_at_rest_at_both_ends(robust):
    """The hoist's default request plans (0, 0.8) -> (0.3, 0.47) in 3 s: 301 points of
    two joints, each starting at rest at its start and ending at rest at its goal (the
    reference's exact integrals: |w| below 1e-9 at the end); the resolved request carries
    the lists and zero scalars."""
    assert robust.success, robust.message
    s = robust.samples
    assert s.positions.shape == s.velocities.shape == s.accelerations.shape == (301, 2)
    assert np.allclose(s.positions[0], [0.0, 0.8], atol=1e-12)
    assert np.allclose(s.positions[-1], [0.3, 0.47], atol=1e-9)
    assert np.all(s.velocities[0] == 0.0)
    assert np.max(np.abs(s.velocities[-1])) < 1e-9
    ans = answer_of(robust)
    assert ans.resolved.start_positions == [0.0, 0.8]
    assert ans.resolved.goal_positions == [0.3, 0.47]
    assert ans.resolved.start_position == ans.resolved.goal_position == 0.0
    assert "plan of (0, 0.8) -> (0.3, 0.47)" in robust.message


def test_the_prediction_is_the_plant_simulators_and_matches_the_plan(robust):
    """The service's predicted figures are the plant simulator's execution of the 10 ms
    points (both joints' quintics, RK4 on the two-input model): the same figures as
    ``execute`` gives, bit for bit, and within 1e-6 m of the plan's own re-simulation at
    its transient peak (0.0363 m); the robust residual stays below 1e-6 m (the 10 ms
    points' quintic against the planned reference)."""
    sc = SCENARIOS["hoist"]
    plant = sc.plant()
    pvals = plant.parameter_vector(robust.plan.parameters)
    f = execute(plant, pvals, robust.samples, sc.residual_window).figures["physical"]
    assert f.residual_peak == robust.predicted_residual
    assert f.transient_peak == robust.predicted_peak
    offline = sway_peaks(plant, pvals, robust.plan, sc.residual_window, "physical")
    assert abs(offline["transient_peak"] - robust.predicted_peak) < 1e-6
    assert robust.predicted_residual < 1e-6
    assert set(robust.perturbed) == {"L2*0.8", "L2*1.2"}


def test_per_joint_start_goal_and_bounds(planner):
    """start_positions/goal_positions choose the move; max_inputs bound each input; a
    bound below the cart's rigid bound 4 D / T^2 is INFEASIBLE naming max_inputs."""
    r = plan_motion(planner, MotionRequest(plant="hoist", start_positions=[0.1, 0.7],
                                           goal_positions=[0.3, 0.5],
                                           max_inputs=[1.0, 1.0]), SCENARIOS)
    assert r.success, r.message
    assert np.allclose(r.samples.positions[-1], [0.3, 0.5], atol=1e-9)
    r = plan_motion(planner, MotionRequest(plant="hoist", max_inputs=[0.1, 1.0]), SCENARIOS)
    assert r.status == INFEASIBLE and r.field == "max_inputs", r.message


@pytest.mark.parametrize("fields, name", [
    ({"start_position": 0.1}, "start_position"),
    ({"goal_position": 0.3}, "goal_position"),
    ({"start_positions": [0.0, 0.8]}, "goal_positions"),
    ({"start_positions": [0.0], "goal_positions": [0.3]}, "start_positions"),
    ({"start_positions": [0.0, 0.8], "goal_positions": [0.0, 0.8]}, "goal_positions"),
    ({"max_inputs": [1.0]}, "max_inputs"),
    ({"max_inputs": [1.0, 0.0]}, "max_inputs[hoist]"),
    ({"max_inputs": [1.0, 1.0], "max_input": 1.0}, "max_input"),
    ({"range_parameters": ["L2"], "range_half_widths": [0.2]}, "range_parameters"),
    ({"residual_tolerance": 1e-3}, "residual_tolerance"),
    ({"method": "zvd"}, "method"),
    ({"from_plan_id": "somewhere", "from_time": 1.0}, "from_plan_id"),
    ({"start_state_names": ["y"], "start_state_values": [0.0]}, "start_state_names"),
    ({"max_speed": 0.1}, "max_speed"),
    ({"smooth": True}, "smooth"),
])
def test_what_the_hoist_cannot_take_is_refused_by_name(planner, fields, name):
    """Each field a two-input plant cannot take (yet) is INVALID_REQUEST naming it."""
    r = plan_motion(planner, MotionRequest(plant="hoist", **fields), SCENARIOS)
    assert r.status == INVALID_REQUEST and r.field == name, r.message
    assert r.message.startswith(f"bad request: {name}: ") and r.samples is None


@pytest.mark.slow
def test_the_shortest_hoist_move_through_the_service(planner):
    """``shortest`` with a bound per input (0.5, 0.3): the move found to 1 ms (2.732 s),
    its sampled trajectory within both bounds at every point, the message saying how the
    duration below was refused.  Slow: the search takes about 13 s."""
    r = plan_motion(planner, MotionRequest(plant="hoist", uncertain_parameters=["L2"],
                                           shortest=True, max_inputs=[0.5, 0.3]), SCENARIOS)
    assert r.success, r.message
    assert 2.6 < r.resolved.duration < 2.8
    assert "shortest (within (0.5, 0.3) m/s^2)" in r.message and "refused" in r.message
    peaks = np.max(np.abs(r.samples.accelerations), axis=0)
    assert np.all(peaks <= np.array([0.5, 0.3]) * (1 + 1e-3)), peaks


def test_a_single_input_plant_refuses_the_lists(planner):
    """The crane's request takes the scalars: the per-joint lists are refused by name."""
    for name in ("start_positions", "goal_positions", "max_inputs"):
        r = plan_motion(planner, MotionRequest(plant="crane", **{name: [0.1]}), SCENARIOS)
        assert r.status == INVALID_REQUEST and r.field == name, r.message
