"""The range plan: residual sway below a tolerance for every value of
a parameter in a range, at the least effort.  Every residual here is re-simulated by
solve_ivp (DOP853, rtol 1e-10, the numpy right-hand side: ``simulate_batch``) on a grid
of its own, never the planner's samples nor its compiled re-simulation."""
import json

import numpy as np
import pytest
from scipy.integrate import trapezoid

from robust_traj.apps.cli import main
from robust_traj.measures.sway import sway_figures
from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import Planner
from robust_traj.service.gate import Gate
from robust_traj.service.motion import plan_motion, predict
from robust_traj.service.request import MotionRequest
from robust_traj.verified.range_planner import plan_over_range
from robust_traj.simulation.simulate import simulate_batch
from robust_traj.trajectory.sampling import sample_plan
from range_support import CRANE, independent_residuals

TOL, REL = 2e-3, 0.1  # crane, L1 +-10 %: a few seconds
GRID = np.linspace(1 - REL, 1 + REL, 81)  # the planner's 41 points and every midpoint
SLACK = 1e-3  # relative: between the fine grid's points the residual may rise this much


def test_the_linearised_residual_rows_match_the_re_simulated_residual():
    """The planner's residual measure: from the re-simulated terminal state of the
    first-order robust plan at L1 x 0.8 and x 1.2, ``max |G (x(tf) - rest)|`` is the
    residual peak the nonlinear re-simulation gives over the window, to 1e-4."""
    from robust_traj.planning.ensemble import residual_rows
    from robust_traj.simulation.verify import run_plan, sway_peaks
    plant = CRANE.plant()
    p0 = plant.parameter_vector(CRANE.parameters)
    robust = Planner().plan(plant, CRANE.parameters, start=CRANE.start, goal=CRANE.goal,
                            duration=CRANE.duration, robust=("L1",))
    for factor in (0.8, 1.2):
        p = p0.copy()
        p[plant.parameter_names.index("L1")] *= factor
        sim = run_plan(plant, p, robust, CRANE.residual_window)
        x_tf = sim.x[np.searchsorted(sim.t, CRANE.duration - 1e-9)]
        G = residual_rows(plant, p, CRANE.goal, CRANE.residual_window, "physical")
        linear = np.max(np.abs(G @ (x_tf - plant.rest_state(CRANE.goal, p))))
        resim = sway_peaks(plant, p, robust, CRANE.residual_window, "physical",
                           reference=p0, sim=sim)["residual_peak"]
        assert linear == pytest.approx(resim, rel=1e-4) and resim > 1e-3


def plan_range(tol=TOL, rel=REL, **kw):
    plant = CRANE.plant()
    return plan_over_range(plant, CRANE.parameters, {"L1": rel}, tol, start=CRANE.start,
                           goal=CRANE.goal, duration=CRANE.duration,
                           window=CRANE.residual_window, **kw)


@pytest.fixture(scope="module")
def crane_range():
    out = plan_range()
    assert out.success, out.message
    return out


def test_worst_residual_is_below_the_tolerance_on_an_independent_grid(crane_range):
    plan = crane_range.plan
    res = independent_residuals(plan.reference, plan.duration, plan.v_poly.x, GRID)
    assert res.max() <= TOL * (1 + SLACK), res.max()
    # the planner's own figures (the linearised plants with the nonlinear remainder to
    # first order) agree with the independent ones: measured within 9e-5 relative
    assert np.allclose(res[::2], crane_range.residuals, rtol=2e-4, atol=1e-9)
    assert crane_range.worst == pytest.approx(res[::2].max(), rel=2e-4)


