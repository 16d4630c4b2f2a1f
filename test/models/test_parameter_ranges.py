"""Physical ranges of the models' parameters and extreme request values: every value out
of its parameter's physical range is a refusal of the request naming
``parameter_values[NAME]`` and the range, never a solve; extreme values of the other
fields (durations of 1e-6 s and 1e6 s, tiny and huge bounds and weights) give a refusal
or a failed solve with a message, never an exception, and never samples."""
from __future__ import annotations

import math

import pytest

from robust_traj.errors import InputError
from robust_traj.models import make_plant
from robust_traj.models.scenarios import builtin_names, load_scenario
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MAX_DURATION, MotionRequest, resolve_request

MODELS = {"crane": {}, "beam": {}, "joint": {"lag": True}}
PARAMETERS = [(model, q) for model, options in MODELS.items()
              for q in make_plant(model, **options).parameters]
IDS = [f"{model}-{q.name}" for model, q in PARAMETERS]


@pytest.fixture(scope="module")
def scenarios():
    return {n: load_scenario(n) for n in builtin_names()}


@pytest.fixture(scope="module")
def planner():
    from robust_traj.planning.planner import Planner
    return Planner()


@pytest.mark.parametrize("model, q", PARAMETERS, ids=IDS)
def test_every_parameter_states_a_physical_range_around_its_nominal(model, q):
    """Each parameter has a range with the nominal inside; lower bounds are > 0 but for
    the tip mass (0: no tip mass), so no length, mass, stiffness, inertia, modulus,
    density, gravity or time constant can be degenerate."""
    assert q.minimum <= q.nominal <= q.maximum
    assert q.minimum > 0 or (q.name == "m_p" and q.minimum == 0)
    assert q.maximum < math.inf


@pytest.mark.parametrize("model, q", PARAMETERS, ids=IDS)
@pytest.mark.parametrize("side", ["below", "above"])
def test_a_value_out_of_range_is_refused_naming_field_and_range(scenarios, planner, model,
                                                               q, side):
    """A value just outside the physical range (and the degenerate 1e-9 or 1e12): the
    service's answer is ``bad request: parameter_values[NAME]: must be >= MIN UNIT ...``
    (or ``<= MAX``), with no samples."""
    if q.name == "tau" and model == "joint":
        pytest.skip("the joint scenario plans without lag (no tau)")
    values = ([q.minimum * 0.999 if q.minimum else -1e-3, 1e-9] if side == "below"
              else [q.maximum * 1.001, 1e12])
    for value in values:
        if q.minimum <= value <= q.maximum:
            continue  # 1e-9 is in the tip mass's range, 1e12 is E's maximum
        req = MotionRequest(plant=model, parameter_names=[q.name], parameter_values=[value])
        out = plan_motion(planner, req, scenarios)
        bound = f">= {q.minimum:g}" if side == "below" else f"<= {q.maximum:g}"
        assert not out.success and out.samples is None
        assert out.message.startswith(
            f"bad request: parameter_values[{q.name}]: must be {bound} {q.unit}"), out.message
        assert f"from {q.minimum:g} to {q.maximum:g} {q.unit}" in out.message


@pytest.mark.parametrize("model, q", PARAMETERS, ids=IDS)
def test_the_bounds_themselves_are_accepted(scenarios, model, q):
    """Both ends of a range pass the parameter check of a request (checked, not solved);
    a few (a 1 mm beam, a 10 m thick one) are then refused for the re-simulation's cost
    of their fast modes, naming the duration."""
    if q.name == "tau" and model == "joint":
        pytest.skip("the joint scenario plans without lag (no tau)")
    for value in (q.minimum, q.maximum):
        req = MotionRequest(plant=model, parameter_names=[q.name], parameter_values=[value])
        try:
            r = resolve_request(req, scenarios)
        except InputError as exc:
            assert exc.field == "duration" and "rad/s" in exc.message, exc
        else:
            assert r.parameters[q.name] == value


def test_the_reported_case_a_nanometre_cable(scenarios, planner):
    """The crane with L1 = 1e-9 m (which reached the solver and came back as LinAlgError
    'Array must not contain infs or NaNs'): refused, naming the field and 1 mm."""
    out = plan_motion(planner, MotionRequest(plant="crane", parameter_names=["L1"],
                                             parameter_values=[1.0e-9]), scenarios)
    assert out.message == ("bad request: parameter_values[L1]: must be >= 0.001 m (upper "
                           "cable length; from 0.001 to 1000 m), got 1e-09")


