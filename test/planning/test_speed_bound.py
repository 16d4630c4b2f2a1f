"""The bound on the actuated speed |x'| <= V (pmp.velocity_barrier, Planner.plan's
``speed_max``, shortest_plan under both bounds): the barrier against its closed form,
the least-effort plan against IPOPT with a hard bound, the refusals, and the shortest
move under |v| and |x'| bounds (feasible at its duration, refused 1 ms shorter by a plan
warm-started from it, slower than without the speed bound)."""
import math

import casadi as ca
import numpy as np
import pytest

from robust_traj.errors import InputError
from robust_traj.models import Crane, Joint
from robust_traj.planning.direct import solve_direct
from robust_traj.planning.guesses import cruise
from robust_traj.planning.planner import Planner
from robust_traj.planning.speed_bound import VELOCITY_TOLERANCE, peak_speed
from robust_traj.planning.pmp import BARRIER_DELTA, velocity_barrier
from robust_traj.planning.shortest_move import PEAK_TOLERANCE, shortest_plan
from robust_traj.simulation.simulate import simulate
from robust_traj.simulation.verify import plan_reference

PARAMS = {"L1": 0.47, "L2": 0.391, "m1": 0.192, "m2": 0.203, "g": 9.81, "tau": 0.002}
GOAL, TF = 0.3, 3.0


def test_barrier_is_the_log_barrier_inside_and_twice_differentiable_everywhere():
    r = ca.SX.sym("r")
    expr = velocity_barrier(r)
    B = ca.Function("B", [r], [expr])
    dB = ca.Function("dB", [r], [ca.gradient(expr, r)])
    d2B = ca.Function("d2B", [r], [ca.hessian(expr, r)[0]])
    # inside the relaxed band: the log barrier -log(1 - r^2) itself, and its derivative
    for x in (0.0, 0.3, 0.9, 0.999):
        assert float(B(x)) == pytest.approx(-math.log(1 - x * x), rel=1e-12, abs=1e-15)
        assert float(dB(x)) == pytest.approx(2 * x / (1 - x * x), rel=1e-9, abs=1e-15)
    # no jump in value, slope or curvature where it turns quadratic (z = delta): across
    # 2h the value and the slope change by no more than their derivatives allow, and the
    # curvature is the same on both sides
    edge = math.sqrt(1 - BARRIER_DELTA)
    h = 1e-10
    assert abs(float(B(edge + h)) - float(B(edge - h))) <= 2.02 * h * float(dB(edge))
    assert abs(float(dB(edge + h)) - float(dB(edge - h))) <= 2.02 * h * float(d2B(edge))
    assert float(d2B(edge - h)) == pytest.approx(float(d2B(edge + h)), rel=1e-3)
    # finite and growing outside |r| < 1, where the log barrier is undefined
    assert math.isfinite(float(B(1.2))) and float(B(1.2)) > float(B(1.0)) > float(B(edge))
    assert float(B(-1.2)) == pytest.approx(float(B(1.2)))


def test_cruise_guess_is_a_rest_to_rest_unit_move_peaking_as_asked():
    s = np.linspace(0.0, 1.0, 20001)
    p, dp, ddp = cruise(s, 1.3)
    assert p[0] == 0.0 and p[-1] == pytest.approx(1.0, abs=1e-12)
    assert dp.max() == pytest.approx(1.3) and dp[0] == dp[-1] == 0.0
    # derivatives against finite differences of the value
    assert np.max(np.abs(np.gradient(p, s) - dp)) < 1e-6
    assert np.max(np.abs(np.gradient(dp, s) - ddp)) < 1e-4


@pytest.mark.parametrize("plant,D,V,A,expect", [
    (Crane(), 0.3, 0.2, None, 1.5),                 # |D| / V
    (Crane(), 0.3, 0.2, 0.5, 0.3 / 0.2 + 0.2 / 0.5),  # bang-coast-bang
    (Crane(), 0.3, 1.0, 0.5, 2 * math.sqrt(0.3 / 0.5)),  # the speed bound not reached
])
def test_min_duration_is_the_rigid_bang_coast_bang_time(plant, D, V, A, expect):
    assert plant.min_duration(D, V, A, plant.parameter_vector()) == pytest.approx(expect)


