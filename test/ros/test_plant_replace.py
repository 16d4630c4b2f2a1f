"""A trajectory that replaces the running move of a real plant_node process (the
joint_trajectory_controller convention: a header.stamp inside the running move is the
switch time; or a plan whose resolved request re-plans from the running plan), and the
status codes a client acts on without reading the message."""
import numpy as np
import pytest
from scipy.optimize import brentq

from robust_traj.models.scenarios import load_scenario
from robust_traj.ros.convert import seconds, trajectory_msg
from robust_traj.trajectory.sampling import TrajectorySamples
from test_plant_refusals import Plant

pytestmark = pytest.mark.ros

SPAN, DURATION = 0.3, 6.0  # the first move: poly5 0 -> 0.3 m in 6 s
SECOND = 3.0  # s: the replacement's duration, to 0.5 m
TAU = load_scenario("crane").parameters["tau"]
DT = 0.01


def poly5_state(t, span=SPAN, duration=DURATION, start=0.0):
    s = np.clip(np.asarray(t, float) / duration, 0.0, 1.0)
    return (start + span * (10 * s**3 - 15 * s**4 + 6 * s**5),
            span * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration,
            span * (60 * s - 180 * s**2 + 120 * s**3) / duration**2)


def poly5(span=SPAN, duration=DURATION, start=0.0):
    t = np.linspace(0.0, duration, int(round(duration / DT)) + 1)
    return TrajectorySamples(t, *poly5_state(t, span, duration, start))


def joining(p0, w0, a0, goal=0.5, duration=SECOND):
    """Points of the quintic from (p0, w0, a0) to rest at ``goal``."""
    T = duration
    M = np.array([[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4],
                  [6 * T, 12 * T**2, 20 * T**3]])
    rest = np.linalg.solve(M, [goal - p0 - w0 * T - a0 * T**2 / 2, -w0 - a0 * T, -a0])
    c = np.r_[p0, w0, a0 / 2, rest]
    P = np.polynomial.polynomial
    t = np.linspace(0.0, T, int(round(T / DT)) + 1)
    return TrajectorySamples(t, P.polyval(t, c), P.polyval(t, P.polyder(c)),
                             P.polyval(t, P.polyder(c, 2)))


def time_msg(t: float):
    from builtin_interfaces.msg import Time
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    # at 1x real time: the client computes switch times on the plant's clock
    p = Plant(tmp_path_factory.mktemp("replace"), "rate_factor:=1.0",
              "residual_window:=1.0")
    yield p
    code = p.close()
    assert code == 0, p.proc.output()


def reset(plant):
    from std_srvs.srv import Trigger
    assert plant.client.call(Trigger, "reset", Trigger.Request()).success


def start_move(plant, plan_id):
    """Reset, send the first move (stamp zero) and return its start on the plant's clock
    (absolute s), from a joint state 0.3 s or more into it: the reference position there
    is y + tau y' (the lagged drive), which the poly5 reaches at one time only."""
    reset(plant)
    seen = len(plant.states)
    plant.pub.publish(trajectory_msg(poly5(), "cart", frame_id=plan_id))

    def moved():
        for js in plant.states[seen:]:
            i = js.name.index("cart")
            p = js.position[i] + TAU * js.velocity[i]
            # (a joint state at rest from before the reset may arrive after it)
            if js.velocity[i] > 1e-4 and 2e-3 < p < SPAN - 2e-3:
                return seconds(js.header.stamp) - brentq(
                    lambda s: poly5_state(s)[0] - p, 0.0, DURATION, xtol=1e-12)
        return None
    start = plant.client.spin(moved, 30)
    assert start is not None, plant.proc.output()
    return start


def summary_of(plant, plan_id, status=None, timeout=30.0):
    return plant.client.spin(lambda: next(
        (m for m in plant.summaries if m.plan_id == plan_id
         and (status is None or m.status == status)), None), timeout)


