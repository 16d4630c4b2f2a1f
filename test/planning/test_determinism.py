"""No wall clock decides a result: a plan or search that runs out of its time limit is
"unknown" (status TIME_LIMIT), never a refusal, and the shortest search answers the
same whatever the load or the state of the compile cache."""
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from robust_traj.errors import InputError
from robust_traj.models.crane import Crane
from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import Planner
from robust_traj.status import NOT_CONVERGED, SUCCESS, TIME_LIMIT
from robust_traj.planning.shortest_move import BY_WORK, TRIAL_LIMITS, TRIAL_TOL, shortest_plan
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest
from test_range import plan_range

ROOT = Path(__file__).resolve().parents[2]
CRANE = load_scenario("crane")
MOVE = dict(start=CRANE.start, goal=CRANE.goal, robust=("L1",), u_max=0.5)
SCENARIOS = {"crane": CRANE}


class DelayedPlanner(Planner):
    """A real Planner (compiled in the foreground) whose plan number ``which`` (from 0)
    starts its solve ``delay`` s late, after its deadline was set: a plan held up by a
    busy machine."""

    def __init__(self, which, delay):
        super().__init__(background=False)
        self.which, self.delay, self.calls = which, delay, 0

    def _solve(self, job, u_max):
        n, self.calls = self.calls, self.calls + 1
        if n == self.which:
            time.sleep(self.delay)
        return super()._solve(job, u_max)


def _search(planner, **kw):
    return shortest_plan(planner, CRANE.plant(), dict(CRANE.parameters), **MOVE, **kw)


@pytest.fixture(scope="module")
def undisturbed():
    found = _search(Planner(background=False))
    assert found.success and found.status == SUCCESS, found.summary()
    return found


def test_a_held_up_trial_is_not_a_refusal(undisturbed):
    """The search's second plan (the first warm trial, feasible in an undisturbed search)
    is held up 3.5 s, longer than the 3 s wall-clock limit each plan of the search used
    to have (a time-out then counted as a refusal, and the crane's answer moved from
    2.631 s to up to 2.983 s under load): the answer, the refused duration and the
    trials are those of the undisturbed search, and the held-up duration is feasible."""
    held = DelayedPlanner(which=1, delay=3.5)
    found = _search(held)
    assert held.calls > 1
    T = undisturbed.trials[1][0]
    assert found.duration == undisturbed.duration and found.refused == undisturbed.refused
    assert [t[:2] for t in found.trials] == [t[:2] for t in undisturbed.trials]
    assert all(t[1] and t[6] == "feasible" for t in found.trials if t[0] == T)
    assert found.status == SUCCESS and found.refused_by == undisturbed.refused_by


def test_the_crane_refusal_is_proven_and_says_how(undisturbed):
    """1 ms below the crane's 2.631 s the trial warm-started from the plan there fails
    within the work limits (Newton's method stalls): ``refused_by`` and the message say
    so; every plan of the search ran on the compiled solver."""
    s = undisturbed.summary()
    assert s["duration_s"] == pytest.approx(2.631) and s["refused_s"] == pytest.approx(2.630)
    assert s["refused_by"] == BY_WORK and s["solver"] == "compiled"
    assert s["message"].startswith("2.63 s refused: no convergence within the work limits")
    last = [t for t in s["trials"] if t["duration_s"] == s["refused_s"]][-1]
    assert not last["feasible"] and last["outcome"] == BY_WORK
    assert all(t["outcome"] != TIME_LIMIT for t in s["trials"])


def test_a_search_that_runs_out_of_time_is_unknown_not_refused():
    """With a ``time_limit`` on the whole search, a plan held up past it ends the search
    with status TIME_LIMIT and no plan: the duration it was solving is not refused, and
    the message says the shortest duration is unknown."""
    held = DelayedPlanner(which=1, delay=2.5)
    found = _search(held, time_limit=2.0)
    assert found.status == TIME_LIMIT and not found.success and found.plan is None
    T, ok, _, _, _, _, outcome = found.trials[-1]
    assert outcome == TIME_LIMIT and not ok
    assert found.refused < T  # the timed-out duration is not counted as refused
    assert "unknown" in found.message and found.message.startswith("time limit of 2 s")
    assert found.summary()["status"] == "TIME_LIMIT"
    with pytest.raises(InputError):
        _search(held, time_limit=0.0)