def test_joint_min_duration_uses_the_mean_angle():
    j = Joint()
    pv = j.parameter_vector()
    assert j.min_duration(1.0, 0.1, 3.0, pv) == pytest.approx(10.0)
    assert j.min_duration(1.0, 10.0, 3.0, pv) == pytest.approx(2 * math.sqrt(2 / 3.0))


def test_bad_and_impossible_speed_bounds_are_refused(planner):
    crane = Crane()
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(InputError) as exc:
            planner.plan(crane, PARAMS, goal=GOAL, duration=TF, speed_max=bad)
        assert exc.value.field == "speed_max"
    # 0.3 m in 3 s needs more than 0.1 m/s (0.3 / 0.099 = 3.03 s for the rigid move)
    with pytest.raises(InputError) as exc:
        planner.plan(crane, PARAMS, goal=GOAL, duration=TF, speed_max=0.099)
    assert exc.value.field == "speed_max" and "3.03 s" in str(exc.value)


def test_a_speed_bound_that_does_not_bind_gives_the_plan_without_it(planner):
    crane = Crane()
    free = planner.plan(crane, PARAMS, goal=GOAL, duration=TF, robust=["L1"])
    loose = planner.plan(crane, PARAMS, goal=GOAL, duration=TF, robust=["L1"],
                         speed_max=1.0)
    assert loose.success and loose.diagnostics.speed_bound_active is False
    assert "does not bind" in loose.message
    assert loose.effort == free.effort
    assert loose.diagnostics.peak_speed == peak_speed(free, crane) < 1.0
    assert free.diagnostics.peak_speed is None  # measured only under a speed bound


@pytest.mark.slow
def test_speed_bounded_plan_matches_ipopt_with_a_hard_bound():
    """The robust crane under 0.15 m/s (binding: the plan without it peaks at 0.189):
    the planner's barrier plan against IPOPT's direct transcription with |x'| <= V
    imposed at every node and midpoint.  The barrier's weight (1e-3) is calibration: the
    effort it adds over the hard bound's is measured here (1e-4 relative, bench/README)."""
    crane = Crane()
    planner = Planner()
    V = 0.15
    plan = planner.plan(crane, PARAMS, goal=GOAL, duration=TF, robust=["L1"], speed_max=V)
    assert plan.success, plan.message
    assert plan.diagnostics.speed_bound_active is True
    assert plan.diagnostics.peak_speed <= V * (1 + VELOCITY_TOLERANCE)
    # the reference re-simulated on the plant (solve_ivp, DOP853 rtol 1e-10, the numpy
    # model; not the solver's state spline): the speed stays within the bound
    # (measured 2.4e-6 below it)
    pvals = crane.parameter_vector(PARAMS)
    sim = simulate(crane, pvals, plan_reference(plan), TF, x0=crane.rest_state(0.0, pvals),
                   dt=1e-4, breakpoints=plan.v_poly.x)
    assert np.max(np.abs(sim.x[:, crane.velocity_index])) <= V * (1 + 1e-5)
    ocp = planner.problem(crane, ("L1",)).ocp
    ref = solve_direct(ocp, crane.parameter_vector(PARAMS), 0.0, GOAL, TF, speed_max=V,
                       n_intervals=300, layer=0.002)
    assert ref.success, ref.message
    assert np.max(np.abs(ref.X[:, crane.velocity_index])) <= V * (1 + 1e-6)
    # the barrier keeps the plan inside: slightly more effort than the hard bound's
    assert plan.effort >= ref.effort * (1 - 1e-5)
    assert plan.effort == pytest.approx(ref.effort, rel=1e-3)
    # and far more than the unbounded plan's: the bound is active
    free = planner.plan(crane, PARAMS, goal=GOAL, duration=TF, robust=["L1"])
    assert peak_speed(free, crane) > 1.2 * V and ref.effort > 2 * free.effort


