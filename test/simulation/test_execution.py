"""ROS-free parts of the service and the plant: request checks, sampling, the rebuilt
reference, the fixed-step plant, the move monitor."""
import math
import re

import numpy as np
import pytest
from scipy.integrate import trapezoid

from robust_traj.errors import InputError
from robust_traj.measures.sway import SwayAccumulator, sway_figures
from robust_traj.simulation.plant_simulator import PlantSimulator
from robust_traj.simulation.simulate import simulate_compiled
from robust_traj.trajectory.rebuild import SampledReference
from robust_traj.trajectory.sampling import TrajectorySamples
from robust_traj.simulation.verify import sway_peaks
from robust_traj.models import make_plant
from robust_traj.service.gate import Gate
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest, resolve_request
from robust_traj.models.scenarios import load_scenario

SCENARIOS = {n: load_scenario(n) for n in ("crane", "beam", "joint")}


def test_quintic_rebuild_is_exact_for_a_quintic():
    P = np.polynomial.Polynomial([0.1, 0.2, -0.3, 0.5, 0.7, -0.4])
    t = np.linspace(0.0, 1.0, 11)
    s = TrajectorySamples(t, P(t), P.deriv(1)(t), P.deriv(2)(t))
    ref = SampledReference(s, use_effort=False)
    tt = np.linspace(0.0, 1.0, 1001)
    assert np.max(np.abs(ref(tt) - P.deriv(2)(tt))) < 1e-11
    assert ref(-0.1) == 0.0 and ref(1.1) == 0.0


def test_effort_is_a_cubic_spline_through_the_points():
    """A cubic torque profile is reproduced exactly (not-a-knot spline); three points
    are joined linearly."""
    t = np.linspace(0.0, 2.0, 9)
    cubic = np.polynomial.Polynomial([0.5, -1.0, 2.0, -0.7])
    ref = SampledReference(TrajectorySamples(t, None, None, None, cubic(t)), True)
    tt = np.linspace(0.0, 2.0, 401)
    assert np.max(np.abs(ref(tt) - cubic(tt))) < 1e-12
    t3 = np.array([0.0, 1.0, 3.0])
    ref3 = SampledReference(TrajectorySamples(t3, None, None, None,
                                              np.array([0.0, 2.0, -2.0])), True)
    assert ref3(0.5) == pytest.approx(1.0) and ref3(2.0) == pytest.approx(0.0)


def test_rebuild_refuses_bad_points():
    with pytest.raises(InputError, match="increase"):
        SampledReference(TrajectorySamples(np.array([0.0, 0.0]), np.zeros(2), np.zeros(2),
                                           np.zeros(2)), False)
    with pytest.raises(InputError, match="non-finite"):
        SampledReference(TrajectorySamples(np.array([0.0, 1.0]), np.zeros(2),
                                           np.array([0.0, np.nan]), np.zeros(2)), False)


