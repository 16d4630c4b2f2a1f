"""Real solves of the papers' cases; every residual figure is re-simulated with
solve_ivp (rtol 1e-10) through the nonlinear model, never taken from the solver."""
import numpy as np
import pytest

from robust_traj.errors import PlanningError
from robust_traj.simulation.simulate import simulate_sensitivities
from robust_traj.simulation.verify import plan_reference, run_plan, sway_peaks
from robust_traj.models import Beam, Crane, Joint
from robust_traj.planning.sensitivities import augment, conserved_combinations

CRANE = dict(start=0.0, goal=0.3, duration=3.0)
BEAM = dict(start=0.0, goal=0.4, duration=1.0)
JOINT = dict(start=0.1, goal=0.0)


def residual(plant, plan, window, factor=None, sway=None):
    sway = sway or plant.cost_sway
    p0 = plant.parameter_vector(plan.parameters)
    params = dict(plan.parameters)
    for k, f in (factor or {}).items():
        params[k] *= f
    return sway_peaks(plant, plant.parameter_vector(params), plan, window, sway,
                      reference=p0)["residual_peak"]


@pytest.fixture(scope="module")
def plans(planner):
    c, b, j = Crane(), Beam(1), Joint()
    return {
        "crane": (c, planner.plan(c, **CRANE)),
        "crane_robust": (c, planner.plan(c, **CRANE, robust=("L1",))),
        "beam": (b, planner.plan(b, **BEAM)),
        "beam_robust": (b, planner.plan(b, **BEAM, robust=("m_p",))),
        "joint": (j, planner.plan(j, **JOINT, duration=2.0)),
        "joint_robust": (j, planner.plan(j, **JOINT, duration=3.75, robust=("k",))),
    }


def test_all_converge(plans):
    for name, (_, plan) in plans.items():
        assert plan.success, (name, plan.message)
        assert plan.effort > 0 and plan.cost >= plan.effort


@pytest.mark.parametrize("name,window", [("crane", 3.0), ("beam", 2.0), ("crane_robust", 3.0),
                                         ("beam_robust", 2.0)])
def test_nominal_model_residual_below_1e3_mm(plans, name, window):
    plant, plan = plans[name]
    assert residual(plant, plan, window) * 1e3 < 1e-3


@pytest.mark.parametrize("name", ["joint", "joint_robust"])
def test_joint_residual_energy_vanishes(plans, name):
    plant, plan = plans[name]
    p = plant.parameter_vector()
    sim = run_plan(plant, p, plan, 2.0)
    E = plant.energy(sim.x[sim.t >= plan.duration].T, p)
    assert np.max(E) < 1e-10  # the move's energy is ~1e-2 J


@pytest.mark.parametrize("name", ["crane_robust", "beam_robust", "joint_robust"])
def test_robust_plans_end_with_zero_sensitivity(plans, name):
    plant, plan = plans[name]
    p = plant.parameter_vector(plan.parameters)
    _, S = simulate_sensitivities(plant, plan.robust, p, plan_reference(plan), plan.duration,
                                  x0=plant.rest_state(plan.start, p))
    for s in S.values():
        assert np.max(np.abs(s[-1])) <= 1e-6 * np.max(np.abs(s))


@pytest.mark.parametrize("nominal,robust,factor,window", [
    ("crane", "crane_robust", {"L1": 1.2}, 3.0),
    ("beam", "beam_robust", {"m_p": 1.5}, 2.0),
])
def test_robustness_pays(plans, nominal, robust, factor, window):
    plant, nom = plans[nominal]
    _, rob = plans[robust]
    r_nom = residual(plant, nom, window, factor)
    r_rob = residual(plant, rob, window, factor)
    assert r_rob * 3 <= r_nom, (r_nom, r_rob)


def test_joint_robust_peak_to_peak_as_in_2016_paper(plans):
    """Robust 3.75 s plan vs nominal 2 s plan on k = 1.3: peak-to-peak residual of q1."""
    plant = plans["joint"][0]
    p13 = plant.parameter_vector({"k": 1.3})
    ptp = {}
    for name in ("joint", "joint_robust"):
        plan = plans[name][1]
        sim = run_plan(plant, p13, plan, 10.0)
        after = sim.t >= plan.duration
        ptp[name] = np.ptp(sim.x[after, 0])
    assert ptp["joint_robust"] * 3 <= ptp["joint"], ptp


def test_smooth_reference_starts_and_ends_at_zero_and_stays_robust(planner, plans):
    c = Crane()
    plan = planner.plan(c, **CRANE, robust=("L1",), smooth=True)
    assert plan.success, plan.message
    v = plan.reference(np.array([0.0, plan.duration]))
    assert np.all(np.abs(v) < 1e-9)
    # the non-smooth plan jumps at the ends
    assert abs(plans["crane_robust"][1].v[0]) > 0.1
    r_nom = residual(c, plans["crane"][1], 3.0, {"L1": 1.2})
    assert residual(c, plan, 3.0, {"L1": 1.2}) * 3 <= r_nom
    assert residual(c, plan, 3.0) * 1e3 < 1e-3


