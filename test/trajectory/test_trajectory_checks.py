"""The checks a plant makes before it runs trajectory points (ROS-free): the last point at
rest, points that agree with each other, the machine's limits at the points and between
them, the number of points; the planner's own trajectories pass them with margin."""
import re

import numpy as np
import pytest

from robust_traj.errors import InputError
from robust_traj.models.scenarios import load_scenario
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest
from robust_traj.simulation.plant_simulator import PlantSimulator
from robust_traj.trajectory.checks import (MAX_POINTS, Limits, check_consistency,
                                           check_count, consistency, cubic_extremes,
                                           scenario_limits)
from robust_traj.trajectory.rebuild import SampledReference
from robust_traj.trajectory.sampling import TrajectorySamples

SCENARIOS = {n: load_scenario(n) for n in ("crane", "beam", "joint")}


def poly5(span=0.3, duration=3.0, n=301, start=0.0):
    """Points of the rest-to-rest quintic ``start + span (10 s^3 - 15 s^4 + 6 s^5)``."""
    t = np.linspace(0.0, duration, n)
    s = t / duration
    p = start + span * (10 * s**3 - 15 * s**4 + 6 * s**5)
    w = span * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    a = span * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return TrajectorySamples(t, p, w, a)


def simulator(name="crane", limits=None, start=None):
    sc = SCENARIOS[name]
    plant = sc.plant()
    return PlantSimulator(plant, plant.parameter_vector(sc.parameters), 1.0,
                          initial_position=sc.start if start is None else start,
                          limits=scenario_limits(sc) if limits is None else limits)


def with_(s: TrajectorySamples, **changes) -> TrajectorySamples:
    fields = {k: None if getattr(s, k) is None else np.array(getattr(s, k), float)
              for k in ("t", "positions", "velocities", "accelerations", "effort")}
    for k, f in changes.items():
        fields[k] = f(fields[k])
    return TrajectorySamples(**fields)


def refused(sim, samples, words):
    with pytest.raises(InputError) as info:
        sim.submit(samples)
    assert re.search(words, str(info.value)), str(info.value)
    assert not sim.busy
    return str(info.value)


# The planner's trajectories: measured worst (e_w, e_p) over the tolerances, all of
# crane/beam/beam5/joint x robust/nominal/bounded/smooth/zv/zvd/shortest x 1 ms/10 ms/0.1 s
# that verify: 0.26 and 0.078 (crane bounded, 0.1 s).  Here a spread of them.
PLANS = [
    ("crane", dict(uncertain_parameters=["L1"]), 0.01),
    ("crane", dict(uncertain_parameters=["L1"], max_input=0.365), 0.1),
    ("crane", dict(uncertain_parameters=["L1"], smooth=True), 0.001),
    ("crane", dict(method="zvd"), 0.1),
    ("beam", dict(), 0.1),
    ("beam", dict(uncertain_parameters=["m_p"]), 0.001),
    ("beam", dict(method="zvd"), 0.01),
    ("joint", dict(uncertain_parameters=["k"]), 0.01),
    ("joint", dict(), 0.1),
]


@pytest.mark.parametrize("name, fields, dt", PLANS,
                         ids=[f"{n}-{'-'.join(f) or 'nominal'}-{dt:g}" for n, f, dt in PLANS])
def test_planner_trajectories_pass_with_margin(planner, name, fields, dt):
    """The planner's trajectories agree within a quarter of the consistency tolerance
    (margin 3.9 at the worst measured), stay within the scenario's default limits with
    their rebuilt reference, and the plant accepts them; a +10 m position spike, a
    velocity point off by 20 % of the peak velocity (or 10 % of the move over a 0.1 s
    interval: 2.5 times the tolerance 4 h A) at one point are refused naming that point."""
    out = plan_motion(planner, MotionRequest(name, sample_period=dt, **fields), SCENARIOS)
    assert out.success, out.message
    s = out.samples
    rw, rp = consistency(s)
    assert rw.max() < 0.3 and rp.max() < 0.1, (rw.max(), rp.max())
    assert simulator(name).submit(s) == "started"
    j = len(s.t) // 2
    spike = with_(s, positions=lambda p: p + 10.0 * (np.arange(len(p)) == j))
    refused(simulator(name), spike, rf"inconsistent points: the position changes by "
                                    rf"(9\.9|10\.)\d* from point {j - 1} to point {j} ")
    # a velocity point off by 2.5 times the tolerance 4 h A (and at least 20 % of the peak)
    h = float(s.t[1] - s.t[0])
    dw = max(0.2 * np.max(np.abs(s.velocities)), 10 * h * np.max(np.abs(s.accelerations)))
    off = with_(s, velocities=lambda w: w + dw * (np.arange(len(w)) == j))
    refused(simulator(name, Limits()), off, rf"inconsistent points: .* to point {j} ")