def test_sway_accumulator_on_a_sine():
    """s = A sin(2 pi t / P) over a move of whole periods, then (A/10) e^(-x/0.2)
    sin(4 pi x) after it (x = t - T, P = 0.5 s).  By hand: transient peak A, RMS A / sqrt(2)
    (the sample mean of sin^2 over whole periods is 1/2); the residual crest where
    tan(4 pi x) = 4 pi / 5, x* = atan(4 pi / 5) / (4 pi), of (A/10) e^(-x*/0.2)
    sin(4 pi x*), and the trough half a period later, e^(-1.25) times as deep (the
    peak-to-peak); settling to A/20 before the envelope falls below it (x = 0.2 ln 2).
    The streamed and the vectorised feeds give the same figures."""
    A, period, T, W, dt = 2.0, 0.5, 1.0, 1.0, 1e-4
    t = np.arange(0.0, T + W + dt / 2, dt)
    decay = np.exp(-np.clip(t - T, 0.0, None) / 0.2)
    s = np.where(t <= T, A, A / 10 * decay) * np.sin(2 * np.pi * t / period)
    acc = SwayAccumulator(10.0, T, W, settle=A / 20)
    for ti, si in zip(t, s):
        acc.add(10.0 + ti, si)
    assert acc.finished(10.0 + T + W)
    f = acc.figures()
    assert f.transient_peak == pytest.approx(A, rel=1e-6)
    assert f.transient_rms == pytest.approx(A / math.sqrt(2), rel=1e-4)
    x = math.atan(4 * math.pi / 5) / (4 * math.pi)
    crest = A / 10 * math.exp(-x / 0.2) * math.sin(4 * math.pi * x)
    assert f.residual_peak == pytest.approx(crest, rel=1e-5)
    assert f.residual_p2p == pytest.approx(crest * (1 + math.exp(-1.25)), rel=1e-5)
    assert f.transient_samples == 10001 and f.residual_samples == 10001
    assert f.max_gap == pytest.approx(dt)
    last = t[(t > T) & (np.abs(s) > A / 20)].max()  # the last exceedance
    assert f.settling_time == pytest.approx(last + dt - T, abs=1e-9)
    assert 0.2 * math.log(2) - period / 2 < f.settling_time <= 0.2 * math.log(2) + dt
    g = sway_figures(10.0 + t, s, T, W, start=10.0, settle=A / 20)
    for name in ("transient_peak", "residual_peak", "residual_p2p", "settling_time",
                 "max_gap", "transient_samples", "residual_samples"):
        assert getattr(g, name) == pytest.approx(getattr(f, name), rel=1e-12), name
    assert g.transient_rms == pytest.approx(f.transient_rms, rel=1e-12)
    # not settled: still above the threshold at the window's end (an offset of A/40)
    offset = np.where(t > T, s + A / 40, s)
    assert sway_figures(t, offset, T, W, settle=A / 1000).settling_time is None


@pytest.mark.parametrize("fields,named", [
    (dict(plant="nope"), "plant"),
    (dict(plant="crane", parameter_names=["L1"], parameter_values=[]), "parameter_values"),
    (dict(plant="crane", parameter_names=["x"], parameter_values=[1.0]), "parameter_names"),
    (dict(plant="crane", duration=float("nan")), "duration"),
    (dict(plant="crane", sample_period=2.0), "sample_period"),
    (dict(plant="crane", start_position=0.2, goal_position=0.2), "goal_position"),
    (dict(plant="crane", uncertain_parameters=["L1", "L1"]), "uncertain_parameters"),
    (dict(plant="crane", method="zvd/cubic"), "method"),
    (dict(plant="crane", method="pid"), "method"),
    (dict(plant="joint", method="zvd"), "method"),
])
def test_resolve_request_names_the_bad_field(fields, named):
    with pytest.raises(InputError) as err:
        resolve_request(MotionRequest(**fields), SCENARIOS)
    assert err.value.field.startswith(named)


def test_resolve_request_defaults():
    r = resolve_request(MotionRequest("joint", uncertain_parameters=["k"]), SCENARIOS)
    assert (r.start, r.goal, r.duration, r.sample_period) == (0.1, 0.0, 3.75, 0.01)
    assert r.gamma == SCENARIOS["joint"].gamma and r.u_max is None and r.beta == 0.0


def test_failed_or_bad_request_carries_no_samples(planner):
    out = plan_motion(planner, MotionRequest("joint", max_input=0.05), SCENARIOS)
    assert not out.success and out.samples is None and "max_input" in out.message
    assert math.isnan(out.predicted_worst_residual)


def _back(s: TrajectorySamples) -> TrajectorySamples:
    """The mirror image of a move: from its goal back to its start."""
    return TrajectorySamples(s.t, s.positions[0] + s.positions[-1] - s.positions,
                             -s.velocities, -s.accelerations,
                             None if s.effort is None else -s.effort)