def test_infeasible_speed_bound_fails_without_a_trajectory(planner):
    """0.3 m in 3 s robust to L1 under 0.14 m/s: the rigid move would allow it (2.14 s)
    but no robust one does (IPOPT with the hard bound reports the problem infeasible;
    bench/README.md): the plan fails, with no arrays that look valid."""
    plan = planner.plan(Crane(), PARAMS, goal=GOAL, duration=TF, robust=["L1"],
                        speed_max=0.14, time_limit=20.0)
    assert not plan.success
    assert "speed bound 0.14 m/s" in plan.message and "more time" in plan.message
    assert plan.t is None and plan.v is None and plan.states is None
    with pytest.raises(Exception):
        plan.at_time(1.0)


def test_speed_estimate_refuses_what_the_rigid_move_cannot_do_and_grows_as_v_falls(planner):
    crane = Crane()
    pv = crane.parameter_vector(PARAMS)
    ends = planner.end_conditions(crane, ("L1",), pv, 0.0, GOAL)
    loose, mid, tight = (ends.min_peak_within_speed(TF, V) for V in (1.0, 0.15, 0.099))
    assert tight == math.inf  # 0.3 m in 3 s at most 0.099 m/s: not even rigidly
    # a loose speed bound leaves the |v| programme's upper value (400 pieces; 200 here)
    assert loose == pytest.approx(ends.min_peak(TF)[1], rel=0.05)
    assert ends.min_peak(TF)[0] <= loose < mid < math.inf


@pytest.mark.slow
def test_shortest_under_both_bounds(planner):
    crane = Crane()
    U, V = 0.5, 0.2
    found = shortest_plan(planner, crane, PARAMS, u_max=U, goal=GOAL, robust=["L1"],
                          speed_max=V)
    assert found.success, found.summary()
    T, plan = found.duration, found.plan
    assert found.summary()["speed_max"] == V
    assert abs(T * 1000 - round(T * 1000)) < 1e-6
    assert plan.success and plan.duration == pytest.approx(T)
    assert planner._peak(plan) <= U * (1 + PEAK_TOLERANCE)
    assert plan.diagnostics.peak_speed <= V * (1 + VELOCITY_TOLERANCE)
    # above the certified floor, the rigid bang-coast-bang time
    assert T > crane.min_duration(GOAL, V, U, crane.parameter_vector(PARAMS))
    # 1 ms shorter was refused by a plan warm-started from a feasible one (the speed
    # estimate is not a certified bound): the last plan there failed
    assert found.refused == pytest.approx(T - 1e-3)
    last = {}
    for t in found.trials:
        last[t[0]] = t
    assert found.refused in last and not last[found.refused][1]
    assert not any(t[1] for d, t in last.items() if d < T)
    # the speed bound costs time: longer than the shortest move under |v| alone
    free = shortest_plan(planner, crane, PARAMS, u_max=U, goal=GOAL, robust=["L1"])
    assert peak_speed(free.plan, crane) > V
    assert T > free.duration
    # 1 % shorter: no plan within both bounds
    short = planner.plan(crane, PARAMS, goal=GOAL, duration=round(0.99 * T, 3),
                         robust=["L1"], u_max=U, speed_max=V, time_limit=10.0,
                         speed_barrier=1.0)
    assert not short.success or planner._peak(short) > U * (1 + PEAK_TOLERANCE)