def test_a_plan_at_a_bound_is_predicted_below_it(scenarios, planner):
    """A crane with the shortest cable allowed plans, and its prediction at L1 * 0.8
    (below the physical range, a derived value) is computed, not refused."""
    out = plan_motion(planner, MotionRequest(plant="crane", parameter_names=["L1"],
                                             parameter_values=[1e-3]), scenarios)
    assert out.success, out.message
    assert "L1" in load_scenario("crane").robust  # what the prediction perturbs
    assert math.isfinite(out.perturbed["L1*0.8"]), out.perturbed


def test_a_scenario_file_out_of_range_names_its_key(tmp_path):
    """A scenario file with a parameter out of range: InputError naming
    ``parameters.NAME`` and the range."""
    src = load_scenario("crane")
    text = (f"model: crane\nparameters: {{L1: 0.0001}}\nmove: {{start: 0, goal: 0.3, "
            f"duration: {src.duration}}}\n")
    path = tmp_path / "tiny.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=r"parameters\.L1: must be >= 0\.001 m"):
        load_scenario(str(path))


def test_the_plant_model_refuses_out_of_range_values():
    """``parameter_vector`` (the plant node's and the CLI's check) applies the ranges;
    ``bounded=False`` only the model's domain (> 0)."""
    crane = make_plant("crane")
    with pytest.raises(InputError, match=r"^L1: must be >= 0.001 m"):
        crane.parameter_vector({"L1": 1e-4})
    assert crane.parameter_vector({"L1": 1e-4}, bounded=False)[0] == 1e-4
    with pytest.raises(InputError, match="must be > 0"):
        crane.parameter_vector({"L1": 0.0}, bounded=False)


# extreme values of the other fields: (plant, fields, expected start of the message or
# None: any answer without an exception); each resolves or fails within seconds
EXTREMES = [
    ("crane", {"duration": 1e-6}, "bad request: sample_period"),
    ("crane", {"duration": 1e6}, f"bad request: duration: must be <= {MAX_DURATION:g} s"),
    ("crane", {"duration": 1e-6, "sample_period": 2e-7}, None),
    ("crane", {"method": "zvd", "duration": 1e4},
     f"bad request: duration: must be <= {MAX_DURATION:g} s"),
    ("joint", {"duration": 1e6}, "bad request: duration"),
    ("crane", {"max_input": 1e-9}, "bad request: max_input"),
    ("crane", {"max_speed": 1e-9}, "bad request: max_speed"),
    ("crane", {"sample_period": 1e-9}, "bad request: sample_period"),
    ("crane", {"gamma": 1e15}, None),
    ("crane", {"beta": 1e12}, None),
    ("joint", {"gamma": 1e9}, None),
    ("crane", {"goal_position": 1e9}, None),
    ("crane", {"parameter_names": ["g"], "parameter_values": [0.1]}, None),
    ("beam", {"parameter_names": ["h"], "parameter_values": [1e-4]}, None),
    ("joint", {"parameter_names": ["k"], "parameter_values": [1e-3]}, None),
    ("joint", {"parameter_names": ["J2"], "parameter_values": [1e6]}, None),
    # a 1 mm beam's modes at 5e7 rad/s: its shaped plan's re-simulation would take hours
    ("beam", {"parameter_names": ["L"], "parameter_values": [1e-3], "method": "zvd"},
     "bad request: duration"),
    # the shortest search would start beyond the longest move (it met infs in linprog)
    ("crane", {"shortest": True, "max_input": 1.0, "max_speed": 1e-9},
     "bad request: max_speed: the rigid move takes 3e+08 s"),
    ("crane", {"shortest": True, "max_input": 1e-9}, "bad request: max_input"),
]


@pytest.mark.parametrize("plant, fields, expected", EXTREMES,
                         ids=[f"{p}-{'-'.join(f'{k}={v}' for k, v in f.items())}"
                              for p, f, _ in EXTREMES])
def test_extreme_fields_give_an_answer_not_an_exception(scenarios, planner, plant, fields,
                                                        expected):
    """plan_motion answers (no exception); a refusal or failure has a message and no
    samples, and ``expected`` when given starts the message."""
    out = plan_motion(planner, MotionRequest(plant=plant, **fields), scenarios,
                      time_limit=30)
    assert out.message
    if not out.success:
        assert out.samples is None
    if expected is not None:
        assert not out.success and out.message.startswith(expected), out.message