@pytest.mark.parametrize("robust,duration", [((), 2.0), (("k",), 3.75)])
def test_bounded_joint_keeps_the_torque_bound(planner, robust, duration):
    j = Joint()
    plan = planner.plan(j, **JOINT, duration=duration, robust=robust, u_max=2.5)
    assert plan.success, plan.message
    t = np.linspace(0, duration, 20001)
    assert np.max(np.abs(plan.reference(t))) <= 2.5 + 1e-9
    unbounded = planner.plan(j, **JOINT, duration=duration, robust=robust)
    assert unbounded.v_max > 2.6  # the bound is active
    sim = run_plan(j, j.parameter_vector(), plan, 2.0)
    E = j.energy(sim.x[sim.t >= duration].T, j.parameter_vector())
    assert np.max(E) < 1e-9


@pytest.mark.parametrize("beta", [20.0, 50.0])
def test_crane_with_sway_weight_converges_and_lowers_the_transient(planner, plans, beta):
    c = Crane()
    plan = planner.plan(c, **CRANE, robust=("L1",), beta=beta)
    assert plan.success, plan.message
    p = c.parameter_vector()
    base = sway_peaks(c, p, plans["crane_robust"][1], 3.0, "physical")["transient_peak"]
    assert sway_peaks(c, p, plan, 3.0, "physical")["transient_peak"] < base
    assert residual(c, plan, 3.0) * 1e3 < 1e-3


def test_joint_has_conserved_sensitivity_combinations():
    j = Joint()
    aug = augment(j, ("k",))
    C = conserved_combinations(aug, j.parameter_vector({"J1": 2.0}))["k"]
    assert C.shape == (2, 4)
    # J1 S_q1 + J2 S_q2 and J1 S_w1 + J2 S_w2 with J1 = 2, J2 = 1
    expected = np.array([[2.0, 1.0, 0, 0], [0, 0, 2.0, 1.0]])
    P = C.T @ np.linalg.pinv(C.T)
    assert np.allclose(P @ expected.T, expected.T, atol=1e-8)
    assert conserved_combinations(augment(Crane(), ("L1",)), Crane().parameter_vector())[
        "L1"].shape[0] == 0


def test_failed_solve_returns_no_trajectory(planner):
    c = Crane()
    plan = planner.plan(c, **CRANE, robust=("L1",), max_iter=1)
    assert not plan.success and "Newton" in plan.message
    assert plan.t is None and plan.v is None
    with pytest.raises(PlanningError):
        plan.at_time(1.0)
    late = planner.plan(c, **CRANE, robust=("L1",), time_limit=1e-6)
    assert not late.success and "time limit" in late.message


def test_paper_cost_form_is_reported_as_a_failure_not_a_plan(planner):
    """beta*exp((gamma*s)^2) with gamma = 500 is about e^49 at 14 mm (docs/method.md): the
    solve fails (the continuation in beta stalls, in about 3 s) and says so, with no
    trajectory, well before the time limit."""
    c = Crane()
    plan = planner.plan(c, **CRANE, robust=("L1",), beta=20.0, cost_form="paper",
                        time_limit=20.0)
    assert not plan.success
    assert plan.message.startswith("the TPBVP solve failed")
    assert "time limit" not in plan.message
    assert plan.v is None and plan.t is None
    assert len(plan.continuation) > 1  # continuation in beta was tried


def test_continuation_backs_off_from_its_last_solved_point(monkeypatch):
    """The continuation's step control alone (``Planner._continuation``): the TPBVP
    solve is replaced by a stand-in that solves every beta up to 60 % of the target and
    fails above it (no real plan fails at a chosen point).  The continuation must stop
    with the failure after a bounded number of solves, each retry between the last
    solved point and the failed one.  Before the fix a failure at beta backed off by the
    doubled step, below the last solved point, and the solves repeated until the time
    limit."""
    from robust_traj.planning.planner import Planner
    from robust_traj.bvp.solver import BVPSolution
    pl = Planner(compile=False)
    c = Crane()
    prob = pl.problem(c, ("L1",))
    ib = prob.ocp.n_plant_params + 1
    tried = []

    def stand_in(s, Y, P, bc, **kw):
        frac = P[ib] / 20.0
        tried.append(frac)
        ok = frac <= 0.6 + 1e-12
        return BVPSolution(ok, "converged" if ok else "stand-in failure", s, Y)

    monkeypatch.setattr(prob.solver, "solve", stand_in)
    plan = pl.plan(c, **CRANE, robust=("L1",), beta=20.0, time_limit=600.0)
    assert not plan.success and "stand-in failure" in plan.message
    assert tried[0] == 1.0 and tried[1] == 0.0  # the direct solve, then the easy end
    assert len(tried) < 30, tried
    solved = 0.0
    for frac in tried[2:]:
        assert frac > solved, tried  # never back to a point already solved
        if frac <= 0.6 + 1e-12:
            solved = frac
    assert 0.58 < solved <= 0.6


