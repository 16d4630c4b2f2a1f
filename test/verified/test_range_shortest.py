"""The shortest range plan (``verified.range_shortest``): the duration found is feasible
when re-simulated independently, 1 ms shorter is refused by an infeasible QP that an
independent LP confirms, and the answer does not depend on how long the solves take."""
import json
import time

import numpy as np
import pytest

from range_support import CRANE, independent_residuals
from robust_traj.errors import InputError
from robust_traj.planning.planner import Planner
from robust_traj.planning.range_qp import RangeQP
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest
from robust_traj.status import INFEASIBLE, SUCCESS, TIME_LIMIT
from robust_traj.verified.range_planner import plan_over_range, range_grid, range_problem
from robust_traj.verified.range_shortest import BY_QP, shortest_over_range

TOL, REL, U = 1e-3, 0.2, 0.5   # 1 mm over L1 +-20 % within |v| <= 0.5 m/s^2
SLACK = 1e-3


def search(**kw):
    return shortest_over_range(CRANE.plant(), CRANE.parameters, {"L1": REL}, TOL,
                               start=CRANE.start, goal=CRANE.goal,
                               window=CRANE.residual_window, **{"u_max": U, **kw})


@pytest.fixture(scope="module")
def shortest():
    out = search()
    assert out.success and out.status == SUCCESS, out.message
    return out


def test_the_duration_found_meets_the_tolerance_re_simulated(shortest):
    """2.740 s (measured): on 81 values of L1 over the range (the planner's 41 and every
    midpoint), re-simulated by solve_ivp, the residual stays within 1 mm, and the
    reference stays within the bound everywhere."""
    plan = shortest.plan
    assert shortest.duration == pytest.approx(2.740, abs=1e-9)
    assert plan.duration == shortest.duration
    res = independent_residuals(plan.reference, plan.duration, plan.v_poly.x,
                                np.linspace(1 - REL, 1 + REL, 81))
    assert res.max() <= TOL * (1 + SLACK), res.max()
    t = np.linspace(0.0, plan.duration, 200001)
    assert np.max(np.abs(plan.reference(t))) <= U * (1 + 1e-9)


def test_one_ms_shorter_is_refused_and_an_independent_lp_agrees(shortest):
    """2.739 s: the range plan there is INFEASIBLE (its QP); HiGHS finds no point meeting
    every row of every grid plant (not only the QP's) with the end conditions and the
    bound, without the nonlinear corrections and with them."""
    assert shortest.refused == pytest.approx(shortest.duration - 1e-3, abs=1e-9)
    assert shortest.refused_by == BY_QP
    out = plan_over_range(CRANE.plant(), CRANE.parameters, {"L1": REL}, TOL,
                          start=CRANE.start, goal=CRANE.goal, duration=shortest.refused,
                          window=CRANE.residual_window, u_max=U, bound_check=False)
    assert out.status == INFEASIBLE and not out.success and out.plan is None, out.message
    prob = range_problem(CRANE.plant(), CRANE.parameters, ("L1",), range_grid((REL,)),
                         start=CRANE.start, goal=CRANE.goal, duration=shortest.refused,
                         window=CRANE.residual_window, sway="physical", u_max=U)
    tols = np.full(prob.lin.K, 0.99 * TOL)
    every = np.ones(prob.qp.c.shape, bool)
    assert not prob.qp.feasible_point(every, np.zeros((prob.lin.K, prob.lin.n)), tols)
    # the found duration's plan, with its own corrections, is a feasible point there
    found = range_problem(CRANE.plant(), CRANE.parameters, ("L1",), range_grid((REL,)),
                          start=CRANE.start, goal=CRANE.goal, duration=shortest.duration,
                          window=CRANE.residual_window, sway="physical", u_max=U)
    sol = found.qp.solve(tols)
    assert sol.status == "solved"
    assert found.qp.feasible_point(every, sol.delta, tols * (1 + 2e-3))


def test_the_answer_does_not_depend_on_how_long_the_solves_take(monkeypatch, shortest):
    """Every QP exchange held up by 30 ms (a loaded machine): the same duration, refused
    duration and effort."""
    solve = RangeQP.solve

    def slow(self, *args, **kw):
        time.sleep(0.03)
        return solve(self, *args, **kw)

    monkeypatch.setattr(RangeQP, "solve", slow)
    out = search()
    assert (out.duration, out.refused, out.refused_by) == \
        (shortest.duration, shortest.refused, shortest.refused_by)
    assert out.range_plan.effort == shortest.range_plan.effort


def test_a_speed_bound_holds_everywhere():
    """Within |x'| <= 0.2 m/s as well: 2.742 s (measured), the planning model's peak speed
    within the bound on the sampled trajectory, 1 ms shorter refused by the QP."""
    from robust_traj.trajectory.sampling import sample_plan
    out = search(speed_max=0.2)
    assert out.success, out.message
    assert out.duration == pytest.approx(2.742, abs=1e-9) and out.refused_by == BY_QP
    s = sample_plan(CRANE.plant(), out.plan, 1e-3)
    assert np.max(np.abs(s.velocities)) <= 0.2 * (1 + 1e-9)


def test_running_out_of_time_is_unknown_not_refused():
    out = search(time_limit=0.05)
    assert out.status == TIME_LIMIT and not out.success and out.plan is None
    assert "unknown" in out.message and "refused:" not in out.message


@pytest.mark.parametrize("kw, field", [(dict(u_max=None), "u_max"),
                                       (dict(u_max=-1.0), "u_max"),
                                       (dict(speed_max=0.0), "speed_max"),
                                       (dict(time_limit=0.0), "time_limit")])
def test_bad_input_names_the_field(kw, field):
    with pytest.raises(InputError) as err:
        search(**kw)
    assert err.value.field == field


def test_the_command_line_and_the_service(capsys):
    """``plan --robust-range L1=0.2 --residual-tol 0.001 --u-max 0.5 --shortest --json``,
    the service's ``shortest`` with the range fields and ``rt.plan`` give the same
    duration."""
    from robust_traj.apps.cli import main
    assert main(["plan", "crane", "--robust-range", f"L1={REL}", "--residual-tol",
                 str(TOL), "--u-max", str(U), "--shortest", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["duration_s"] == pytest.approx(2.740, abs=1e-9)
    assert out["shortest"]["refused_s"] == pytest.approx(2.739, abs=1e-9)
    assert out["shortest"]["refused_by"] == BY_QP and out["range"]["worst_residual"] <= TOL
    req = MotionRequest("crane", range_parameters=["L1"], range_half_widths=[REL],
                        residual_tolerance=TOL, shortest=True, max_input=U)
    ans = plan_motion(Planner(), req, {"crane": CRANE})
    assert ans.success, ans.message
    assert ans.resolved.duration == pytest.approx(2.740, abs=1e-9)
    assert "shortest (within 0.5 m/s^2) range (L1 +-20 %)" in ans.message
    assert "2.739 s refused" in ans.message
    import robust_traj as rt
    lib = rt.plan("crane", robust_range={"L1": REL}, residual_tol=TOL, shortest=True,
                  u_max=U)
    assert lib.success and lib.duration == pytest.approx(2.740, abs=1e-9), lib.message
    bad = plan_motion(Planner(), MotionRequest(
        "crane", range_parameters=["L1"], range_half_widths=[REL], residual_tolerance=TOL,
        shortest=True), {"crane": CRANE})
    assert not bad.success and bad.message.startswith("bad request: max_input:")
