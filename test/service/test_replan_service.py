"""Re-plans through the service body (ROS-free: plan_motion): from an answered plan by id
(through a lookup) or from a measured state, verified as the whole spliced move, and
every refusal with its status and field."""
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from robust_traj.models.scenarios import load_scenario
from robust_traj.service.motion import plan_motion
from robust_traj.simulation.whole_move import Piece
from robust_traj.service.plan_store import PlanStore
from robust_traj.service.request import MotionRequest
from robust_traj.status import INVALID_REQUEST
from robust_traj.trajectory.rebuild import SampledReference
from splice_support import residual, simulate_spliced

SCENARIOS = {n: load_scenario(n) for n in ("crane", "beam")}
T_S = 1.2


def _replan(planner, plans, robust=("L1",), **fields):
    fields = {"goal_position": 0.5, "duration": 2.5, "from_plan_id": "first",
              "from_time": T_S, **fields}
    return plan_motion(planner, MotionRequest("crane", uncertain_parameters=list(robust),
                                              **fields), SCENARIOS, plans=plans)


@pytest.fixture(scope="module")
def first(planner):
    out = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"],
                                             goal_position=0.3, duration=3.0), SCENARIOS)
    assert out.success, out.message
    return out


@pytest.fixture(scope="module")
def plans(first):
    store = PlanStore(max_size=4)
    store.add("first", "crane", first.points, first)
    return store


@pytest.fixture(scope="module")
def robust_replan(planner, plans):
    out = _replan(planner, plans)
    assert out.success, out.message
    return out


def test_replan_from_a_plan_is_verified_as_the_whole_move(planner, first, plans,
                                                          robust_replan):
    """Crane robust to L1, 0 -> 0.3 m in 3 s, re-planned at 1.2 s to 0.5 m in 2.5 s: the
    whole spliced move (re-simulated as the plant splices it) leaves below 1e-5 m
    nominally, and at L1 +-20 % below a third of what a nominal re-plan leaves."""
    out = robust_replan
    assert out.predicted_residual < 1e-5
    assert out.switch_time == T_S and out.resolved.from_plan_id == "first"
    assert len(out.history) == 1 and out.history[0].until == T_S
    nominal = _replan(planner, plans, robust=())
    assert nominal.success, nominal.message
    worst, nominal_worst = out.predicted_worst_residual, nominal.predicted_worst_residual
    assert worst < nominal_worst / 3, (worst, nominal_worst)
    # the trajectory starts where the running one's reference is at the switch
    p, w, _ = SampledReference(first.samples, False).state(T_S)
    assert out.samples.positions[0] == pytest.approx(p, abs=1e-6)
    assert out.samples.velocities[0] == pytest.approx(w, abs=1e-6)
    assert "re-planned from plan first at 1.2 s" in out.message
    req = out.resolved.as_request()
    assert req.from_plan_id == "first" and req.from_time == T_S
    assert req.start_state_names == list(out.resolved.plant.state_names)
    assert req.start_state_values == pytest.approx(list(out.start_state.x))


def test_replan_prediction_agrees_with_an_independent_splice(first, robust_replan):
    """The predicted residual at L1 * 1.2 is that of the spliced references integrated
    with solve_ivp on the numeric model (within 5 %, the points' rebuild)."""
    r = robust_replan.resolved
    plant, window = r.plant, r.scenario.residual_window
    params = dict(r.parameters, L1=r.parameters["L1"] * 1.2)
    pv = plant.parameter_vector(params, bounded=False)
    t, X = simulate_spliced(plant, [pv], first.plan, T_S, robust_replan.plan, window)
    expected = residual(plant, t, X[0], pv, T_S + r.duration, r.sway)
    assert robust_replan.perturbed["L1*1.2"] == pytest.approx(expected, rel=0.05)


def test_replan_of_a_replan(planner, plans, robust_replan):
    """A re-plan of a re-plan re-simulates the three trajectories back to back."""
    plans.add("second", "crane", robust_replan.points, robust_replan)
    out = _replan(planner, plans, goal_position=0.4, duration=2.0, from_plan_id="second",
                  from_time=0.5)
    assert out.success, out.message
    assert [p.until for p in out.history] == [T_S, 0.5]
    assert out.predicted_residual < 1e-5