def test_plant_simulator_executes_a_plan_like_the_offline_simulation(planner):
    """The fixed-step plant driven by the rebuilt reference of the sampled plan matches
    solve_ivp on the exact plan (beam, m_p + 50 %, two-element simulated model)."""
    out = plan_motion(planner, MotionRequest("beam", uncertain_parameters=["m_p"]), SCENARIOS)
    assert out.success, out.message
    plant2 = make_plant("beam", elements=2)
    params = dict(out.plan.parameters, m_p=out.plan.parameters["m_p"] * 1.5)
    pv = plant2.parameter_vector(params)
    sim = PlantSimulator(plant2, pv, window=2.0)
    assert sim.submit(out.samples, "a") == "started"
    # the same move again would start at 0 while the plant will be at the goal
    with pytest.raises(InputError, match="starts at 0, the plant will be at 0.4"):
        sim.submit(out.samples, "again")
    assert sim.submit(_back(out.samples), "b").startswith("queued")
    finished = []
    while len(finished) < 2:
        finished += sim.step()
    first, second = finished
    assert (first.plan_id, second.plan_id) == ("a", "b")
    # offline: the planning model's plan, but simulated on the two-element plant
    plan = out.plan
    ref = sway_peaks(plant2, pv, plan, 2.0, "tip", compiled=False)  # solve_ivp, numpy
    assert first.figures['tip'].transient_peak == pytest.approx(ref["transient_peak"], rel=1e-3)
    assert first.figures['tip'].residual_peak == pytest.approx(ref["residual_peak"], rel=1e-2)
    assert sim.reset(0.0) == 0 and not sim.busy


def test_plant_simulator_refuses_unexecutable_trajectories():
    joint = make_plant("joint")
    sim = PlantSimulator(joint, joint.parameter_vector(), window=1.0)
    t = np.linspace(0, 1, 3)
    with pytest.raises(InputError, match="effort"):
        sim.submit(TrajectorySamples(t, t, t, t, None))
    with pytest.raises(InputError, match="time_from_start 0"):
        sim.submit(TrajectorySamples(t + 1, t, t, t, t))


def _ramp(start=0.0, n=5, duration=1.0):
    """Points of a smooth rest-to-rest move by 0.1 from ``start`` (positions, velocities,
    accelerations of 0.1 (10 s^3 - 15 s^4 + 6 s^5))."""
    t = np.linspace(0.0, duration, n)
    s = t / duration
    p = start + 0.1 * (10 * s**3 - 15 * s**4 + 6 * s**5)
    v = 0.1 * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    a = 0.1 * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return TrajectorySamples(t, p, v, a)


@pytest.mark.parametrize("change, words", [
    (dict(positions=lambda p: p + 0.1), "starts at 0.1, the plant will be at 0"),
    (dict(velocities=lambda v: v + 0.01), "starts with velocity 0.01"),
    (dict(t=lambda t: t[[0, 2, 1, 3, 4]]), "increase strictly (point 2"),
    (dict(t=lambda t: np.r_[t[:2], t[1], t[3:]]), "increase strictly (point 2"),
    (dict(accelerations=lambda a: np.r_[a[:3], np.nan, a[4:]]),
     "non-finite accelerations at point 3"),
    (dict(positions=lambda p: np.r_[p[:4], np.inf]), "non-finite positions at point 4"),
    (dict(t=lambda t: np.r_[t[:4], np.nan]), "non-finite time_from_start at point 4"),
], ids=["start", "moving", "order", "repeated time", "nan", "inf", "nan time"])
def test_plant_simulator_refuses_what_a_drive_would_not_run(change, words):
    """A trajectory that does not start where the plant stands (beyond start_tolerance,
    1 mm), does not start at rest, whose times do not increase strictly or whose values
    are not finite is refused with the reason, and nothing is queued."""
    crane = make_plant("crane")
    sim = PlantSimulator(crane, crane.parameter_vector(), window=1.0)
    good = _ramp()
    fields = {k: getattr(good, k) for k in ("t", "positions", "velocities", "accelerations")}
    for k, f in change.items():
        fields[k] = f(np.array(fields[k], float))
    with pytest.raises(InputError, match=re.escape(words)):
        sim.submit(TrajectorySamples(**fields))
    assert not sim.busy
    # within the tolerance it runs; the next one must start where this one ends
    assert sim.submit(_ramp(0.0009)) == "started"
    with pytest.raises(InputError, match="will be at 0.1009"):
        sim.submit(_ramp(0.0))
    assert sim.submit(_ramp(0.1009)).startswith("queued")
    sim.start_tolerance = 0.25  # the node's live start_tolerance
    assert sim.submit(_ramp(0.0)).startswith("queued")


