"""The property robust plans sell, zero sensitivity S = dx/dmu at the end of the move,
checked by finite differences through the plant's hand-written numeric right-hand side,
independently of the code that derives the sensitivity equation.

For the robust plan of each scenario at its defaults (crane robust to L1, beam to m_p,
joint to k; ``config/scenarios/*.yaml``) the planned reference v(t) is simulated through
the numeric model (``simulate_batch``: ``Plant.batch_rhs``, numpy, no CasADi) with the
parameter at mu (1 + h) and mu (1 - h), and the central difference

    D(t) = (x(t; mu (1 + h)) - x(t; mu (1 - h))) / (2 h mu)

is compared with the plan's own S(t): the planner's interpolant of its augmented state
(the quintic Hermite spline of the MIRK6 solution), evaluated on the same 1 ms grid.
Both perturbed copies are integrated as one stacked system, so the integrator takes the
same steps for both and its error (rtol 1e-11) largely cancels in the difference; two
separate solves would leave a noise of rtol |x| / (2 h mu), about 1e-5 of max |S| for
the beam (2 h mu = 2e-6 kg).  With h = 1e-4 the central difference's truncation error
is O(h^2).

What is checked:

* along the whole move, |D - S| <= ALONG_TOL max |S| for every kept component of S
  (measured at most 3.7e-7, the beam);
* at tf, |D(tf)| <= END_TOL max |D| for every kept component (measured at most 3.2e-7,
  the beam; the plan meets S(tf) = 0 to its mesh accuracy);
* the rows the augmentation drops (the actuated chain: position, speed, lagged input of
  the crane and the beam) stay zero: the numeric plant's cart does not feel the
  parameter either;
* the joint: its kept block holds J1 S_q1 + J2 S_q2 (and J1 S_w1 + J2 S_w2), which is
  zero for every plan since (J1 q1 + J2 q2)'' = u does not depend on k.  The planner
  does not impose it at tf (it would be a redundant condition; it imposes a costate
  condition instead), so its vanishing at tf is physics, not the plan's doing.  What
  the plan must make vanish is the complement: the sensitivities of the deflection
  d = q2 - q1 and of its rate, checked separately at tf, and the conserved
  combination is checked to be zero along the whole move in the finite differences.

A copy of the planner with the Coriolis block of the crane's state Jacobian dropped from
the sensitivity equation still converges, and its S(tf) re-simulated through the
project's own ``augment()`` is 3.9e-8 of max |S|; these checks fail on it: the
finite-difference S(tf) is up to 8.1e-4 of its maximum and differs from the plan's S by
up to 1.1e-3 of max |S| during the move (the other S(tf) checks measure it by finite
differences too: ``fd_support``).
"""
import numpy as np
import pytest

from robust_traj.simulation.simulate import simulate_batch
from robust_traj.simulation.verify import plan_reference
from robust_traj.models.scenarios import load_scenario

SCENARIOS = ("crane", "beam", "joint")
H = 1e-4          # relative parameter step
RTOL = 1e-11      # DOP853, atol 1e-14
DT = 1e-3         # comparison grid (s)
ALONG_TOL = 1e-5  # |D - S| / max |S| over the move, per component
END_TOL = 1e-5    # |D(tf)| / max |D|, per component


def robust_plan(planner, name):
    """The scenario's default robust plan: (scenario, plant, plan)."""
    sc = load_scenario(name)
    plant = sc.plant()
    plan = planner.plan(plant, sc.parameters, start=sc.start, goal=sc.goal,
                        duration=sc.duration_for(sc.robust), robust=sc.robust, beta=sc.beta,
                        gamma=sc.gamma, u_max=sc.u_max, smooth=sc.smooth,
                        cost_form=sc.cost_form)
    return sc, plant, plan


def planned_sensitivity(planner, plant, plan, t):
    """The plan's S(t) for its (single) robust parameter, (len(t), n_states), from the
    planner's interpolant of the augmented solution, and the kept rows."""
    o = plan.options
    prob = planner.problem(plant, plan.robust, o["u_max"] is not None, o["smooth"],
                           o["cost_form"], o["sway"])
    ocp = prob.ocp
    pvals = plant.parameter_vector(plan.parameters)
    P = ocp.runtime_vector(pvals, plan.duration, o["beta"], o["gamma"], o["nu"],
                           o["u_max"] or 1.0, (o["smooth_time"] or 1.0) ** 2)
    s, Y = plan.solution
    F, G = prob.solver.derivatives(Y, P)
    spline = prob.solver.interpolant(s, Y, F, G)
    (name,) = plan.robust
    at_nodes = ocp.aug.full_sensitivity(spline(s)[:, :ocp.aug.n], name)
    # the interpolant goes through the plan's own node values
    np.testing.assert_allclose(at_nodes, plan.sensitivities[name], rtol=0, atol=1e-12)
    S = ocp.aug.full_sensitivity(spline(np.asarray(t) / plan.duration)[:, :ocp.aug.n], name)
    return S, list(ocp.aug.rows[name])