def test_cli_speed_bound_json_and_refusals(capsys):
    """``plan --speed-max`` (the command's own code, in this process): the JSON reports the
    bound and a re-simulated rest-to-rest move; a bound too low for the move and one on
    ``compare`` without ``--shortest`` exit 2 naming the option; a range plan keeps it."""
    import json

    from robust_traj.apps.cli import main
    assert main(["plan", "crane", "--speed-max", "0.15", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["speed_max"] == 0.15 and out["speed_bound_active"]
    assert out["peak_speed"] <= 0.15 * (1 + VELOCITY_TOLERANCE)
    assert out["residual_sway"] < 1e-6  # re-simulated: still rest-to-rest
    # too slow for the move: exit code 2, named
    assert main(["plan", "crane", "--speed-max", "0.09"]) == 2
    err = capsys.readouterr().err
    assert "speed_max" in err and "3.333 s" in err
    # a range plan within the bound (the unbounded one peaks at 0.18 m/s)
    assert main(["plan", "crane", "--speed-max", "0.17", "--robust-range", "L1=0.2",
                 "--residual-tol", "0.001", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["speed_max"] == 0.17, out["message"]
    assert out["peak_speed"] <= 0.17 * (1 + VELOCITY_TOLERANCE)
    assert main(["compare", "crane", "--speed-max", "0.2"]) == 2
    assert "--shortest" in capsys.readouterr().err


def _shaped_peak_speed(plant, shaper, T, D=GOAL):
    """The peak speed of the ``shaper``-shaped poly5 move in T s, computed here: the
    impulses (the shaper's design on the linearised modes, 1 ms grid) weighting copies of
    the quintic's speed 30 D/Tc (s^2 - 2 s^3 + s^4), Tc = T - the last impulse time."""
    from robust_traj.models.modes import linearised_modes
    from robust_traj.shaping.shapers import design
    A, Ti = design(shaper, linearised_modes(plant, plant.parameter_vector(PARAMS)), 1e-3)
    Tc = T - (Ti[-1] - Ti[0])
    t = np.linspace(0.0, T, 40001)
    speed = np.zeros_like(t)
    for a, ti in zip(A, Ti - Ti[0]):
        s = np.clip((t - ti) / Tc, 0.0, 1.0)
        speed += a * 30 * D / Tc * (s**2 - 2 * s**3 + s**4)
    return float(np.max(np.abs(speed)))


@pytest.mark.parametrize("shaper", ["ZV", "ZVD"])
def test_shortest_shaped_move_under_a_speed_bound(shaper):
    """Under 0.12 m/s with a loose |v| bound the speed decides: at the duration found the
    shaped move's speed (computed independently) is within the bound, 1 ms shorter above
    it, and shaped_plan refuses that duration naming max_speed."""
    from robust_traj.shaping.shaped_plan import shaped_plan
    from robust_traj.studies.shortest_study import shortest_shaped
    crane, V = Crane(), 0.12
    T, plan, n = shortest_shaped(crane, PARAMS, 0.0, GOAL, shaper, "poly5", 5.0,
                                 speed_max=V)
    assert _shaped_peak_speed(crane, shaper, T) <= V * (1 + 1e-6)
    assert _shaped_peak_speed(crane, shaper, round(T - 1e-3, 3)) > V * (1 - 1e-6)
    with pytest.raises(InputError) as exc:
        shaped_plan(crane, PARAMS, 0.0, GOAL, round(T - 1e-3, 3), (shaper, "poly5"), (),
                    1e-3, 5.0, V)
    assert exc.value.field == "max_speed"
    # the unshaped quintic would need 1.875 D / V; the shaper's delay comes on top
    assert T > 1.875 * GOAL / V


@pytest.mark.slow
def test_shortest_comparison_under_both_bounds(planner):
    from robust_traj.studies.shortest_study import shortest_comparison, shortest_markdown
    result = shortest_comparison("crane", 0.5, planner, speed_max=0.2)
    robust, *shaped = result["rows"]
    assert result["speed_max"] == 0.2 and "|x'| <= 0.2 m/s" in shortest_markdown(result)
    for r in shaped:
        assert r["saved_s"] == pytest.approx(r["duration_s"] - robust["duration_s"])
    assert robust["residual"] < 1e-6
    # the speed bound costs the robust move time against |v| alone (2.631 s)
    free = shortest_comparison("crane", 0.5, planner)["rows"][0]["duration_s"]
    assert robust["duration_s"] > free