def test_long_intervals_step_in_bounded_blocks():
    """A 20 ms interval of the crane needs 100 RK4 steps (tau = 2 ms): it runs as 13
    calls of the 8-step block, not one 100-step function, and lands where twenty 1 ms
    intervals (5 steps each) land."""
    from robust_traj.simulation import stepper
    plant = SCENARIOS["crane"].plant()
    pv = plant.parameter_vector(SCENARIOS["crane"].parameters)
    fp = stepper.FixedStepPlant(plant, pv)
    assert fp.substeps(0.02) == 100 and stepper.blocks(100) == (13, 8)
    assert stepper.blocks(5) == (1, 5)
    c = np.array([0.4, -3.0, 20.0, -150.0])  # v(s) on [0, 20 ms]
    x0 = plant.rest_state(0.0, pv)
    long = fp.advance(x0, c, 0.02)
    x = x0
    for k in range(20):
        s0 = 1e-3 * k  # the same cubic, re-expanded about s0
        ck = np.array([c[0] + s0 * (c[1] + s0 * (c[2] + s0 * c[3])),
                       c[1] + s0 * (2 * c[2] + 3 * s0 * c[3]), c[2] + 3 * s0 * c[3], c[3]])
        x = fp.advance(x, ck, 1e-3)
    assert np.max(np.abs(long - x)) <= 1e-9 * np.max(np.abs(x))
    assert np.max(np.abs(x - x0)) > 1e-6  # it moved
    assert all(k[2] <= stepper.MAX_BLOCK for k in stepper._ADVANCE)
    with pytest.raises(ValueError):
        stepper.advance_function(plant, stepper.MAX_BLOCK + 1)


def test_default_point_spacing_executes_like_1ms_points(planner):
    """The service's default spacing (move.sample_period, 10 ms) against 1 ms points of
    the same robust crane plan, both executed by the plant on its 1 ms grid: transient
    peak and worst perturbed residual agree within 1e-5 (measured: 0 and 1.5e-6)."""
    sc = SCENARIOS["crane"]
    assert sc.trajectory_sample_period == 0.01
    coarse = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"]),
                         SCENARIOS)
    fine = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"],
                                              sample_period=0.001), SCENARIOS)
    assert coarse.success and fine.success
    assert len(coarse.samples.t) == 301 and len(fine.samples.t) == 3001
    assert coarse.predicted_peak == pytest.approx(fine.predicted_peak, rel=1e-5)
    assert coarse.predicted_worst_residual == pytest.approx(fine.predicted_worst_residual,
                                                            rel=1e-5)


@pytest.mark.parametrize("name, robust, spacing", [
    ("crane", ["L1"], 0.01), ("beam", ["m_p"], 0.0025), ("joint", ["k"], 0.0075)])
def test_one_pass_execution_equals_stepping(planner, name, robust, spacing):
    """``finish_move`` (the predictions' path) gives the states, time and figures that
    calling ``step`` until the move is reported (the node's path) gives: spacings that
    split into 1 ms segments evenly (crane), unevenly (joint: 7.5 ms in 8 pieces) and
    not at all (beam: 2.5 ms in 3 pieces), a queued second move started from the first's
    end state."""
    out = plan_motion(planner, MotionRequest(name, uncertain_parameters=robust,
                                             sample_period=spacing), SCENARIOS)
    assert out.success, out.message
    plant = out.resolved.plant
    pv = plant.parameter_vector(dict(out.plan.parameters,
                                     **{robust[0]: out.plan.parameters[robust[0]] * 1.2}))
    sims = [PlantSimulator(plant, pv, window=1.5, initial_position=out.plan.start)
            for _ in range(2)]
    for sim in sims:
        sim.submit(out.samples, "a")
        sim.submit(_back(out.samples), "b")
    stepped = []
    while not stepped:
        stepped = sims[0].step()
    passed = sims[1].finish_move()
    assert passed.plan_id == stepped[0].plan_id == "a"
    assert sims[1].t == sims[0].t
    assert np.max(np.abs(sims[1].x - sims[0].x)) <= 1e-12 * np.max(np.abs(sims[0].x))
    # and where both end is where another integrator takes the same rebuilt reference
    # (DOP853 steps with h rho <= 0.25 from rest, not the plant's segments and RK4 steps;
    # it agrees with solve_ivp at rtol 1e-10 to 1e-9 here): measured 7e-12 (crane),
    # 2.7e-6 (beam: the plant's 1 ms RK4 steps on its 14 Hz mode), 2e-13 (joint) of max |x|
    T = out.samples.t[-1]
    run = simulate_compiled(plant, pv, SampledReference(out.samples, out.samples.effort
                                                        is not None),
                            T, t_end=T + 1.5, x0=plant.rest_state(out.plan.start, pv),
                            dt=1e-3, breakpoints=out.samples.t)
    assert run.t[-1] == pytest.approx(sims[0].t, abs=1e-9)
    assert np.max(np.abs(run.x[-1] - sims[0].x)) <= 1e-5 * np.max(np.abs(run.x))
    for sway, fig in stepped[0].figures.items():
        other = passed.figures[sway]
        assert other.samples == fig.samples
        assert (other.transient_peak, other.residual_peak) == (fig.transient_peak,
                                                                fig.residual_peak)
        assert other.transient_rms == pytest.approx(fig.transient_rms, rel=1e-12)
    # the queued move runs from where the first ended, by either path
    assert sims[0].active.plan_id == sims[1].active.plan_id == "b"
    assert sims[1].finish_move().figures[plant.cost_sway].residual_peak > 0