def test_a_move_that_does_not_end_at_rest_is_refused():
    """A poly5 whose last point has velocity 1 m/s (it would coast for ever) and one whose
    last acceleration exceeds end_acceleration_tolerance are refused naming the last
    point; a last velocity within start_tolerance (1 mm/s) is accepted."""
    good = poly5()
    moving = with_(good, velocities=lambda w: np.r_[w[:-1], 1.0])
    refused(simulator(), moving, r"does not end at rest: velocity 1 at the last point 300 "
                                 r"\(t = 3 s\) \(tolerance 0\.001\)")
    assert simulator().submit(with_(good, velocities=lambda w: np.r_[w[:-1], 9e-4]))
    stepped = with_(good, accelerations=lambda a: np.r_[a[:-1], 0.05])
    strict = Limits(end_acceleration=0.01)
    refused(simulator(limits=strict), stepped, r"acceleration 0\.05 at the last point 300")
    # by default the last point may step to zero like the planner's plans do (<= 2 m/s^2)
    assert simulator().submit(stepped) == "started"
    assert Limits().end_tolerance == np.inf and strict.end_tolerance == 0.01


def test_the_hostile_spike_is_refused_at_its_point():
    """The user's +10 m position spike at one point of a 0.3 m move: refused as
    inconsistent at that point, before any limit."""
    spike = with_(poly5(), positions=lambda p: np.r_[p[:150], p[150] + 10.0, p[151:]])
    msg = refused(simulator(), spike, r"point 150 \(t = 1\.5 s\)")
    assert "inconsistent" in msg
    # without the agreement check the travel limit would still refuse it
    with pytest.raises(InputError, match=r"position 10\.15 m at point 150 .*position_max 0\.8"):
        from robust_traj.trajectory.checks import check_limits
        check_limits(spike, scenario_limits(SCENARIOS["crane"]), units=("m", "", "", ""))


@pytest.mark.parametrize("samples, limits, words", [
    (poly5(span=1.0, duration=3.0), {}, r"position 0\.80\d* m at point \d+ .* beyond "
                                        r"position_max 0\.8"),
    (poly5(span=-0.6, duration=3.0), {}, r"position -0\.50\d* m at point \d+ .* beyond "
                                         r"position_min -0\.5"),
    (poly5(span=0.3, duration=0.9, n=91), {}, r"velocity 0\.6\d* m/s at point \d+ .* beyond "
                                              r"velocity_max 0\.6 \(\|velocity\|\)"),
    (poly5(span=0.1, duration=0.5, n=51), {}, r"acceleration 2\.\d+ m/s\^2 at point \d+ "
                                              r".* beyond acceleration_max 2 "),
    (poly5(), dict(velocity_max=0.1), r"velocity 0\.10\d* m/s at point \d+"),
    # between points only: 0.1 s points of a move whose quintics overshoot them
    (poly5(span=0.3, duration=3.0, n=4), dict(acceleration_max=0.18),
     r"acceleration 0\.19\d* m/s\^2 between point 0 and 1 \(rebuilt reference\)"),
    (poly5(span=0.3, duration=3.0, n=4), dict(velocity_max=0.16),
     r"velocity 0\.18\d* m/s between point 1 and 2 \(rebuilt reference\)"),
], ids=["travel max", "travel min", "velocity", "acceleration", "velocity -p",
        "acceleration between", "velocity between"])
def test_limits_refuse_points_and_the_reference_between_them(samples, limits, words):
    """A point beyond the travel range, |velocity| or |acceleration| (the scenario's
    defaults, or overridden), or the rebuilt reference beyond them between points, is
    refused naming the point (or interval), the value and the limit."""
    lim = scenario_limits(SCENARIOS["crane"], **limits)
    refused(simulator(limits=lim, start=float(samples.positions[0])), samples, words)


