"""A trajectory replacing the running move mid-move (PlantSimulator.replace, ROS-free):
the spliced move is executed without a jump, ends at the new goal and is measured as one
move; a replacement that is late or does not join is refused with its code and leaves the
running move as it was."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robust_traj.errors import InputError
from robust_traj.models.scenarios import load_scenario
from robust_traj.simulation.plant_simulator import PlantSimulator, execute_spliced
from robust_traj.trajectory import refusals
from robust_traj.trajectory.sampling import TrajectorySamples

SC = load_scenario("crane")
PLANT = SC.plant()
PVALS = PLANT.parameter_vector(SC.parameters)
WINDOW = 3.0
SWITCH = 1.2  # s after the first move's start
DT = 0.01


def poly5(span=0.3, duration=3.0, start=0.0):
    t = np.linspace(0.0, duration, int(round(duration / DT)) + 1)
    s = t / duration
    return TrajectorySamples(t, start + span * (10 * s**3 - 15 * s**4 + 6 * s**5),
                             span * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration,
                             span * (60 * s - 180 * s**2 + 120 * s**3) / duration**2)


def poly5_accel(t, span=0.3, duration=3.0):
    s = t / duration
    return span * (60 * s - 180 * s**2 + 120 * s**3) / duration**2


def joining_quintic(p0, w0, a0, goal, duration):
    """Coefficients (c0..c5) of the quintic from (p0, w0, a0) at 0 to rest at ``goal``
    at ``duration``, built here from the conditions (not from the plant's rebuild)."""
    T = duration
    M = np.array([[1, T, T**2, T**3, T**4, T**5],
                  [0, 1, 2 * T, 3 * T**2, 4 * T**3, 5 * T**4],
                  [0, 0, 2, 6 * T, 12 * T**2, 20 * T**3]], float)
    known = np.array([p0, w0, a0 / 2])
    rhs = np.array([goal, 0.0, 0.0]) - M[:, :3] @ known
    rest = np.linalg.solve(M[:, 3:], rhs)
    return np.r_[known, rest]


def sample_quintic(c, duration):
    t = np.linspace(0.0, duration, int(round(duration / DT)) + 1)
    p = np.polynomial.polynomial.polyval(t, c)
    dc = np.polynomial.polynomial.polyder(c)
    return TrajectorySamples(t, p, np.polynomial.polynomial.polyval(t, dc),
                             np.polynomial.polynomial.polyval(
                                 t, np.polynomial.polynomial.polyder(dc)))


def second_move(goal=0.5, duration=2.5, dp=0.0, dw=0.0, at=SWITCH):
    """The replacement from the first move's reference state at ``at`` to ``goal``,
    with its first position and velocity moved by ``dp`` and ``dw``."""
    t = np.array([at])
    s = t / 3.0
    p = float(0.3 * (10 * s**3 - 15 * s**4 + 6 * s**5)[0])
    w = float((0.3 * (30 * s**2 - 60 * s**3 + 30 * s**4) / 3.0)[0])
    a = float(poly5_accel(at))
    c = joining_quintic(p + dp, w + dw, a, goal, duration)
    return c, sample_quintic(c, duration)


def simulator(**kwargs):
    return PlantSimulator(PLANT, PVALS, WINDOW, initial_position=0.0, **kwargs)


def run(sim):
    """Step to the end of the move's window: (times, states, finished moves)."""
    times, states, done = [sim.t], [sim.x.copy()], []
    while not done:
        done = sim.step()
        times.append(sim.t)
        states.append(sim.x.copy())
    return np.array(times), np.array(states), done


def test_a_replacement_mid_move_is_spliced_without_a_jump():
    """poly5 0 -> 0.3 m in 3 s replaced at 1.2 s by a quintic from its reference state
    there to rest at 0.5 m in 2.5 s: the plant ends at rest at 0.5 m; no step's state
    change per second around the switch is an outlier (its change from the step before
    is within the largest change elsewhere during the move); the end state agrees with
    solve_ivp of rhs_numeric driven by the spliced reference to 1e-6; the figures
    measure the whole spliced move (start 0, duration 3.7 s, window after it)."""
    sim = simulator()
    assert sim.submit(poly5(), "first", tag="t1") == "started"
    c2, second = second_move()
    cut = sim.replace(second, SWITCH, "second", tag="t2", replaces="first")
    assert (cut.plan_id, cut.tag, cut.start, cut.switch_time, cut.by_plan_id) == \
        ("first", "t1", 0.0, SWITCH, "second")
    assert sim.next_start == pytest.approx(0.5)
    times, states, (done,) = run(sim)
    pi, vi = PLANT.position_index, PLANT.velocity_index
    assert done.plan_id == "second" and done.tag == "t2"
    assert [r.plan_id for r in done.replaced] == ["first"]
    assert states[-1, pi] == pytest.approx(0.5, abs=1e-6)
    assert abs(states[-1, vi]) < 1e-6
    # no piece twice, none missing: time increases strictly, the switch is a step's end
    assert np.all(np.diff(times) > 0)
    assert np.min(np.abs(times - SWITCH)) < 1e-9
    assert np.all(_outliers(times, states) <= 1.01), _outliers(times, states)

    def v(t):
        if t < SWITCH:
            return poly5_accel(t)
        tt = min(t - SWITCH, 2.5)
        return np.polynomial.polynomial.polyval(
            tt, np.polynomial.polynomial.polyder(c2, 2))
    x = PLANT.rest_state(0.0, PVALS)
    for a, b in ((0.0, SWITCH), (SWITCH, SWITCH + 2.5)):
        x = solve_ivp(lambda t, y: PLANT.rhs_numeric(y, v(t), PVALS), (a, b), x,
                      rtol=1e-11, atol=1e-12, max_step=1e-2).y[:, -1]
    k = int(np.argmin(np.abs(times - (SWITCH + 2.5))))
    assert np.allclose(states[k], x, atol=1e-6), (states[k] - x)
    for f in done.figures.values():
        assert (f.start, f.window) == (0.0, WINDOW)
        assert f.duration == pytest.approx(SWITCH + 2.5)
        assert f.transient_samples == pytest.approx(3701, abs=2)
        assert f.residual_samples == pytest.approx(3001, abs=2)
    assert times[-1] == pytest.approx(SWITCH + 2.5 + WINDOW)


def _outliers(times, states):
    """Per state: the largest change of the state's rate between successive steps within
    3 ms of the switch, over the largest elsewhere during the move."""
    rate = np.diff(states, axis=0) / np.diff(times)[:, None]
    change = np.abs(np.diff(rate, axis=0))  # change k: between steps k and k+1
    moving = times[1:-1] <= SWITCH + 2.5
    near = np.abs(times[1:-1] - SWITCH) <= 0.003
    return change[near].max(axis=0) / (np.max(change[moving & ~near], axis=0) + 1e-300)


def test_the_jump_measure_sees_a_step_of_the_reference_acceleration():
    """The measure above is not vacuous: a replacement whose reference acceleration
    steps by 0.05 m/s^2 at the switch (position and velocity joined) makes the drive's
    lag state's rate change more than 4 times the largest change elsewhere (measured
    11.6 for the lag state a, 4.1 for th1's rate)."""
    sim = simulator()
    sim.submit(poly5())
    p, w, a = sim.active.reference.state(SWITCH)
    sim.replace(sample_quintic(joining_quintic(p, w, a + 0.05, 0.5, 2.5), 2.5), SWITCH)
    times, states, _ = run(sim)
    assert _outliers(times, states).max() > 4


def test_execute_spliced_is_what_stepping_measures():
    """execute_spliced (offline, one pass) gives the figures and end state of the same
    replacement stepped as the node does."""
    sim = simulator(strict=False)
    sim.submit(poly5())
    _, second = second_move()
    sim.replace(second, SWITCH)
    _, states, (stepped,) = run(sim)
    offline = execute_spliced(PLANT, PVALS, poly5(), SWITCH, second, WINDOW)
    assert np.allclose(offline.end_state, states[-1], rtol=0, atol=1e-12)
    for name, f in offline.figures.items():
        g = stepped.figures[name]
        assert f.duration == pytest.approx(g.duration)
        assert f.transient_peak == pytest.approx(g.transient_peak, rel=1e-12)
        assert f.residual_peak == pytest.approx(g.residual_peak, rel=1e-12)
        assert f.samples == g.samples


def _unreplaced_end():
    sim = simulator()
    sim.submit(poly5())
    return run(sim)[1][-1]


def _started(t_now=0.5, queue=False):
    sim = simulator()
    sim.submit(poly5(), "first")
    if queue:
        sim.submit(poly5(span=-0.3, start=0.3), "back")
    while sim.t < t_now - 1e-9:
        sim.step()
    return sim


TOL = 1e-3  # the default start_tolerance
REFUSED = [
    ("late", lambda: (_started(0.5), second_move(at=0.4)[1], 0.4, {}), refusals.LATE,
     r"switch time 0\.4 s has passed: the plant is at 0\.5\d* s"),
    ("position off", lambda: (_started(), second_move(dp=10 * TOL)[1], SWITCH, {}),
     refusals.NOT_JOINING, r"starts at position 0\.1052\d*, velocity 0\.1728; the running "
                           r"move's reference at the switch \(1\.2 s\) is at 0\.0952"),
    ("velocity off", lambda: (_started(), second_move(dw=10 * TOL)[1], SWITCH, {}),
     refusals.NOT_JOINING, r"a drive would jump"),
    ("another plan runs", lambda: (_started(), second_move()[1], SWITCH,
                                   {"replaces": "other"}),
     refusals.NOT_JOINING, r"replaces plan other, but the running move is plan first"),
    ("queued behind", lambda: (_started(queue=True), second_move()[1], SWITCH, {}),
     refusals.NOT_JOINING, r"1 move\(s\) are queued behind the running move"),
    ("after the end", lambda: (_started(), second_move(at=3.0)[1], 3.5, {}),
     refusals.NOT_JOINING, r"not inside the running move"),
]


@pytest.mark.parametrize("name, make, code, words", REFUSED, ids=[r[0] for r in REFUSED])
def test_a_replacement_that_cannot_join_is_refused_and_the_move_runs_on(name, make, code,
                                                                        words):
    """Late (switch 0.4 s at 0.5 s), 10 start_tolerance off in position or velocity,
    naming another running plan, with a move queued behind, switching after the end:
    each refused with its code, and the running move ends where it would have."""
    sim, samples, switch, kwargs = make()
    with pytest.raises(refusals.Refusal, match=words) as info:
        sim.replace(samples, switch, "second", **kwargs)
    assert info.value.code == code
    _, states, done = run(sim)
    assert done[0].plan_id == "first" and not done[0].replaced
    if name != "queued behind":
        assert np.allclose(states[-1], _unreplaced_end(), rtol=0, atol=1e-12)


def test_no_running_move_and_the_points_checks():
    """Without a running move: NOT_JOINING; a replacement that does not end at rest is
    refused NOT_AT_REST, one with inconsistent points INCONSISTENT (its first point need
    not be at rest)."""
    sim = simulator()
    _, second = second_move()
    with pytest.raises(refusals.Refusal, match="no move is running") as info:
        sim.replace(second, 1.0)
    assert info.value.code == refusals.NOT_JOINING
    sim = _started()
    runaway = TrajectorySamples(second.t, second.positions,
                                np.r_[second.velocities[:-1], 1.0], second.accelerations)
    with pytest.raises(InputError) as info:
        sim.replace(runaway, SWITCH)
    assert refusals.code_of(info.value) == refusals.NOT_AT_REST
    spike = TrajectorySamples(second.t, np.r_[second.positions[:100], 9.0,
                                              second.positions[101:]],
                              second.velocities, second.accelerations)
    with pytest.raises(InputError) as info:
        sim.replace(spike, SWITCH)
    assert refusals.code_of(info.value) == refusals.INCONSISTENT


def test_a_torque_driven_plant_joins_on_the_motor_coordinate():
    """The joint (torque-driven): a replacement whose first position is 10
    start_tolerance off the running points' quintic (the motor coordinate) at the switch
    is refused NOT_JOINING; one on it is spliced in (the torque may step)."""
    sc = load_scenario("joint")
    joint = sc.plant()
    sim = PlantSimulator(joint, joint.parameter_vector(sc.parameters), 1.0,
                         initial_position=0.0, strict=False)
    first = poly5(span=0.2, duration=2.0)
    first.effort = np.zeros_like(first.t)
    sim.submit(first, "first")
    p, w, a = sim.active.reference.state(1.0)
    for dp, ok in ((10 * TOL, False), (0.0, True)):
        second = sample_quintic(joining_quintic(p + dp, w, a, 0.3, 1.5), 1.5)
        second.effort = np.full_like(second.t, 0.1)
        if ok:
            assert sim.replace(second, 1.0, "second").switch_time == 1.0
        else:
            with pytest.raises(refusals.Refusal, match="a drive would jump") as info:
                sim.replace(second, 1.0, "second")
            assert info.value.code == refusals.NOT_JOINING
    assert sim.finish_move().plan_id == "second"