def test_a_move_replaced_at_its_stamp_ends_at_the_new_goal_without_a_jump(plant):
    """poly5 0 -> 0.3 m in 6 s, replaced 2.5 s after its start (stamped on the plant's
    clock, at least a second ahead) by a quintic from the reference's state there to
    rest at 0.5 m in 3 s: the first execution is "replaced" (REPLACED, its duration 2.5
    s), the second "done" (DONE) over the spliced move (5.5 s from the first's start,
    naming the execution it replaced), the cart ends at 0.5 m, and no change of the
    cart's velocity between successive joint states around the switch exceeds the
    largest elsewhere during the move."""
    from robust_traj_interfaces.msg import MoveSummary
    start = start_move(plant, "first")
    switch = 2.5
    assert seconds(plant.states[-1].header.stamp) < start + switch - 1.0
    second = joining(*(float(v) for v in poly5_state(switch)))
    plant.pub.publish(trajectory_msg(second, "cart", stamp=time_msg(start + switch),
                                     frame_id="second"))
    cut = summary_of(plant, "first")
    assert cut is not None and cut.status == "replaced", (cut, plant.proc.output())
    assert cut.status_code == MoveSummary.REPLACED
    assert cut.duration == pytest.approx(switch, abs=1e-6)
    done = summary_of(plant, "second", timeout=30)
    assert done is not None and done.status == "done", (done, plant.proc.output())
    assert done.status_code == MoveSummary.DONE
    assert f"replaced execution {cut.execution_id} (plan first) at t = " in done.message
    assert done.start_time == pytest.approx(cut.start_time)
    assert done.duration == pytest.approx(switch + SECOND, abs=1e-6)
    plant.client.spin(lambda: abs(plant.position() - 0.5) < 1e-6, 5)
    assert plant.position() == pytest.approx(0.5, abs=1e-6)
    t0 = seconds(done.header.stamp) - done.duration - done.residual_window
    js = [(seconds(m.header.stamp) - t0, m.position[m.name.index("cart")])
          for m in plant.states if t0 <= seconds(m.header.stamp) <= t0 + done.duration]
    t, p = np.array(js).T
    rate = np.diff(p) / np.diff(t)
    change = np.abs(np.diff(rate)) / np.diff(t)[1:]
    mid = t[1:-1]
    # the three joint states nearest the switch (sensor-data QoS may lose some: the
    # rates are per second of their own stamps)
    near = np.isin(np.arange(len(mid)), np.argsort(np.abs(mid - switch))[:3])
    assert np.abs(mid[near] - switch).max() < 0.1 and (~near).sum() > 100, mid[near]
    assert change[near].max() <= 1.5 * change[~near].max(), \
        (change[near].max(), change[~near].max())


def test_late_and_discontinuous_replacements_are_refused_and_the_move_runs_on(plant):
    """While a move runs: a replacement stamped at a time already passed is refused
    LATE; one starting 5 cm from the reference at its switch NOT_JOINING; the running
    move then finishes unchanged ("done", at 0.3 m)."""
    from robust_traj_interfaces.msg import MoveSummary
    start = start_move(plant, "runs")
    late = joining(*(float(v) for v in poly5_state(0.1)))
    plant.pub.publish(trajectory_msg(late, "cart", stamp=time_msg(start + 0.1),
                                     frame_id="late"))
    p, w, a = (float(v) for v in poly5_state(3.0))
    off = joining(p + 0.05, w, a)
    plant.pub.publish(trajectory_msg(off, "cart", stamp=time_msg(start + 3.0),
                                     frame_id="off"))
    got = summary_of(plant, "late")
    assert got is not None and got.status_code == MoveSummary.LATE, got
    assert "has passed" in got.message
    got = summary_of(plant, "off")
    assert got is not None and got.status_code == MoveSummary.NOT_JOINING, got
    assert "a drive would jump" in got.message
    done = summary_of(plant, "runs", timeout=30)
    assert done is not None and done.status == "done" and not done.message, done
    plant.client.spin(lambda: abs(plant.position() - SPAN) < 1e-6, 5)
    assert plant.position() == pytest.approx(SPAN, abs=1e-6)


