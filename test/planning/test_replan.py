"""Re-plans from a moving state (``Planner.plan(start_state=...)``), checked on the spliced
move re-simulated independently of the planner (``splice_support``: solve_ivp on the
numeric right-hand side, the running plan's reference up to t_s, then the re-plan's).

The move of the issue: the crane robust to L1 from 0 to 0.3 m in 3 s; at 1.2 s the goal
becomes 0.5 m, to arrive 2.5 s later.  What must hold:

* the spliced move ends at rest at the new goal, its nominal residual below 1e-5 m;
* with L1 at +-20 % its residual is at most a third of a nominal re-plan's (the same
  running plan, re-planned without carrying or cancelling S);
* the whole motion's sensitivity at the end, by central differences of the spliced move
  in L1, vanishes (relative to its peak during the move), where the nominal re-plan's
  does not;
* the carried S(t_s) is the running plan's own, which finite differences of its first
  part confirm;
* refusals: a switch time outside the plan, a measured state of the wrong size or with
  NaN, a start beyond a bound, a duration too short for the bound (naming the bound
  needed).
"""
import math

import numpy as np
import pytest

from robust_traj.errors import InfeasibleError, InputError
from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import Planner
from robust_traj.planning.shortest_move import shortest_plan
from robust_traj.planning.start_state import StartState

from splice_support import residual, simulate_spliced

T_S, GOAL, TF2 = 1.2, 0.5, 2.5
H = 1e-4  # relative step of the finite differences


@pytest.fixture(scope="module")
def crane():
    sc = load_scenario("crane")
    plant = sc.plant()
    planner = Planner()
    first = planner.plan(plant, sc.parameters, start=0.0, goal=0.3, duration=3.0,
                         robust=("L1",))
    first.require()
    st = StartState.from_plan(plant, first, T_S)
    robust = planner.plan(plant, sc.parameters, goal=GOAL, duration=TF2, robust=("L1",),
                          start_state=st)
    nominal = planner.plan(plant, sc.parameters, goal=GOAL, duration=TF2, start_state=st)
    robust.require()
    nominal.require()
    return sc, plant, planner, first, st, robust, nominal


def scaled(plant, params, name, factors):
    pv = plant.parameter_vector(params)
    j = plant.parameter_names.index(name)
    out = []
    for f in factors:
        p = pv.copy()
        p[j] *= f
        out.append(p)
    return out


def test_the_spliced_move_ends_at_rest_at_the_new_goal(crane):
    sc, plant, _, first, _, robust, _ = crane
    pv = plant.parameter_vector(sc.parameters)
    t, X = simulate_spliced(plant, [pv], first, T_S, robust, sc.residual_window, rtol=1e-9)
    end = T_S + TF2
    at_end = X[0][np.searchsorted(t, end)]
    assert abs(at_end[plant.position_index] - GOAL) < 1e-6
    assert abs(at_end[plant.velocity_index]) < 1e-6
    assert residual(plant, t, X[0], pv, end) < 1e-5


def test_at_20_percent_a_third_of_a_nominal_replan(crane):
    sc, plant, _, first, _, robust, nominal = crane
    Ps = scaled(plant, sc.parameters, "L1", (0.8, 1.2))
    end = T_S + TF2
    worst = {}
    for name, second in (("robust", robust), ("nominal", nominal)):
        t, X = simulate_spliced(plant, Ps, first, T_S, second, sc.residual_window,
                                rtol=1e-9)
        worst[name] = [residual(plant, t, X[k], p, end) for k, p in enumerate(Ps)]
    # measured: robust 1.45 / 0.57 mm, nominal 13.2 / 10.8 mm
    for r, n in zip(worst["robust"], worst["nominal"]):
        assert r <= n / 3, worst


def fd_end_ratio(plant, params, first, second, name):
    """max_i |D_i(tf)| / max_t |D_i(t)| of the spliced move, D its central difference in
    ``name`` (the components the parameter moves)."""
    pv = plant.parameter_vector(params)
    j = plant.parameter_names.index(name)
    Ps = scaled(plant, params, name, (1 + H, 1 - H))
    t, X = simulate_spliced(plant, Ps, first, T_S, second, 0.0)
    D = (X[0] - X[1]) / (2 * H * pv[j])
    peak = np.max(np.abs(D), axis=0)
    moved = peak > 1e-8 * peak.max()
    assert abs(pv[j]) * peak.max() > 1e-3  # not vacuous
    return float(np.max(np.abs(D[-1, moved]) / peak[moved]))