def test_shaped_baseline_through_the_service_body(planner):
    """method="zvd" returns the ZVD-shaped poly5 move, sampled exactly (goal reached at
    rest) and verified like a plan: its predictions (1 ms points, the plant's execution)
    match solve_ivp on the exact shaped profile within 0.2 % (transient) and 1 % (residual
    with L1 + 20 %); the robust plan beats it on both the transient and the worst
    residual at +-20 %."""
    from robust_traj.shaping.profiles import shaped_profile
    from robust_traj.simulation.simulate import simulate
    from robust_traj.models.modes import linearised_modes
    req = dict(plant="crane", uncertain_parameters=["L1"], sample_period=0.001)
    zvd = plan_motion(planner, MotionRequest(**req, method="zvd"), SCENARIOS)
    assert zvd.success, zvd.message
    assert "ZVD-shaped poly5" in zvd.message and zvd.resolved.as_request().method == "zvd/poly5"
    s = zvd.samples
    assert s.positions[-1] == pytest.approx(0.3, abs=1e-12) and abs(s.velocities[-1]) < 1e-12
    assert zvd.plan.cost == zvd.plan.effort > 0
    sc, plant = SCENARIOS["crane"], zvd.resolved.plant
    p0 = plant.parameter_vector(sc.parameters)
    ref = shaped_profile("poly5", "ZVD", linearised_modes(plant, p0), 0.3, 3.0)
    # effort: 1/2 int v^2 on a fine trapezoid grid
    tt = np.linspace(0.0, 3.0, 300001)
    assert zvd.plan.effort == pytest.approx(0.5 * trapezoid(ref.accel(tt) ** 2, tt),
                                            rel=1e-6)
    p1 = plant.parameter_vector(dict(sc.parameters, L1=0.47 * 1.2))
    for pv, key, figure, rel in ((p0, "transient_peak", zvd.predicted_peak, 2e-3),
                                 (p1, "residual_peak", zvd.perturbed["L1*1.2"], 1e-2)):
        sim = simulate(plant, pv, ref, 3.0, t_end=6.0, dt=5e-4, breakpoints=ref.breakpoints)
        sway = plant.sway_numeric(sim.x.T, "physical", pv)
        window = sim.t >= 3.0 if key == "residual_peak" else sim.t <= 3.0
        assert figure == pytest.approx(np.max(np.abs(sway[window])), rel=rel), key
    robust = plan_motion(planner, MotionRequest(**req), SCENARIOS)
    assert robust.predicted_peak < zvd.predicted_peak
    assert robust.predicted_worst_residual < zvd.predicted_worst_residual


@pytest.mark.parametrize("fields, named", [
    (dict(method="zvd", max_input=0.5), "max_input"),
    (dict(method="zvd", duration=2.4), "duration"),
    (dict(method="zvd", duration=3.0005), "duration"),
])
def test_shaped_baseline_refusals(planner, fields, named):
    """A shaper cannot respect a bound or fit its delay into a short move: refused."""
    out = plan_motion(planner, MotionRequest("crane", **fields), SCENARIOS)
    assert not out.success and out.samples is None and f"{named}:" in out.message