def fd_sensitivity(plant, plan, h=H, rtol=RTOL, dt=DT):
    """(t, D): the central difference of the numerically simulated state with respect
    to the plan's robust parameter, (len(t), n_states)."""
    (name,) = plan.robust
    pvals = plant.parameter_vector(plan.parameters)
    j = plant.parameter_names.index(name)
    P = np.tile(pvals, (2, 1))
    P[0, j] *= 1 + h
    P[1, j] *= 1 - h
    t, X = simulate_batch(plant, P, plan_reference(plan), plan.duration,
                          x0=plant.rest_state(plan.start, pvals), dt=dt, rtol=rtol,
                          atol=1e-14)
    return t, ((X[0] - X[1]) / (2 * h * pvals[j])).T


def fd_figures(planner, name):
    """Everything the checks need, for the scenario ``name``."""
    sc, plant, plan = robust_plan(planner, name)
    assert plan.success, (name, plan.message)
    t, D = fd_sensitivity(plant, plan)
    S, kept = planned_sensitivity(planner, plant, plan, t)
    assert t[-1] == pytest.approx(plan.duration)
    smax = np.max(np.abs(S[:, kept]), axis=0)
    dmax = np.max(np.abs(D[:, kept]), axis=0)
    return dict(plant=plant, plan=plan, t=t, D=D, S=S, kept=kept,
                along=np.max(np.abs(D[:, kept] - S[:, kept]), axis=0) / smax,
                end=np.abs(D[-1, kept]) / dmax, smax=smax)


@pytest.fixture(scope="module")
def figures(planner):
    """fd_figures per scenario, computed once for the module."""
    memo = {}

    def get(name):
        if name not in memo:
            memo[name] = fd_figures(planner, name)
        return memo[name]
    return get


@pytest.fixture(params=SCENARIOS)
def fd(request, figures):
    return figures(request.param)


def test_fd_sensitivity_matches_the_plans_along_the_move(fd):
    assert np.all(fd["along"] <= ALONG_TOL), dict(zip(
        [fd["plant"].state_names[i] for i in fd["kept"]], fd["along"]))


def test_fd_sensitivity_vanishes_at_the_end_of_the_move(fd):
    assert np.all(fd["end"] <= END_TOL), dict(zip(
        [fd["plant"].state_names[i] for i in fd["kept"]], fd["end"]))
    # not vacuous: the sensitivity is of order one during the move
    assert np.all(fd["smax"] > 1e-3)


def test_rows_dropped_from_the_augmentation_stay_zero(fd):
    plant, D, kept = fd["plant"], fd["D"], fd["kept"]
    dropped = [i for i in range(plant.n_states) if i not in kept]
    if plant.name == "joint":
        assert dropped == []  # torque-driven: every row depends on k
        return
    assert plant.position_index in dropped and plant.velocity_index in dropped
    assert np.max(np.abs(D[:, dropped])) <= 1e-8 * np.max(fd["smax"])


def test_joint_conserved_combination_and_the_constrained_complement(figures):
    f = figures("joint")
    D, p = f["D"], f["plant"].parameter_vector(f["plan"].parameters)
    J1, J2 = p[0], p[1]
    # J1 S_q1 + J2 S_q2 and J1 S_w1 + J2 S_w2: zero along the whole move, for any plan
    for a, b in ((0, 1), (2, 3)):
        combo = J1 * D[:, a] + J2 * D[:, b]
        assert np.max(np.abs(combo)) <= 1e-7 * np.max(np.abs(D[:, [a, b]]))
    # what the plan's end conditions make vanish: the deflection's sensitivity and its rate
    for a, b in ((0, 1), (2, 3)):
        Sd = D[:, b] - D[:, a]
        assert abs(Sd[-1]) <= END_TOL * np.max(np.abs(Sd))