def test_finite_differences_confirm_S_of_the_whole_motion_vanishes(crane):
    sc, plant, _, first, _, robust, nominal = crane
    ratio = fd_end_ratio(plant, sc.parameters, first, robust, "L1")
    other = fd_end_ratio(plant, sc.parameters, first, nominal, "L1")
    assert ratio < 1e-5, ratio
    assert other > 1e-2, other  # the check can fail: a nominal re-plan leaves S(tf)


def fd_at_switch(plant, params, first, name):
    """(D, k, t): the central difference in ``name`` of the running plan's state at T_S
    (``first`` re-simulated up to its switch), its row ``k`` on the grid ``t``."""
    pv = plant.parameter_vector(params)
    j = plant.parameter_names.index(name)
    Ps = scaled(plant, params, name, (1 + H, 1 - H))
    t, X = simulate_spliced(plant, Ps, first, T_S, first, 0.0)  # the first part only
    k = int(np.argmin(np.abs(t - T_S)))
    return (X[0, k] - X[1, k]) / (2 * H * pv[j]), k, t


@pytest.mark.slow
def test_the_carried_sensitivity_is_the_running_plans(crane):
    sc, plant, _, first, st, _, _ = crane
    D, k, t = fd_at_switch(plant, sc.parameters, first, "L1")
    assert abs(t[k] - T_S) < 1e-12
    S = st.sensitivity("L1")
    assert np.max(np.abs(D - S)) < 1e-5 * np.max(np.abs(S)), (D, S)
    pv = plant.parameter_vector(sc.parameters)
    t1, X1 = simulate_spliced(plant, [pv], first, T_S, first, 0.0, rtol=1e-9)
    assert np.max(np.abs(X1[0, k] - st.x)) < 1e-7


@pytest.mark.slow
def test_an_uncarried_sensitivity_is_integrated_along_the_plan(crane):
    """m2 was not planned: its S(t_s) is integrated, and matches finite differences."""
    sc, plant, _, first, st, _, _ = crane
    D, _, _ = fd_at_switch(plant, sc.parameters, first, "m2")
    S = st.sensitivity("m2")
    assert np.max(np.abs(D - S)) < 1e-5 * np.max(np.abs(S))


def test_the_replan_starts_where_the_running_trajectory_is(crane):
    from robust_traj.trajectory.sampling import sample_plan

    _, plant, _, first, _, robust, _ = crane
    old = sample_plan(plant, first, 0.01)
    new = sample_plan(plant, robust, 0.01)
    k = int(round(T_S / 0.01))
    assert abs(old.positions[k] - new.positions[0]) < 1e-6
    assert abs(old.velocities[k] - new.velocities[0]) < 1e-6
    assert abs(new.positions[-1] - GOAL) < 1e-9 and abs(new.velocities[-1]) < 1e-9


def test_a_measured_state_starts_with_zero_sensitivity(crane):
    sc, plant, planner, first, st, _, _ = crane
    measured = StartState.measured(plant, plant.state_names, st.x)
    plan = planner.plan(plant, sc.parameters, goal=GOAL, duration=TF2, robust=("L1",),
                        start_state=measured)
    plan.require()
    _, X0 = plan.augmented_at(0.0)
    assert np.all(X0[plant.n_states:] == 0.0)
    assert np.allclose(X0[:plant.n_states], st.x, atol=1e-12)


@pytest.mark.parametrize("option", ["u_max", "smooth",
                                    pytest.param("speed_max", marks=pytest.mark.slow),
                                    pytest.param("beta", marks=pytest.mark.slow)])
def test_replans_take_the_rest_to_rest_options(crane, option):
    sc, plant, planner, first, st, _, _ = crane
    kw = {"u_max": dict(u_max=0.7), "smooth": dict(smooth=True),
          "speed_max": dict(speed_max=0.25), "beta": dict(beta=1e-3)}[option]
    plan = planner.plan(plant, sc.parameters, goal=GOAL, duration=TF2, robust=("L1",),
                        start_state=st, **kw)
    assert plan.success, plan.message
    pv = plant.parameter_vector(sc.parameters)
    t, X = simulate_spliced(plant, [pv], first, T_S, plan, sc.residual_window, rtol=1e-9)
    assert residual(plant, t, X[0], pv, T_S + TF2) < 1e-5
    if option == "u_max":
        assert plan.diagnostics.bound_active and plan.v_max <= 0.7 * (1 + 1e-3)
    if option == "smooth":  # the reference is continuous at the switch
        assert abs(float(plan.v_poly(0.0)) - float(first.v_poly(T_S))) < 1e-6
    if option == "speed_max":
        assert plan.diagnostics.peak_speed <= 0.25 * (1 + 1e-5)