def test_a_replan_digest_replaces_its_running_plan(plant):
    """A Plan whose resolved request has from_plan_id "base" and from_time 2.5 s: its
    trajectory (stamp zero) replaces the running move of plan base at its start + 2.5 s
    (the base execution "replaced" at 2.5 s, the re-plan "done" at 0.5 m); while another
    plan's move runs it is refused NOT_JOINING naming that plan."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from robust_traj_interfaces.msg import MoveSummary, Plan
    qos = QoSProfile(depth=5, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
    pub = plant.client.node.create_publisher(Plan, "plans", qos)
    plan = Plan(plan_id="replan", sway_name="theta1")
    plan.resolved.plant = "crane"
    plan.resolved.from_plan_id = "base"
    plan.resolved.from_time = 2.5
    pub.publish(plan)
    second = joining(*(float(v) for v in poly5_state(2.5)))
    start_move(plant, "other")
    plant.client.spin(lambda: False, 0.5)  # the plan delivered
    plant.pub.publish(trajectory_msg(second, "cart", frame_id="replan"))
    got = summary_of(plant, "replan")
    assert got is not None and got.status_code == MoveSummary.NOT_JOINING, got
    assert "replaces plan base, but the running move is plan other" in got.message
    plant.summaries.clear()
    start_move(plant, "base")
    plant.pub.publish(trajectory_msg(second, "cart", frame_id="replan"))
    cut = summary_of(plant, "base")
    assert cut is not None and cut.status == "replaced", (cut, plant.proc.output())
    assert cut.duration == pytest.approx(2.5, abs=1e-6)
    done = summary_of(plant, "replan", timeout=30)
    assert done is not None and done.status_code == MoveSummary.DONE, done
    assert done.has_prediction
    plant.client.spin(lambda: abs(plant.position() - 0.5) < 1e-6, 5)
    assert plant.position() == pytest.approx(0.5, abs=1e-6)


def test_status_codes_tell_the_refusals_apart(plant):
    """By status_code alone: a trajectory for another joint is WRONG_PLANT, one starting
    elsewhere START_MISMATCH, a point with two positions INVALID (as ros2_control: one
    value per joint), one not ending at rest NOT_AT_REST."""
    from robust_traj_interfaces.msg import MoveSummary
    reset(plant)
    cases = {"wrong-joint": (trajectory_msg(poly5(), "trolley", frame_id="wrong-joint"),
                             MoveSummary.WRONG_PLANT),
             "elsewhere": (trajectory_msg(poly5(start=0.1), "cart", frame_id="elsewhere"),
                           MoveSummary.START_MISMATCH)}
    two = trajectory_msg(poly5(), "cart", frame_id="two-positions")
    two.points[3].positions = [0.0, 0.0]
    cases["two-positions"] = (two, MoveSummary.INVALID)
    s = poly5()
    runaway = TrajectorySamples(s.t, s.positions, np.r_[s.velocities[:-1], 1.0],
                                s.accelerations)
    cases["runaway"] = (trajectory_msg(runaway, "cart", frame_id="runaway"),
                        MoveSummary.NOT_AT_REST)
    for msg, _ in cases.values():
        plant.pub.publish(msg)
    for name, (_, code) in cases.items():
        got = summary_of(plant, name)
        assert got is not None and got.status == "refused", (name, got)
        assert got.status_code == code, (name, got.status_code, got.message)
    two_msg = summary_of(plant, "two-positions").message
    assert "every point needs one value in 'positions' (one joint): point 3 has 2" in two_msg


ECHO_BOUND = 2000  # characters: a log line or summary text that echoes user input


def test_a_megabyte_plan_id_and_100000_joint_names_give_short_lines(plant):
    """User input echoed by a real plant: a move whose plan id (header.frame_id) is 1 MB,
    replaced at its stamp by another with a 1 MB id, a trajectory with 100 000 joint
    names and one with a 1 MB id that does not end at rest.  The moves run ("replaced",
    "done"), the two others are refused (WRONG_PLANT; START_MISMATCH); every line the node
    logged and every summary's message stays below ECHO_BOUND characters, each summary's
    plan_id is the id cut to 256 characters (the longest a plant remembers), and the node
    still runs and resets.  Before the cut, the refusal's and the summaries' log lines
    were 1 000 174 characters long."""
    from robust_traj.errors import clip
    from robust_traj_interfaces.msg import MoveSummary
    big = {k: k * 1_000_000 for k in "abc"}
    cut = {k: clip(v, 256) for k, v in big.items()}
    start = start_move(plant, big["a"])
    switch = 2.5
    assert seconds(plant.states[-1].header.stamp) < start + switch - 1.0
    second = joining(*(float(v) for v in poly5_state(switch)))
    plant.pub.publish(trajectory_msg(second, "cart", stamp=time_msg(start + switch),
                                     frame_id=big["b"]))
    names = trajectory_msg(poly5(), "cart", frame_id="many-names")
    names.joint_names = [f"joint{k}" for k in range(100_000)]
    plant.pub.publish(names)
    s = poly5()
    runaway = TrajectorySamples(s.t, s.positions, np.r_[s.velocities[:-1], 1.0],
                                s.accelerations)
    plant.pub.publish(trajectory_msg(runaway, "cart", frame_id=big["c"]))
    got = {"many-names": summary_of(plant, "many-names"), "c": summary_of(plant, cut["c"]),
           "a": summary_of(plant, cut["a"], "replaced"),
           "b": summary_of(plant, cut["b"], "done", timeout=30)}
    assert all(m is not None for m in got.values()), (got, plant.proc.output()[-3000:])
    assert got["many-names"].status_code == MoveSummary.WRONG_PLANT
    assert "more characters" in got["many-names"].message
    assert got["c"].status == "refused"  # START_MISMATCH here: the moves end at 0.5 m
    assert "more characters" in got["b"].message  # it names the replaced plan, cut
    for m in got.values():
        assert len(m.message) < ECHO_BOUND and len(m.plan_id) < 300, (m.status, m.message)
    assert plant.proc.proc.poll() is None
    reset(plant)
    lines = plant.proc.output().splitlines()
    longest = max(len(line) for line in lines)
    print(f"longest of {len(lines)} log lines: {longest} characters")
    assert longest < ECHO_BOUND, [line[:120] for line in lines if len(line) >= ECHO_BOUND]
    for k in "ab":  # the refusal, the start, the replacement and the done lines name them
        assert sum(cut[k][:200] in line for line in lines) >= 2, k


def test_at_1x_real_time_nothing_is_reported_as_lagging(plant):
    """This module's plant runs at 1x real time, at rest between the moves above and
    during them: its log never says it cannot keep up (at rest nothing is late)."""
    assert "cannot keep up" not in plant.proc.output()
