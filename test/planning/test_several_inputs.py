"""The planner with several inputs, against plans known independently: two cranes side by
side (``pair_plant.Pair``) have a separable cost, so their joint plan must be the two
single-input plans, each found by the single-input planner alone."""
from __future__ import annotations

import numpy as np
import pytest

from robust_traj.errors import InfeasibleError, InputError
from robust_traj.models import Crane
from robust_traj.planning.planner import Planner

from pair_plant import Pair

T = np.linspace(0.0, 3.0, 601)


@pytest.fixture(scope="module")
def planner():
    return Planner()


@pytest.fixture(scope="module")
def pair():
    return Pair(Crane(), Crane())


def test_the_joint_plan_of_two_independent_cranes_is_their_two_single_plans(planner, pair):
    """Crane a robust to its L1 moves 0.3 m, crane b (L1 = 0.6 m, nominal) moves -0.3 m,
    with the effort weight 2 on b: the pair's effort is a's + 2 b's and each reference is
    the single-input plan's, to 1e-8 of its peak."""
    joint = planner.plan(pair, {"L1_b": 0.6}, start=(0.0, 0.1), goal=(0.3, -0.2),
                         duration=3.0, robust=["L1"], input_weights=(2.0,))
    a = planner.plan(Crane(), start=0.0, goal=0.3, duration=3.0, robust=["L1"])
    b = planner.plan(Crane(), {"L1": 0.6}, start=0.1, goal=-0.2, duration=3.0)
    assert joint.success and a.success and b.success
    assert joint.effort == pytest.approx(a.effort + 2.0 * b.effort, rel=1e-8)
    V = joint.v_poly(T)
    assert V.shape == (len(T), 2)
    for k, single in enumerate((a, b)):
        ref = single.v_poly(T)
        assert np.max(np.abs(V[:, k] - ref)) < 1e-8 * np.max(np.abs(ref))
    assert joint.summary()["goal"] == [0.3, -0.2]
    assert joint.options["input_weights"] == (2.0,)


def test_a_bounded_joint_plan_with_the_sway_term_is_the_two_bounded_single_plans(
        planner, pair):
    """beta = 5 on crane a's sway and a bound per input (0.2 on a, 0.22 on b), both
    binding: the pair's references are the bounded single-input plans' (a with its sway
    term, b nominal), each within its bound."""
    joint = planner.plan(pair, start=(0.0, 0.0), goal=(0.3, 0.4), duration=3.0, beta=5.0,
                         u_max=(0.2, 0.22))
    a = planner.plan(Crane(), start=0.0, goal=0.3, duration=3.0, beta=5.0, u_max=0.2)
    b = planner.plan(Crane(), start=0.0, goal=0.4, duration=3.0, u_max=0.22)
    assert joint.success and a.success and b.success, (joint.message, a.message, b.message)
    assert joint.diagnostics.bound_active and a.diagnostics.bound_active \
        and b.diagnostics.bound_active
    assert joint.cost == pytest.approx(a.cost + b.cost, rel=1e-6)
    V = joint.v_poly(T)
    for k, (single, bound) in enumerate(((a, 0.2), (b, 0.22))):
        ref = single.v_poly(T)
        assert np.max(np.abs(V[:, k] - ref)) < 1e-5 * bound
        assert np.max(np.abs(V[:, k])) <= bound * (1 + 1e-6)


@pytest.mark.parametrize("kwargs, field", [
    (dict(goal=0.3), "goal"),
    (dict(goal=(0.3, 0.1, 0.2)), "goal"),
    (dict(start=(0.0, "x")), "start[1]"),
    (dict(u_max=(0.5, 0.5, 0.5)), "u_max"),
    (dict(u_max=(0.5, -1.0)), "u_max[1]"),
    (dict(input_weights=(1.0, 2.0)), "input_weights"),
    (dict(input_weights=(0.0,)), "input_weights[0]"),
    (dict(smooth=True), "smooth"),
    (dict(speed_max=0.5), "speed_max"),
])
def test_a_request_of_the_wrong_shape_is_refused_naming_its_field(planner, pair, kwargs,
                                                                  field):
    args = dict(start=(0.0, 0.0), goal=(0.3, 0.2), duration=3.0)
    args.update(kwargs)
    with pytest.raises(InputError) as err:
        planner.plan(pair, **args)
    assert err.value.field == field


def test_a_bound_below_an_inputs_rigid_bound_is_infeasible_and_names_it(planner, pair):
    """Crane b moves 0.4 m in 3 s: 4 D / tf^2 = 0.178 m/s^2 is needed of its input."""
    with pytest.raises(InfeasibleError) as err:
        planner.plan(pair, start=(0.0, 0.0), goal=(0.3, 0.4), duration=3.0,
                     u_max=(0.5, 0.17))
    assert err.value.field == "u_max"
    assert "b's acceleration reference" in str(err.value) and "0.1778" in str(err.value)


def test_a_single_input_plant_takes_no_input_weights(planner):
    with pytest.raises(InputError) as err:
        planner.plan(Crane(), goal=0.3, duration=3.0, input_weights=(2.0,))
    assert err.value.field == "input_weights"