def test_plan_with_a_tiny_time_limit_reports_the_time_limit(planner):
    """Planner.plan out of time answers status TIME_LIMIT, "unknown whether a plan
    exists", with no trajectory; a bounded request whose unbounded-first attempt ran out
    ends there (it does not go on to another plan); a failure within the work limits is
    NOT_CONVERGED."""
    c = Crane()
    kw = dict(duration=3.0, start=0.0, goal=0.3, robust=("L1",))
    late = planner.plan(c, **kw, time_limit=1e-6)
    assert late.status == TIME_LIMIT and not late.success and late.t is None
    assert late.message.startswith("time limit of 1e-06 s reached: unknown whether a "
                                   "plan exists"), late.message
    assert late.summary()["status"] == TIME_LIMIT
    bounded = planner.plan(c, **kw, u_max=1.0, time_limit=1e-6)
    assert bounded.diagnostics.unbounded_first and bounded.status == TIME_LIMIT
    assert bounded.diagnostics.bound_active is None and bounded.t is None
    stuck = planner.plan(c, **kw, max_iter=1)
    assert stuck.status == NOT_CONVERGED and stuck.message.startswith("the TPBVP solve")
    ok = planner.plan(c, **kw, time_limit=None)
    assert ok.success and ok.status == SUCCESS


def test_interpreted_and_compiled_solvers_give_the_same_plan(planner):
    """While gcc compiles a new problem structure the interpreted functions answer: a
    trial plan of the nominal crane's search (cold, 5 % above its estimate; the robust
    crane's too, 10 s interpreted) is the same, bit for bit, on both (the search still
    waits for the compiled one: a switch mid-search would drop the Newton factors a warm
    start reuses)."""
    kw = dict(MOVE, robust=(), duration=2.073, bound_check=False, tol=TRIAL_TOL,
              **TRIAL_LIMITS)
    a = planner.plan(CRANE.plant(), dict(CRANE.parameters), **kw)
    b = Planner(compile=False).plan(CRANE.plant(), dict(CRANE.parameters), **kw)
    assert a.success and b.success
    assert np.array_equal(a.solution[0], b.solution[0])
    assert np.array_equal(a.solution[1], b.solution[1])


def test_service_shortest_out_of_time_is_a_time_limit(planner):
    """The service's shortest request out of its time limit answers TIME_LIMIT with a
    message saying the result is unknown, not that no plan exists."""
    out = plan_motion(planner, MotionRequest("crane", max_input=0.5, shortest=True),
                      SCENARIOS, time_limit=1e-3)
    assert not out.success and out.status == TIME_LIMIT and out.samples is None
    assert out.message.startswith("time limit of 0.001 s reached: unknown whether a plan "
                                  "exists"), out.message
    assert "no plan within max_input" not in out.message
    bad = plan_motion(planner, MotionRequest("crane", max_input=-1.0), SCENARIOS)
    assert bad.status == "INVALID_REQUEST"


def test_service_says_a_plan_is_smooth(planner):
    """A smooth plan's service message says it is smooth."""
    out = plan_motion(planner, MotionRequest("crane", smooth=True), SCENARIOS)
    assert out.success and out.status == SUCCESS, out.message
    assert out.message.startswith("crane: smooth nominal plan of 0 -> 0.3"), out.message


def test_range_plan_out_of_time_is_unknown():
    """A range plan whose time limit is spent before its first round: status TIME_LIMIT, "unknown
    whether one exists", not that the tolerance cannot be met."""
    out = plan_range(time_limit=1e-9)
    assert not out.success and out.status == TIME_LIMIT
    assert "unknown whether one exists" in out.message
    assert out.summary()["status"] == TIME_LIMIT


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "robust_traj.apps.cli", *args],
                          capture_output=True, text=True, timeout=900, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=str(ROOT), **(env or {})))


def test_cli_line_names_a_smooth_plan_with_single_spaces():
    """The CLI's plan line: "crane: smooth robust to L1 plan, 3 s (converged)"."""
    proc = _cli("plan", "crane", "--smooth")
    assert proc.returncode == 0, proc.stderr
    assert "crane: smooth robust to L1 plan, 3 s (converged" in proc.stdout, proc.stdout
    assert "  (" not in proc.stdout