def test_refusals(crane):
    sc, plant, planner, first, st, _, _ = crane
    with pytest.raises(InputError, match="outside the running plan"):
        StartState.from_plan(plant, first, 3.5)
    with pytest.raises(InputError, match="outside the running plan"):
        StartState.from_plan(plant, first, -0.1)
    with pytest.raises(InputError, match="missing"):
        StartState.measured(plant, plant.state_names[:-1], st.x[:-1])
    with pytest.raises(InputError, match="unknown state"):
        StartState.measured(plant, list(plant.state_names[:-1]) + ["q"], st.x)
    with pytest.raises(InputError):
        StartState.measured(plant, plant.state_names, [math.nan] + list(st.x[1:]))
    a0 = st.x[plant.input_index]
    with pytest.raises(InfeasibleError, match="already violates"):
        planner.plan(plant, sc.parameters, goal=GOAL, duration=TF2, start_state=st,
                     u_max=0.5 * a0)
    with pytest.raises(InfeasibleError, match="already violates"):
        planner.plan(plant, sc.parameters, goal=GOAL, duration=TF2, start_state=st,
                     speed_max=0.5 * st.x[plant.velocity_index])
    with pytest.raises(InfeasibleError, match="at least") as exc:
        planner.plan(plant, sc.parameters, goal=GOAL, duration=0.5, start_state=st,
                     robust=("L1",), u_max=1.01 * a0)
    assert "from the start state" in str(exc.value)


def test_the_shortest_replan_is_proven_to_the_millisecond(crane):
    sc, plant, planner, first, st, _, _ = crane
    found = shortest_plan(planner, plant, sc.parameters, u_max=0.5, goal=GOAL,
                          robust=("L1",), start_state=st)
    assert found.plan is not None and found.plan.success
    assert abs(found.refused - (found.duration - 1e-3)) < 1e-9
    pv = plant.parameter_vector(sc.parameters)
    t, X = simulate_spliced(plant, [pv], first, T_S, found.plan, sc.residual_window,
                            rtol=1e-9)
    assert residual(plant, t, X[0], pv, T_S + found.duration) < 1e-5


@pytest.mark.slow
@pytest.mark.parametrize("name", ["beam", "joint"])
def test_the_beam_and_the_joint_replan_robustly(name):
    """The scenario's robust move, re-planned at 40 % of it to a goal half as far again,
    in its duration again: ends at rest (residual below 1e-5 of the sway's unit at
    nominal), and with the uncertain parameter at +-20 % leaves at most a third of a
    nominal re-plan's residual."""
    sc = load_scenario(name)
    plant = sc.plant()
    planner = Planner()
    tf = sc.duration_for(sc.robust)
    first = planner.plan(plant, sc.parameters, start=sc.start, goal=sc.goal, duration=tf,
                         robust=sc.robust)
    first.require()
    t_s, goal, tf2 = 0.4 * tf, sc.goal + 0.5 * (sc.goal - sc.start), tf
    st = StartState.from_plan(plant, first, t_s)
    plans = {k: planner.plan(plant, sc.parameters, goal=goal, duration=tf2, robust=robust,
                             start_state=st)
             for k, robust in (("robust", sc.robust), ("nominal", ()))}
    for plan in plans.values():
        assert plan.success, plan.message
    pv = plant.parameter_vector(sc.parameters)
    (uncertain,) = sc.robust
    Ps = [pv] + scaled(plant, sc.parameters, uncertain, (0.8, 1.2))
    out = {}
    for k, plan in plans.items():
        t, X = simulate_spliced(plant, Ps, first, t_s, plan, sc.residual_window, rtol=1e-9)
        out[k] = [residual(plant, t, X[i], p, t_s + tf2) for i, p in enumerate(Ps)]
        end = X[0][np.searchsorted(t, t_s + tf2)]
        assert abs(end[plant.position_index] - goal) < 1e-6
    assert out["robust"][0] < 1e-5, out
    for r, n in zip(out["robust"][1:], out["nominal"][1:]):
        assert r <= n / 3, out