def test_the_tolerance_is_active_and_no_cheaper_move_meets_it(crane_range):
    """Least effort: the worst residual is at the tolerance, not far below, and moving
    towards the cheaper nominal plan (both rest-to-rest, the cart's chain is linear in
    v, so every blend is a move of the same stroke) breaks the tolerance at once."""
    plan = crane_range.plan
    assert crane_range.worst >= 0.97 * TOL
    nominal = Planner().plan(CRANE.plant(), CRANE.parameters, start=CRANE.start,
                             goal=CRANE.goal, duration=CRANE.duration)
    assert nominal.success and nominal.effort < plan.effort
    lam = 0.05
    blend = lambda t: (1 - lam) * plan.reference(t) + lam * nominal.reference(t)
    tt = np.linspace(0.0, plan.duration, 20001)
    effort = 0.5 * trapezoid(blend(tt) ** 2, tt)
    assert effort < plan.effort
    breaks = np.union1d(plan.v_poly.x, nominal.v_poly.x)
    res = independent_residuals(blend, plan.duration, breaks, GRID[::4])
    assert res.max() > TOL * (1 + SLACK), res.max()


def test_the_first_order_robust_plan_misses_the_range_the_range_plan_meets():
    """At L1 +-20 % the first-order robust plan leaves 1.7 mm; the range plan for 1.8 mm
    meets it (the comparison of the README, in a form quick enough for every run)."""
    robust = Planner().plan(CRANE.plant(), CRANE.parameters, start=CRANE.start,
                            goal=CRANE.goal, duration=CRANE.duration, robust=("L1",))
    ends = independent_residuals(robust.reference, robust.duration, robust.v_poly.x,
                                 np.array([0.8, 1.2]))
    assert ends.max() > 1.7e-3


def test_a_bound_holds_everywhere_and_costs_effort(crane_range):
    """|v| <= U below the unbounded range plan's peak: the bound holds between the
    collocation points too, the tolerance still holds, and the effort rises."""
    tt = np.linspace(0.0, CRANE.duration, 300001)
    free_peak = np.max(np.abs(crane_range.plan.reference(tt)))
    u_max = 0.9 * free_peak
    out = plan_range(u_max=u_max)
    assert out.success, out.message
    assert np.max(np.abs(out.plan.reference(tt))) <= u_max * (1 + 1e-9)
    assert out.worst <= TOL and out.effort > crane_range.effort


def _counting_qps(monkeypatch):
    """The QP exchanges (``RangeQP.solve``) the range planner runs, counted."""
    from robust_traj.planning.range_qp import RangeQP
    calls = []
    solve = RangeQP.solve
    monkeypatch.setattr(RangeQP, "solve",
                        lambda *a, **k: (calls.append(1), solve(*a, **k))[1])
    return calls


def test_an_impossible_tolerance_is_refused_before_solving(monkeypatch):
    """1 mm over L1 +-20 % in 3 s with |v| <= 0.14 m/s^2 (the rigid move alone needs
    0.133): refused INFEASIBLE without one QP (in 0.65 s), the message
    naming the bound (every input within 0.14 leaves the linearised grid plants a
    residual of at least 5.63 mm, measured: the LP's dual bound, verified.range_bound)."""
    import re
    import time

    from robust_traj.status import INFEASIBLE
    calls = _counting_qps(monkeypatch)
    t0 = time.perf_counter()
    out = plan_range(tol=1e-3, rel=0.2, u_max=0.14)
    took = time.perf_counter() - t0
    assert not out.success and out.plan is None and out.status == INFEASIBLE
    assert calls == [] and took < 10, (calls, took)
    assert "cannot be met in 3 s with |v| <= 0.14" in out.message
    assert "refused before solving" in out.message and "infeasible" in out.message
    lower = float(re.search(r"residual of at least ([\d.e-]+) m", out.message).group(1))
    assert 5e-3 < lower < 6.4e-3, out.message  # below the LP's own optimum, 6.40 mm


@pytest.mark.slow
def test_a_tolerance_above_the_bound_still_solves(monkeypatch):
    """8 mm over L1 +-20 % with |v| <= 0.14 m/s^2, above the LP's optimum (6.40 mm)
    and so not refused before solving: it is solved and verified (worst re-simulated
    residual 7.93 mm), the QP solved."""
    calls = _counting_qps(monkeypatch)
    out = plan_range(tol=8e-3, rel=0.2, u_max=0.14)
    assert out.success, out.message
    assert calls and out.worst <= 8e-3


