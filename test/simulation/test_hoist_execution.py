"""The plant simulator executing a two-joint trajectory (the hoist: cart and hoist): both
references rebuilt and followed by the fixed-step RK4 plant of two inputs, the checks per
joint, and the execution against the compiled DOP853 re-simulation of the same points."""
from __future__ import annotations

import numpy as np
import pytest

from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import Planner
from robust_traj.simulation.plant_simulator import PlantSimulator, execute
from robust_traj.simulation.simulate import simulate_compiled
from robust_traj.measures.sway import sway_figures
from robust_traj.trajectory.checks import scenario_limits
from robust_traj.trajectory.rebuild import JointsReference
from robust_traj.trajectory.refusals import (INCONSISTENT, INVALID, LIMIT, NOT_AT_REST,
                                             NOT_JOINING, START_MISMATCH, Refusal)
from robust_traj.trajectory.sampling import TrajectorySamples, sample_plan

SC = load_scenario("hoist")
PLANT = SC.plant()
PVALS = PLANT.parameter_vector(SC.parameters)


@pytest.fixture(scope="module")
def samples():
    plan = Planner().plan(PLANT, SC.parameters, start=SC.start, goal=SC.goal,
                          duration=SC.duration, robust=("L2",), gamma=SC.gamma,
                          input_weights=SC.input_weights)
    assert plan.success, plan.message
    return sample_plan(PLANT, plan, 0.01)


def _simulator():
    return PlantSimulator(PLANT, PVALS, SC.residual_window, initial_position=SC.start,
                          limits=scenario_limits(SC))


def test_rk4_execution_matches_dop853_of_the_same_points(samples):
    """RK4 (1 ms segments, 5 steps each) and fixed DOP853 steps (0.25 ms, the points'
    times as breakpoints) through the same rebuilt references agree to 1e-7 m in the
    transient peak (0.0363 m; measured 2.2e-8, RK4's error at h rho = 0.1) and in the
    residual (both below 1e-6 m), and the execution ends at rest at each joint's goal."""
    done = execute(PLANT, PVALS, samples, SC.residual_window)
    ref = JointsReference(samples)
    sim = simulate_compiled(PLANT, PVALS, ref, ref.end, ref.end + SC.residual_window,
                            PLANT.rest_state(SC.start), 2.5e-4, ref.t)
    f2 = sway_figures(sim.t, PLANT.sway_numeric(sim.x.T, "physical", PVALS), ref.end,
                      SC.residual_window)
    f1 = done.figures["physical"]
    assert abs(f1.transient_peak - f2.transient_peak) < 1e-7
    assert abs(f1.residual_peak - f2.residual_peak) < 1e-7
    assert f1.residual_peak < 1e-6
    x = done.end_state
    assert abs(x[4] - 0.3) < 1e-6 and abs(x[7] - 0.47) < 1e-6
    assert abs(x[5]) < 1e-6 and abs(x[8]) < 1e-6


def test_the_simulator_tracks_both_joints(samples):
    """Submitted from rest at the scenario's start: ``position`` and ``next_start`` are
    (cart, cable) arrays; after the move both joints stand at their goals."""
    sim = _simulator()
    assert np.array_equal(sim.position, [0.0, 0.8])
    assert sim.submit(samples, "p") == "started"
    assert np.allclose(sim.next_start, [0.3, 0.47])
    done = sim.finish_move()
    assert np.allclose(sim.position, [0.3, 0.47], atol=1e-6)
    assert done.plan_id == "p"


def _changed(samples, what, row, joint, value):
    arrays = {n: np.array(getattr(samples, n), float)
              for n in ("positions", "velocities", "accelerations")}
    arrays[what][row, joint] = value
    return TrajectorySamples(samples.t, **arrays)


def test_each_joint_is_checked_and_named(samples):
    """A start away from the cable's length, a cable that ends moving, a cable point that
    contradicts its neighbours, and a cart beyond a travel limit of 0.2 m are refused naming the
    joint; one joint's points for a two-joint plant are INVALID; a replacement is
    NOT_JOINING (not served for two joints)."""
    cases = [
        (_changed(samples, "positions", 0, 1, 0.7), START_MISMATCH, "joint hoist: starts at"),
        (_changed(samples, "velocities", -1, 1, 0.01), NOT_AT_REST, "joint hoist: does not"),
        (_changed(samples, "positions", 150, 1, 0.9), INCONSISTENT, "joint hoist: "),
        (samples, LIMIT, "joint cart: position 0.2"),
        (samples.joint(0), INVALID, "has 1 joint(s), the hoist 2"),
    ]
    for bad, code, text in cases:
        sim = _simulator()
        if code == LIMIT:
            sim = PlantSimulator(PLANT, PVALS, 3.0, initial_position=(0.0, 0.8),
                                 limits=scenario_limits(SC, position_max=0.2))
        with pytest.raises(Refusal) as err:
            sim.submit(bad)
        assert err.value.code == code and text in err.value.message, err.value.message
    sim = _simulator()
    sim.submit(samples)
    with pytest.raises(Refusal) as err:
        sim.replace(samples, 1.0)
    assert err.value.code == NOT_JOINING and "2 joints" in err.value.message


def test_the_cable_joint_has_limits_of_its_own(samples):
    """The scenario's ``joint_limits`` (the cable 0.2..1.2 m, 0.6 m/s, 2 m/s^2): a plan that
    keeps within them runs; the same move with the cable's limit at 0.5 m (its start is
    0.8 m) is refused LIMIT naming the hoist joint, and the plant does not move."""
    assert dict(scenario_limits(SC).joints)["hoist"].position_max == 1.2
    assert _simulator().submit(samples) == "started"
    low = {"hoist": dict(SC.joint_limits["hoist"], position_max=0.5)}
    tight = scenario_limits(type(SC)(**{**SC.__dict__, "joint_limits": low}))
    sim = PlantSimulator(PLANT, PVALS, 3.0, initial_position=(0.0, 0.8), limits=tight)
    with pytest.raises(Refusal) as err:
        sim.submit(samples)
    assert err.value.code == LIMIT and "joint hoist: position 0.8" in err.value.message, \
        err.value.message
    assert np.array_equal(sim.position, [0.0, 0.8])


def test_joint_limits_of_an_unknown_joint_are_refused(tmp_path):
    from robust_traj.errors import InputError
    from robust_traj.models.scenarios import SCENARIO_DIR
    text = (SCENARIO_DIR / "hoist.yaml").read_text().replace("  hoist: {position_min",
                                                             "  winch: {position_min")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_scenario(str(path))
    assert "joint_limits" in err.value.field and "winch" in err.value.message