@pytest.mark.slow
def test_cli_shortest_with_an_empty_cache_on_a_loaded_machine():
    """``plan crane --robust L1 --u-max 0.5 --shortest`` right after installing (an empty
    compile cache) while two busy processes load both cores answers 2.631 s, as on a
    quiet machine with a warm cache, and its JSON says how 2.630 s was refused."""
    args = ("plan", "crane", "--robust", "L1", "--u-max", "0.5", "--shortest", "--json")
    with tempfile.TemporaryDirectory() as cache:
        busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                for _ in range(2)]
        try:
            cold = _cli(*args, env={"ROBUST_TRAJ_CACHE": cache})
        finally:
            for p in busy:
                p.kill()
                p.wait()
        assert cold.returncode == 0, cold.stderr
        warm = _cli(*args, env={"ROBUST_TRAJ_CACHE": cache})
        assert warm.returncode == 0, warm.stderr
    for proc in (cold, warm):
        sh = json.loads(proc.stdout)["shortest"]
        assert sh["duration_s"] == pytest.approx(2.631) and sh["status"] == "SUCCESS"
        assert sh["refused_s"] == pytest.approx(2.630) and sh["refused_by"] == BY_WORK
        assert sh["solver"] == "compiled"
        assert sh["message"].startswith("2.63 s refused: no convergence within the work")
    assert json.loads(cold.stdout)["shortest"]["compile_wait_s"] > 0.5


def test_a_held_up_range_round_is_unknown_not_refused(monkeypatch):
    """1 mm over L1 +-20 % with the check's rows made coarser than the QP's would need
    (two rounds when undisturbed) and a 2 s time limit: the first round's QP exchange is
    held up until past the deadline, then runs.  The answer is TIME_LIMIT, "unknown
    whether one exists", with no plan: never INFEASIBLE or NOT_CONVERGED, never
    "cannot be met"."""
    import robust_traj.verified.range_problem as rpb
    from robust_traj.planning.range_qp import RangeQP
    monkeypatch.setattr(rpb, "QP_ROW_STEP", 1.4)  # so that a second round is needed
    calls = []
    solve = RangeQP.solve

    def held(self, *args, **kw):
        calls.append(1)
        if len(calls) == 1:
            time.sleep(2.5)
        return solve(self, *args, **kw)

    monkeypatch.setattr(RangeQP, "solve", held)
    out = plan_range(tol=1e-3, rel=0.2, time_limit=2.0)
    assert calls == [1], (calls, out.message)  # the first round finished, late
    assert out.status == TIME_LIMIT and not out.success and out.plan is None, out.message
    assert "unknown whether one exists" in out.message, out.message
    assert "cannot be met" not in out.message and "infeasible" not in out.message


def test_a_held_up_continuation_step_is_unknown_not_refused(planner, monkeypatch):
    """A robust crane plan with beta 1 whose direct solve fails (a stand-in), so the
    continuation in beta runs on the real solver: its second step (beta = 1, after
    beta = 0 solved) is held up until 0.5 s past the 3 s deadline, then solved.  The
    plan is TIME_LIMIT, "unknown whether a plan exists", with no trajectory: never
    NOT_CONVERGED."""
    from robust_traj.bvp.solver import BVPSolution
    c = Crane()
    prob = planner.problem(c, ("L1",))
    real = prob.solver.solve
    calls = []

    def held(s, Y, P, bc, **kw):
        calls.append(time.perf_counter())
        if len(calls) == 1:  # the direct solve: failed, so that the continuation starts
            return BVPSolution(False, "stand-in failure of the direct solve", s, Y)
        if len(calls) == 3:
            time.sleep(max(0.0, kw["deadline"] - time.perf_counter()) + 0.5)
        return real(s, Y, P, bc, **kw)

    monkeypatch.setattr(prob.solver, "solve", held)
    plan = planner.plan(c, duration=3.0, start=0.0, goal=0.3, robust=("L1",), beta=1.0,
                        time_limit=3.0)
    assert len(calls) >= 3, plan.continuation
    assert plan.continuation[1][1], plan.continuation  # beta = 0 solved in time
    assert plan.status == TIME_LIMIT and not plan.success, (plan.status, plan.message)
    assert "unknown whether a plan exists" in plan.message, plan.message
    assert plan.t is None and plan.v is None
