"""Plan files: a saved and loaded plan is the same plan to the last bit, a re-plan from
it is the re-plan from the plan in memory, and bad files are refused by name."""
import json

import numpy as np
import pytest

from robust_traj.errors import InputError
from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.plan_file import load_plan, save_plan
from robust_traj.planning.result import PlanResult
from robust_traj.planning.start_state import StartState
from robust_traj.trajectory.sampling import sample_plan


@pytest.fixture(scope="module")
def crane():
    sc = load_scenario("crane")
    return sc, sc.plant()


@pytest.fixture(scope="module")
def first(planner, crane):
    sc, plant = crane
    plan = planner.plan(plant, sc.parameters, start=0.0, goal=0.3, duration=3.0,
                        robust=("L1",))
    assert plan.success, plan.message
    return plan


@pytest.fixture(scope="module")
def second(planner, crane, first):
    sc, plant = crane
    st = StartState.from_plan(plant, first, 1.2)
    plan = planner.plan(plant, sc.parameters, goal=0.5, duration=2.5, robust=("L1",),
                        start_state=st)
    assert plan.success, plan.message
    return plan


def _round_trip(plan, tmp_path, name="p.json"):
    path = tmp_path / name
    save_plan(plan, path)
    return load_plan(path)


def _same(a, b):
    """Bit-identical arrays (NaN equal to NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    assert np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("which", ["first", "second"])
def test_round_trip_bit_identical(request, crane, tmp_path, which):
    """The reference at 1000 points, the state spline, the augmented interpolant at random
    times and every point of sample_plan are the same floats after save and load; the
    problem key equals the plan's (warm starts), the figures and the start state too."""
    plan = request.getfixturevalue(which)
    _, plant = crane
    back = _round_trip(plan, tmp_path)
    t = np.linspace(0.0, plan.duration, 1000)
    _same(back.v_poly(t), plan.v_poly(t))
    _same(back.state_spline(t), plan.state_spline(t))
    for tr in np.random.default_rng(3).uniform(0.0, plan.duration, 25):
        _same(back.augmented_at(tr)[1], plan.augmented_at(tr)[1])
    a, b = sample_plan(plant, plan, 0.01), sample_plan(plant, back, 0.01)
    for k in ("t", "positions", "velocities", "accelerations"):
        _same(getattr(b, k), getattr(a, k))
    for k in ("t", "v", "states", "costates"):
        _same(getattr(back, k), getattr(plan, k))
    _same(back.solution[1], plan.solution[1])
    assert back.key == plan.key
    assert back.summary() == plan.summary()
    assert back.sensitivity_rows == plan.sensitivity_rows
    if plan.start_state is None:
        assert back.start_state is None
    else:
        _same(back.start_state.x, plan.start_state.x)
        _same(back.start_state.sensitivity("L1"), plan.start_state.sensitivity("L1"))
        assert back.switch_time == plan.switch_time == 1.2


def test_replan_from_loaded_plan_equals_replan_in_memory(planner, crane, first, second,
                                                         tmp_path):
    """StartState.from_plan of the loaded plan at 1.2 s is the in-memory one to the last
    bit (state and carried sensitivity), and the re-plan from it has the same v to 1e-12."""
    sc, plant = crane
    back = _round_trip(first, tmp_path)
    st0 = StartState.from_plan(plant, first, 1.2)
    st1 = StartState.from_plan(plant, back, 1.2)
    _same(st1.x, st0.x)
    _same(st1.sensitivity("L1"), st0.sensitivity("L1"))
    assert st1.reference == st0.reference
    again = planner.plan(plant, sc.parameters, goal=0.5, duration=2.5, robust=("L1",),
                         start_state=st1)
    assert again.success, again.message
    assert np.max(np.abs(again.v - second.v)) <= 1e-12
    # a warm start from the loaded plan is taken (same key)
    warm = planner.plan(plant, sc.parameters, start=0.0, goal=0.3, duration=3.0,
                        robust=("L1",), warm_start=back)
    assert warm.success and warm.newton_iterations <= 2


def test_loaded_replan_refuses_unknown_sensitivity(crane, second, tmp_path):
    """A loaded re-plan's start keeps the sensitivities it carried; one it did not carry
    would need the plan it came from, which the file does not hold: InputError."""
    back = _round_trip(second, tmp_path)
    with pytest.raises(InputError, match="from_plan: .*sensitivity to L2 is not known"):
        back.start_state.sensitivity("L2")


def test_measured_start_round_trip(planner, crane, tmp_path):
    """A plan from a measured state keeps that state; its sensitivities stay zero."""
    sc, plant = crane
    x = plant.rest_state(0.1, plant.parameter_vector(sc.parameters))
    st = StartState.measured(plant, plant.state_names, x)
    plan = planner.plan(plant, sc.parameters, goal=0.4, duration=3.0, robust=("L1",),
                        start_state=st)
    assert plan.success, plan.message
    back = _round_trip(plan, tmp_path)
    _same(back.start_state.x, x)
    assert not back.start_state.sensitivity("L2").any()
    assert back.switch_time is None


def test_bad_files_refused(crane, first, tmp_path):
    """Not JSON, another format, another version, a failed plan, a missing file, a
    damaged one and the wrong plant are InputErrors naming the file or plant."""
    path = tmp_path / "p.json"
    save_plan(first, path)
    data = json.loads(path.read_text())
    cases = {"notjson": ("{", "not JSON"),
             "format": ({**data, "format": "other"}, "not a plan file"),
             "version": ({**data, "version": 99}, "version 99"),
             "failed": ({**data, "success": False, "status": "NOT_CONVERGED"},
                        "failed plan"),
             "damaged": ({k: v for k, v in data.items() if k != "v_poly"}, "damaged")}
    for name, (content, text) in cases.items():
        p = tmp_path / f"{name}.json"
        p.write_text(content if isinstance(content, str) else json.dumps(content))
        with pytest.raises(InputError, match=f"plan_file: .*{text}"):
            load_plan(p)
    with pytest.raises(InputError, match="plan_file: cannot read"):
        load_plan(tmp_path / "missing.json")
    with pytest.raises(InputError, match="plant: .*not of the joint"):
        load_plan(path, load_scenario("joint").plant())
    failed = PlanResult(False, "no", "crane", {}, (), {}, 0.0, 1.0, 1.0)
    with pytest.raises(InputError, match="plan: a failed plan"):
        save_plan(failed, tmp_path / "f.json")