class CorruptingPlanner:
    """A real planner whose plans come back with the reference times 1.05 over the first
    half of the move: a plan that no longer ends at the goal, as a bug would leave it."""

    def __init__(self, planner):
        self.planner = planner

    def plan(self, *args, **kwargs):
        import dataclasses

        from scipy.interpolate import PPoly
        plan = self.planner.plan(*args, **kwargs)
        poly = plan.v_poly
        c = poly.c.copy()
        c[:, poly.x[:-1] < plan.duration / 2] *= 1.05
        return dataclasses.replace(plan, v_poly=PPoly(c, poly.x))


def test_verification_gate_refuses_a_corrupted_plan(planner):
    """The service body re-simulates every plan and refuses one that misses the goal,
    with the figures; the same request uncorrupted passes.  The reported end is the
    closed form of the lagged double integrator: with ``W = int v`` over the move, at the
    window's end ``x' = W`` and ``x = start + int int v + W window - tau W``."""
    req = MotionRequest("crane", uncertain_parameters=["L1"])
    good = plan_motion(planner, req, SCENARIOS)
    assert good.success, good.message
    corrupting = CorruptingPlanner(planner)
    bad = plan_motion(corrupting, req, SCENARIOS)
    assert not bad.success and bad.samples is None
    assert "did not verify" in bad.message and "from the goal 0.3" in bad.message, bad.message
    assert math.isnan(bad.predicted_worst_residual)
    plan = corrupting.plan(good.resolved.plant, good.plan.parameters, start=0.0, goal=0.3,
                           duration=3.0, robust=("L1",))
    v = plan.v_poly
    w = float(v.antiderivative(1)(3.0))
    window, tau = SCENARIOS["crane"].residual_window, good.plan.parameters["tau"]
    expected = float(v.antiderivative(2)(3.0)) + w * window - tau * w
    reported = float(re.search(r"ends at ([0-9.]+)", bad.message).group(1))
    assert reported == pytest.approx(expected, abs=2e-6)  # the message's 6 digits
    assert reported - 0.3 > 100 * Gate().goal_tolerance


@pytest.mark.parametrize("gate, named", [
    (dict(residual_tolerance=1e-8), "residual_tolerance 1e-08"),
    (dict(goal_tolerance=1e-13), "goal_tolerance"),
    (dict(rest_tolerance=1e-14), "rest_tolerance"),
], ids=["residual", "goal", "rest"])
def test_verification_gate_tolerances_are_the_limits(planner, gate, named):
    """Each tolerance is what decides: tightened below what a good plan reaches
    (residual/peak 7.5e-7, end errors 1.7e-11 m and 3.7e-12 m/s for the nominal crane),
    the plan is refused naming it."""
    out = plan_motion(planner, MotionRequest("crane"), SCENARIOS, gate=Gate(**gate))
    assert not out.success and named in out.message, out.message


def test_shaped_baselines_pass_the_gate_with_their_design_residual(planner):
    """An EI shaper leaves a residual on its own model by design (5 % of the unshaped
    move's): the shaped gate lets it through, the plans' would not."""
    req = MotionRequest("crane", uncertain_parameters=["L1"], method="ei")
    out = plan_motion(planner, req, SCENARIOS)
    assert out.success, out.message
    ratio = out.predicted_residual / out.predicted_peak
    assert 0.1 < ratio < Gate().shaped_residual_tolerance
    strict = plan_motion(planner, req, SCENARIOS,
                         gate=Gate(shaped_residual_tolerance=Gate().residual_tolerance))
    assert not strict.success and "shaped_residual_tolerance" in strict.message


def test_nominal_plan_reports_the_scenarios_perturbed_predictions(planner):
    """A nominal plan predicts what it leaves with the scenario's uncertain parameter at
    -+20 % too (the crane's L1: several mm, where the robust plan leaves under 2 mm)."""
    nominal = plan_motion(planner, MotionRequest("crane"), SCENARIOS)
    robust = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"]),
                         SCENARIOS)
    assert nominal.success and robust.success
    assert list(nominal.perturbed) == ["L1*0.8", "L1*1.2"] == list(robust.perturbed)
    assert nominal.predicted_worst_residual > 3 * robust.predicted_worst_residual
    assert nominal.predicted_worst_residual > 5e-3
    assert "worst residual at +-20 %" in nominal.message