def test_the_linearised_bound_holds_for_inputs_the_lp_never_saw():
    """The bound's proof covers every input within u_max, not only piecewise-constant
    ones: the poly5 move's acceleration (smooth, peak 5.77 D / T^2) leaves the
    linearised plants of the bound a residual at least the bound computed with u_max
    its peak."""
    import casadi as ca
    from scipy.linalg import expm

    from robust_traj.planning.ensemble import residual_rows
    from robust_traj.verified.range_bound import residual_bound
    from robust_traj.verified.range_planner import _values, range_grid
    plant = CRANE.plant()
    P = _values(plant, CRANE.parameters, ["L1"], np.vstack([[1.0], range_grid((0.2,), 11)]))
    T, D = CRANE.duration, CRANE.goal - CRANE.start
    t = np.linspace(0.0, T, 6001)
    # the poly5 rest-to-rest move's acceleration (peak 5.77 D / T^2)
    s = t / T
    v = D * (60 * s - 180 * s**2 + 120 * s**3) / T**2
    u = float(np.max(np.abs(v)))
    bound = residual_bound(plant, P, 0.0, start=CRANE.start, goal=CRANE.goal, duration=T,
                           window=CRANE.residual_window, sway=plant.cost_sway, u_max=u)
    fun = ca.Function("j", [plant.x, plant.v, plant.p],
                      [ca.jacobian(plant.f, plant.x), ca.jacobian(plant.f, plant.v)])
    worst = 0.0
    for p in P:
        A, B = (np.array(m, float) for m in fun(plant.rest_state(CRANE.start, p), 0.0, p))
        # the linear terminal state: int e^(A (T - t)) B v(t) dt by the trapezoid
        h = t[1] - t[0]
        E = expm(A * h)
        x = np.zeros(len(B))
        for k in range(len(t) - 1):  # exact for v linear between the fine points
            x = E @ x + (h / 2) * (E @ B[:, 0] * v[k] + B[:, 0] * v[k + 1])
        G = residual_rows(plant, p, CRANE.goal, CRANE.residual_window, plant.cost_sway)
        d = plant.rest_state(CRANE.goal, p) - plant.rest_state(CRANE.start, p)
        worst = max(worst, float(np.max(np.abs(G @ (x - d)))))
    assert 0 < bound.lower <= worst, (bound.lower, worst)


def test_running_out_of_time_says_so_not_that_the_tolerance_cannot_be_met():
    """A time limit spent before a round starts is a time-limit failure, "unknown",
    never "the residual tolerance ... cannot be met"."""
    out = plan_range(time_limit=1e-9)
    assert not out.success and out.plan is None
    assert out.message.startswith("no plan within the time limit (1e-09 s)"), out.message
    assert "cannot be met" not in out.message


@pytest.mark.slow
def test_two_parameters_every_combination_within_the_tolerance():
    """L1 +-10 % and m2 +-20 %: the fine grid is 9 x 9; an independent 5 x 5 grid of
    other points (solve_ivp) stays within the tolerance."""
    plant = CRANE.plant()
    out = plan_over_range(plant, CRANE.parameters, {"L1": 0.1, "m2": 0.2}, TOL,
                          start=CRANE.start, goal=CRANE.goal, duration=CRANE.duration,
                          window=CRANE.residual_window)
    assert out.success, out.message
    assert len(out.grid) == 81 and out.worst <= TOL
    p0 = plant.parameter_vector(CRANE.parameters)
    f1, f2 = np.meshgrid(np.linspace(0.91, 1.09, 5), np.linspace(0.82, 1.18, 5))
    P = np.tile(p0, (25, 1))
    P[:, plant.parameter_names.index("L1")] *= f1.ravel()
    P[:, plant.parameter_names.index("m2")] *= f2.ravel()
    plan = out.plan
    t, Y = simulate_batch(plant, P, plan.reference, plan.duration,
                          t_end=plan.duration + CRANE.residual_window,
                          x0=plant.rest_state(CRANE.start, p0), dt=2.5e-4,
                          breakpoints=plan.v_poly.x, outputs=lambda X: plant.sway_numeric(
                              X.transpose(1, 0, 2), "physical", P.T[:, :, None])[:, None])
    res = [sway_figures(t, Y[k, 0], plan.duration, CRANE.residual_window).residual_peak
           for k in range(len(P))]
    assert max(res) <= TOL * (1 + SLACK), max(res)