def test_replan_from_a_measured_state(planner, robust_replan):
    """From a measured moving state (the one of the re-plan above): planned and
    re-simulated from that state."""
    state = robust_replan.start_state.as_dict()
    out = plan_motion(planner, MotionRequest(
        "crane", uncertain_parameters=["L1"], goal_position=0.5, duration=2.5,
        start_state_names=list(state), start_state_values=list(state.values())), SCENARIOS)
    assert out.success, out.message
    assert math.isnan(out.switch_time) and out.history == ()
    assert np.allclose(out.origin, list(state.values()))
    assert out.predicted_residual < 1e-5
    assert "from a measured state" in out.message


def _state(first, **changes):
    plant = first.resolved.plant
    d = dict(zip(plant.state_names, plant.rest_state(0.1, None)))
    d.update(changes)
    return list(d), list(d.values())


@pytest.mark.parametrize("fields, named, says", [
    (dict(start_state_names=["x"], start_state_values=[0.0]), "from_plan_id", "not both"),
    (dict(from_plan_id="nope"), "from_plan_id", "unknown plan_id 'nope'"),
    (dict(from_time=3.5), "from_time", "0 < from_time < 3"),
    (dict(from_time=0.0), "from_time", "0 < from_time < 3"),
    (dict(from_time=3.0), "from_time", "at its ends it is at rest"),
    (dict(start_position=0.1), "start_position", "leave start_position 0"),
    (dict(parameter_names=["L1"], parameter_values=[0.5]), "parameter_values",
     "continues its model"),
    (dict(method="zvd"), "method", "a shaper assumes a start at rest"),
    (dict(range_parameters=["L1"], range_half_widths=[0.2], residual_tolerance=1e-3),
     "from_plan_id", "a range re-plan is not served"),
])
def test_replan_refusals(planner, plans, fields, named, says):
    robust = () if "range_parameters" in fields else ("L1",)
    out = _replan(planner, plans, robust=robust, **fields)
    assert not out.success and out.status == INVALID_REQUEST
    assert out.field == named and says in out.message, out.message


def test_replan_refuses_another_plant_and_a_stray_from_time(planner, plans):
    out = plan_motion(planner, MotionRequest("beam", from_plan_id="first", from_time=1.0),
                      SCENARIOS, plans=plans)
    assert out.status == INVALID_REQUEST and out.field == "from_plan_id"
    assert "not of the beam" in out.message
    out = plan_motion(planner, MotionRequest("crane", from_time=1.0), SCENARIOS, plans=plans)
    assert out.status == INVALID_REQUEST and out.field == "from_time"


def test_replan_refuses_a_whole_move_too_long_to_re_simulate(planner, first):
    """A chain of re-plans is re-simulated whole: beyond MAX_DURATION it is refused."""
    long = dataclasses.replace(first, history=(Piece(first.samples, 599.0),))
    out = _replan(planner, {"first": long})
    assert out.status == INVALID_REQUEST and out.field == "from_plan_id"
    assert "the whole move" in out.message and "measured state" in out.message


def test_replan_refuses_a_shaped_or_range_source(planner, first):
    shaped = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"],
                                                method="zvd"), SCENARIOS)
    assert shaped.success, shaped.message
    ranged = dataclasses.replace(first, ranged=SimpleNamespace(worst=0.0))
    for source, what in ((shaped, "a shaped baseline"), (ranged, "a range plan")):
        out = plan_motion(planner, MotionRequest("crane", goal_position=0.5,
                                                 from_plan_id="s", from_time=1.0),
                          SCENARIOS, plans={"s": source})
        assert out.status == INVALID_REQUEST and out.field == "from_plan_id"
        assert what in out.message and "no planner solution" in out.message


@pytest.mark.parametrize("change, named", [
    ("short", "start_state_values"), ("nan", "start_state_values"),
    ("unknown", "start_state_names"), ("missing", "start_state_names"),
])
def test_measured_state_refusals(planner, first, change, named):
    names, values = _state(first)
    if change == "short":
        values = values[:-1]
    elif change == "nan":
        values[0] = math.nan
    elif change == "unknown":
        names[0] = "bogus"
    else:
        names, values = names[1:], values[1:]
    out = plan_motion(planner, MotionRequest("crane", goal_position=0.5,
                                             start_state_names=names,
                                             start_state_values=values), SCENARIOS)
    assert out.status == INVALID_REQUEST and out.field == named, out.message


def test_measured_state_refuses_a_range_plan(planner, first):
    names, values = _state(first)
    out = plan_motion(planner, MotionRequest(
        "crane", goal_position=0.5, start_state_names=names, start_state_values=values,
        range_parameters=["L1"], range_half_widths=[0.2], residual_tolerance=1e-3),
        SCENARIOS)
    assert out.status == INVALID_REQUEST and out.field == "start_state_names"
    assert "a range re-plan is not served" in out.message