def test_result_api(plans):
    plant, plan = plans["crane_robust"]
    t, at = plan.sample(0.01)
    assert t[0] == 0 and t[-1] == pytest.approx(plan.duration) and len(t) == 301
    x = at["x"]
    assert x[-1, plant.position_index] == pytest.approx(0.3, abs=1e-9)
    assert abs(x[-1, plant.velocity_index]) < 1e-9
    assert plan.sensitivities["L1"].shape == plan.states.shape
    assert plan.reference(-1.0) == 0.0 and plan.reference(plan.duration + 1) == 0.0
    # v is consistent with the lagged acceleration state, a' = (v - a)/tau, between the
    # nodes as well (measured 5e-8 of max |a'| on this grid)
    tau = plan.parameters["tau"]
    tt = np.linspace(0.0, plan.duration, 30001)
    a = plan.at_time(tt)["x"][:, plant.input_index]
    da = plan.state_spline.derivative()(tt)[:, plant.input_index]
    lag = (plan.reference(tt) - a) / tau
    assert np.max(np.abs(da - lag)) <= 1e-6 * np.max(np.abs(da))
    assert plan.summary()["success"] is True


def test_new_parameter_values_reuse_the_built_problem(planner):
    c = Crane()
    planner.plan(c, **CRANE, robust=("L1",))
    n = len(planner._problems)
    plan = planner.plan(c, {"L1": 0.6, "m2": 0.3}, **CRANE, robust=("L1",))
    assert plan.success and len(planner._problems) == n
    assert residual(c, plan, 3.0) * 1e3 < 1e-3


def test_warm_start_converges_in_fewer_iterations(planner, plans):
    c = Crane()
    base = plans["crane_robust"][1]
    warm = planner.plan(c, {"L1": 0.48}, **CRANE, robust=("L1",), warm_start=base)
    cold = planner.plan(c, {"L1": 0.48}, **CRANE, robust=("L1",))
    assert warm.success and cold.success
    # measured: 2 Newton iterations on the converged mesh against 3 and a refinement
    assert warm.newton_iterations < cold.newton_iterations
    assert warm.refinements <= cold.refinements
    assert warm.cost == pytest.approx(cold.cost, rel=1e-6)


def test_warm_start_from_the_converged_solution_itself(planner, plans):
    """Restarting from a converged plan of the same problem converges at once (the
    Newton step is at round-off level there)."""
    c = Crane()
    base = plans["crane_robust"][1]
    again = planner.plan(c, **CRANE, robust=("L1",), warm_start=base)
    assert again.success, again.message
    assert again.newton_iterations <= 2
    assert again.cost == pytest.approx(base.cost, rel=1e-9)
    b, bplan = plans["beam_robust"]
    assert planner.plan(b, **BEAM, robust=("m_p",), tol=1e-7, warm_start=planner.plan(
        b, **BEAM, robust=("m_p",), tol=1e-7)).success


def test_both_collocation_schemes_agree():
    """MIRK6 (the default) and Hermite-Simpson reach the same optimum (interpreted
    functions: the joint is small)."""
    from robust_traj.planning.planner import Planner
    j = Joint()
    costs = {}
    for scheme in ("mirk6", "hermite-simpson"):
        plan = Planner(compile=False, scheme=scheme).plan(j, **JOINT, duration=3.75,
                                                            robust=("k",))
        assert plan.success, (scheme, plan.message)
        costs[scheme] = plan.cost
    assert costs["mirk6"] == pytest.approx(costs["hermite-simpson"], rel=1e-6)
    with pytest.raises(ValueError):
        Planner(scheme="rk4").problem(j)


def test_building_a_new_problem_does_not_count_against_the_time_limit(planner, monkeypatch):
    """A robust set's first solve compiles its problem (the crane robust to L2 and tau,
    about 50 s on a busy machine) and ran out of the 60 s limit before solving; the
    build is a one-off and not counted.  Here building is made to take 0.5 s against a
    0.3 s limit (the joint's solve takes about 20 ms)."""
    import time as _time
    j = Joint()
    planner.plan(j, **JOINT, duration=2.0)  # built
    build = type(planner).problem

    def slow_build(self, *args, **kwargs):
        _time.sleep(0.5)
        return build(self, *args, **kwargs)
    monkeypatch.setattr(type(planner), "problem", slow_build)
    plan = planner.plan(j, **JOINT, duration=2.0, time_limit=0.3)
    assert plan.success, plan.message