@pytest.mark.slow
def test_a_tighter_tolerance_costs_more_effort(crane_range):
    tight = plan_range(tol=0.75 * TOL)
    assert tight.success, tight.message
    assert tight.effort > crane_range.effort * 1.001
    assert 0.97 * 0.75 * TOL <= tight.worst <= 0.75 * TOL


def test_the_range_plan_is_a_plan(crane_range, tmp_path):
    """Sampled into points, it is a rest-to-rest move to the goal; the service's
    predictions are re-simulated from those points."""
    plant = CRANE.plant()
    s = sample_plan(plant, crane_range.plan, 0.01)
    assert s.positions[-1] == pytest.approx(CRANE.goal, abs=1e-7)
    assert abs(s.velocities[-1]) < 1e-7
    assert crane_range.plan.robust == ("L1",)
    summary = crane_range.summary()
    assert summary["worst_residual"] <= TOL and summary["grid_points"] == 41
    assert len(summary["samples"]) >= 5 and summary["effort"] == crane_range.effort


# ---------------------------------------------------------------- the command line
def test_cli_range_plan_json_and_profile(tmp_path, capsys):
    out_csv = tmp_path / "range.csv"
    code = main(["plan", "crane", "--robust-range", f"L1={REL}", "--residual-tol",
                 str(TOL), "--json", "--out", str(out_csv)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["success"], out["message"]
    rg = out["range"]
    assert rg["parameters"] == ["L1"] and rg["half_widths"] == [REL]
    assert rg["worst_residual"] <= TOL and rg["grid_points"] == 41
    assert rg["effort"] == out["effort"] and len(rg["samples"]) >= 5
    assert out["robust"] == ["L1"] and out["residual_sway"] <= TOL * (1 + SLACK)
    rows = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    assert rows[-1, 4] == pytest.approx(CRANE.goal, abs=1e-7)


@pytest.mark.parametrize("argv, named", [
    (["--robust-range", "L1"], "--robust-range"),
    (["--robust-range", "L1=x", "--residual-tol", "0.001"], "--robust-range"),
    (["--robust-range", "L1=0.2"], "--residual-tol"),
    (["--residual-tol", "0.001"], "--residual-tol"),
    (["--robust-range", "L1=0.2", "--residual-tol", "0"], "--residual-tol"),
    (["--robust-range", "L1=1.2", "--residual-tol", "0.001"], "--robust-range"),
    (["--robust-range", "L9=0.2", "--residual-tol", "0.001"], "L9"),
    (["--robust-range", "L1=0.2", "--residual-tol", "0.001", "--shortest"], "--u-max"),
    (["--robust-range", "L1=0.2", "--residual-tol", "0.001", "--shortest", "--u-max",
      "0.5", "--tf", "3"], "--tf"),
    (["--robust-range", "L1=0.2", "--residual-tol", "0.001", "--smooth"], "--smooth"),
])
def test_cli_bad_range_input_exits_2_naming_the_field(argv, named, capsys):
    assert main(["plan", "crane", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"robust-traj: error: {named}"), err


def test_cli_range_plan_of_the_joint_is_refused(capsys):
    assert main(["plan", "joint", "--robust-range", "k=0.2", "--residual-tol",
                 "0.001"]) == 2
    assert "acceleration-driven" in capsys.readouterr().err


# ---------------------------------------------------------------- the service body
def test_service_range_plan_predicts_at_the_range_ends():
    out = plan_motion(Planner(), MotionRequest("crane", range_parameters=["L1"],
                                               range_half_widths=[REL],
                                               residual_tolerance=TOL),
                      {"crane": CRANE})
    assert out.success, out.message
    assert set(out.perturbed) == {"L1*0.9", "L1*1.1"}
    # re-simulated from the sampled points as the plant executes them
    assert out.predicted_worst_residual <= TOL * (1 + SLACK)
    assert out.range_worst_residual <= TOL and "range (L1 +-10 %)" in out.message
    back = out.resolved.as_request()
    assert back.range_parameters == ["L1"] and back.range_half_widths == [REL]
    assert back.residual_tolerance == TOL


@pytest.mark.parametrize("fields, named", [
    (dict(range_parameters=["L1"], range_half_widths=[0.2]), "residual_tolerance"),
    (dict(residual_tolerance=1e-3), "residual_tolerance"),
    (dict(range_half_widths=[0.2]), "range_half_widths"),
    (dict(range_parameters=["L1"], range_half_widths=[0.2, 0.1], residual_tolerance=1e-3),
     "range_half_widths"),
    (dict(range_parameters=["L1", "L1"], range_half_widths=[0.2, 0.1],
          residual_tolerance=1e-3), "range_parameters"),
    (dict(range_parameters=["L9"], range_half_widths=[0.2], residual_tolerance=1e-3),
     "range_parameters"),
    (dict(range_parameters=["L1"], range_half_widths=[1.0], residual_tolerance=1e-3),
     "range_half_widths"),
    (dict(range_parameters=["L1"], range_half_widths=[float("nan")],
          residual_tolerance=1e-3), "range_half_widths[L1]"),
    (dict(range_parameters=["L1"], range_half_widths=[0.2], residual_tolerance=-1.0),
     "residual_tolerance"),
    (dict(range_parameters=["L1"], range_half_widths=[0.2], residual_tolerance=1e-3,
          method="zvd"), "method"),
    (dict(range_parameters=["L1"], range_half_widths=[0.2], residual_tolerance=1e-3,
          uncertain_parameters=["L1"]), "uncertain_parameters"),
    (dict(plant="joint", range_parameters=["k"], range_half_widths=[0.2],
          residual_tolerance=1e-3), "range_parameters"),
])
def test_service_bad_range_request_names_the_field(fields, named):
    fields = {"plant": "crane", **fields}
    out = plan_motion(Planner(), MotionRequest(**fields),
                      {"crane": CRANE, "joint": load_scenario("joint")})
    assert not out.success and out.samples is None
    assert out.message.startswith(f"bad request: {named}:"), out.message




# ---------------------------------------------------------------- the verification gate
def test_the_gate_refuses_a_range_plan_whose_residual_is_over_its_tolerance(crane_range):
    """The gate bounds a range plan's re-simulated residual on its planning model by
    the request's residual_tolerance (within RANGE_SLACK), not by a fraction of its
    transient peak: the real range plan, sampled and re-simulated as the service does
    (``predict``), passes at a tolerance equal to that residual and is refused, naming
    the range plan's residual_tolerance, at one 1.5 times below it."""
    plant = CRANE.plant()
    samples = sample_plan(plant, crane_range.plan, CRANE.sample_period)
    pred = predict(plant, crane_range.plan.parameters, CRANE.start, samples,
                   plant.cost_sway, CRANE.residual_window)
    residual = pred["residual"]
    assert 1e-5 < residual <= TOL * (1 + SLACK), residual  # a real residual, not zero
    args = (plant, CRANE.goal, pred["end_state"], pred["peak"], residual, "m")
    assert Gate().refusal(*args, range_tolerance=residual) == ""
    why = Gate().refusal(*args, range_tolerance=residual / 1.5)
    assert "above the range plan's residual_tolerance" in why, why
    # a range plan is one the ordinary gate (a fraction of the transient peak) refuses:
    # on its planning model it leaves a residual up to its tolerance, not zero
    assert "of its transient peak" in Gate().refusal(*args)


# ---------------------------------------------------------------- the exchange loop
BEAM = load_scenario("beam")
BEAM_TOL, BEAM_REL, BEAM_POINTS = 1e-3, 0.5, 11  # 1 mm over m_p +-50 %: about 4 s


@pytest.fixture(scope="module")
def beam_range():
    out = plan_over_range(BEAM.plant(), BEAM.parameters, {"m_p": BEAM_REL}, BEAM_TOL,
                          start=BEAM.start, goal=BEAM.goal, duration=BEAM.duration,
                          window=BEAM.residual_window, points=BEAM_POINTS, max_rounds=4)
    return out


def test_one_round_suffices_on_the_beam(beam_range):
    """The beam, 1 mm over m_p +-50 % on an 11-point grid: the QP's rows (every
    0.2 / omega_max s) and the check's (four times denser) agree, so one round meets
    the tolerance."""
    assert beam_range.success, (beam_range.message, beam_range.rounds)
    assert len(beam_range.rounds) == 1, beam_range.rounds
    last = beam_range.rounds[-1]
    assert max(last["worst_residual"], last["worst_between"]) == beam_range.worst <= BEAM_TOL
    # the points half a step from the grid's hot ones were checked (m_p x 0.95: 0.9953
    # mm, measured, the worst of all)
    assert last["between_points"] == len(beam_range.between) > 0


def test_the_rounds_tighten_until_the_check_meets_the_tolerance(monkeypatch):
    """With the QP's rows seven times sparser (every 1.4 / omega_max s: a sampled peak
    up to 24 % below the continuous one) the first round's plan leaves more than the
    tolerance on the check's rows; the plants above it get their tolerance scaled
    down and the later rounds meet it, each at a higher effort."""
    import robust_traj.verified.range_problem as rpb
    monkeypatch.setattr(rpb, "QP_ROW_STEP", 1.4)
    out = plan_range()
    assert out.success, (out.message, out.rounds)
    rounds = out.rounds
    assert len(rounds) >= 2 and rounds[0]["worst_residual"] > TOL, rounds
    assert all(a["effort"] < b["effort"] for a, b in zip(rounds, rounds[1:])), rounds
    assert max(rounds[-1]["worst_residual"], rounds[-1]["worst_between"]) == out.worst <= TOL
    plan = out.plan
    res = independent_residuals(plan.reference, plan.duration, plan.v_poly.x, GRID[::4])
    assert res.max() <= TOL * (1 + SLACK), res.max()


def test_the_beam_plan_meets_the_tolerance_on_an_independent_grid(beam_range):
    """The beam's range plan re-simulated by solve_ivp through the numpy model at 41
    values of m_p over the range (the planner's 11 and three between each two): the
    worst residual is within the tolerance, and the planner's own figures at its 11
    points agree with these."""
    assert beam_range.success, beam_range.message
    plan = beam_range.plan
    factors = np.linspace(1 - BEAM_REL, 1 + BEAM_REL, 4 * (BEAM_POINTS - 1) + 1)
    res = independent_residuals(plan.reference, plan.duration, plan.v_poly.x, factors,
                                name="m_p", sc=BEAM)
    assert res.max() <= BEAM_TOL * (1 + SLACK), res.max()
    assert np.allclose(res[::4], beam_range.residuals, rtol=1e-3, atol=1e-9)


def test_the_bound_never_exceeds_what_a_solved_plan_achieves(crane_range):
    """The range plan of 2 mm over L1 +-10 % (no bound) peaks at some |v| = u: the
    pre-solve bound computed with u_max = u is below the worst residual the plan
    re-simulates to, and does not refuse the tolerance (measured also on the 1 mm
    L1 +-20 % crane plan, bound 0.726 mm against 0.994 mm, and the 1 mm m_p +-50 % beam
    plan, 0.0997 mm against 1.000 mm)."""
    from robust_traj.verified.range_bound import residual_bound
    from robust_traj.verified.range_planner import _values, range_grid
    plant = CRANE.plant()
    t = np.linspace(0.0, CRANE.duration, 20001)
    u = float(np.max(np.abs(crane_range.plan.reference(t))))
    P = _values(plant, CRANE.parameters, ["L1"], np.vstack([[1.0], range_grid((REL,), 11)]))
    bound = residual_bound(plant, P, TOL, start=CRANE.start, goal=CRANE.goal,
                           duration=CRANE.duration, window=CRANE.residual_window,
                           sway=plant.cost_sway, u_max=u)
    assert bound.lower <= crane_range.worst and not bound.refuse, (bound, crane_range.worst)