def test_rebuilt_position_between_points_is_checked():
    """Points of an out-and-back move ``0.2 sin^2(pi t / 2)`` at t = 0, 0.8, 1.2, 2 s all
    within a travel limit of 0.195 m, whose quintic between points 1 and 2 reaches
    0.2 m, are refused naming that interval."""
    from robust_traj.trajectory.checks import check_limits
    t = np.array([0.0, 0.8, 1.2, 2.0])
    w0 = np.pi / 2
    s = TrajectorySamples(t, 0.2 * np.sin(w0 * t)**2, 0.2 * w0 * np.sin(2 * w0 * t),
                          0.4 * w0**2 * np.cos(2 * w0 * t))
    assert np.max(s.positions) < 0.195
    lim = scenario_limits(SCENARIOS["crane"], position_max=0.195)
    with pytest.raises(InputError, match=r"position 0\.19\d* m between point 1 and 2"):
        check_limits(s, lim, SampledReference(s, False), units=("m", "m/s", "m/s^2", ""))


def test_joint_effort_limit_and_rest():
    """The torque-driven joint: its effort beyond effort_max at a point, and its cubic
    spline beyond it between points, are refused; its last point must be at rest on the
    motor side (q1's velocity)."""
    t = np.linspace(0.0, 2.0, 5)
    zeros = np.zeros(5)
    joint = lambda e, **lim: simulator("joint", scenario_limits(SCENARIOS["joint"], **lim),
                                       start=0.0)
    s = TrajectorySamples(t, zeros, zeros, zeros, np.array([0.0, 2.0, 0.0, -2.0, 0.0]))
    refused(joint(s, effort_max=1.5), s, r"effort 2 Nm at point 1 .* effort_max 1\.5")
    # the not-a-knot spline through 0, 2, 0, -2, 0 overshoots 2 between the points
    ref = SampledReference(s, True)
    assert np.max(ref(np.linspace(0, 2, 2001))) > 2.05
    refused(joint(s, effort_max=2.01), s, r"effort 2\.\d+ Nm between point 0 and 1")
    moving = TrajectorySamples(t, zeros, np.r_[zeros[:-1], 0.5], zeros, zeros)
    refused(joint(moving), moving, r"does not end at rest: velocity 0\.5")


def test_too_many_points():
    """More than max_points (default 20000) points are refused naming the limit."""
    check_count(MAX_POINTS, MAX_POINTS)
    with pytest.raises(InputError, match="has 20001 points, more than max_points = 20000"):
        check_count(20001, MAX_POINTS)
    s = poly5(duration=20.0, n=20001)
    refused(simulator(), s, "more than max_points = 20000")
    assert simulator(limits=Limits(max_points=20001)).submit(s) == "started"


def test_consistency_tolerance_is_above_any_motion_within_the_points_acceleration():
    """Points sampled from any motion whose acceleration stays within the points' largest
    |a| agree (|e_w| <= 2 h A, |e_p| <= 7/6 h^2 A: half the tolerances): a bang-bang
    acceleration switching mid-interval, at 10 ms and 0.1 s."""
    for h in (0.01, 0.1):
        t = np.arange(0.0, 1.0 + h / 2, h)
        ts = 0.503  # switch inside an interval
        a = np.where(t < ts, 1.0, -1.0)
        w = np.where(t < ts, t, 2 * ts - t)
        p = np.where(t < ts, t**2 / 2, ts**2 / 2 + ts * (t - ts) - (t - ts)**2 / 2)
        rw, rp = consistency(TrajectorySamples(t, p, w, a))
        assert rw.max() <= 0.5 + 1e-9 and rp.max() <= 7 / 12 + 1e-9
        check_consistency(TrajectorySamples(t, p, w, a))


def test_cubic_extremes_are_exact():
    """The closed-form extremes of random cubics on [0, h] match a dense evaluation."""
    rng = np.random.default_rng(1)
    c = rng.normal(size=(200, 4)) * np.array([1, 10, 100, 1000])
    c[:5, 3] = 0.0  # quadratics
    c[5:8, 2:] = 0.0  # lines
    h = rng.uniform(0.001, 0.2, size=200)
    lo, hi = cubic_extremes(c, h)
    s = np.linspace(0, 1, 20001)[None, :] * h[:, None]
    v = c[:, :1] + s * (c[:, 1:2] + s * (c[:, 2:3] + s * c[:, 3:4]))
    # never inside the dense grid's values, and above them by no more than its spacing
    assert np.all(hi >= v.max(axis=1) - 1e-12) and np.all(lo <= v.min(axis=1) + 1e-12)
    assert np.max(hi - v.max(axis=1)) < 1e-8 and np.max(v.min(axis=1) - lo) < 1e-8
