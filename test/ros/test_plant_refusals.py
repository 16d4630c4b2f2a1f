"""A hostile user against a real plant_node process: trajectories no drive should run are
refused on /move_summary with the point and the reason, and the cart does not move; the
plant's memory stays bounded however large the Plan messages it receives; a parameter
that does not apply stops it at start-up."""
import subprocess
import time

import numpy as np
import pytest

from robust_traj.ros.processes import BIN
from ros_support import ROOT, ClientNode, NodeProcess, pick_domain_id, ros_env

pytestmark = pytest.mark.ros


def poly5(span=0.3, duration=3.0, dt=0.01, start=0.0):
    from robust_traj.trajectory.sampling import TrajectorySamples
    t = np.linspace(0.0, duration, int(round(duration / dt)) + 1)
    s = t / duration
    return TrajectorySamples(t, start + span * (10 * s**3 - 15 * s**4 + 6 * s**5),
                             span * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration,
                             span * (60 * s - 180 * s**2 + 120 * s**3) / duration**2)


class Plant:
    """A plant_node process (config/plant.yaml's crane and ``params``) and a client that
    sends trajectories and watches the summaries and joint states."""

    def __init__(self, tmp, *params):
        self.domain = pick_domain_id()
        args = ["--params-file", str(ROOT / "config" / "plant.yaml")]
        for p in params:
            args += ["-p", p]
        self.proc = NodeProcess("plant_node", args, ros_env(self.domain), tmp / "plant.log")
        try:
            self._connect()
        except BaseException:
            self.proc.stop()
            raise

    def _connect(self):
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory

        from robust_traj.ros.qos import LATCHED_QOS
        from robust_traj_interfaces.msg import MoveSummary
        self.client = ClientNode(self.domain, "hostile")
        node = self.client.node
        self.pub = node.create_publisher(JointTrajectory, "trajectory", 10)
        self.summaries, self.states = [], []
        node.create_subscription(MoveSummary, "move_summary", self.summaries.append,
                                 LATCHED_QOS)
        node.create_subscription(JointState, "joint_states", self.states.append,
                                 qos_profile_sensor_data)
        if not self.client.spin(lambda: self.states, 60):
            self.client.close()
            raise AssertionError("no joint_states:\n" + self.proc.output())

    def position(self) -> float:
        return self.states[-1].position[self.states[-1].name.index("cart")]

    def send(self, samples, plan_id, timeout=60.0):
        """Publish ``samples`` as a trajectory; its summary."""
        from robust_traj.ros.convert import trajectory_msg
        self.pub.publish(trajectory_msg(samples, "cart", frame_id=plan_id))
        return self.client.spin(lambda: next(
            (m for m in self.summaries if m.plan_id == plan_id), None), timeout)

    def close(self):
        self.client.close()
        return self.proc.stop()


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    p = Plant(tmp_path_factory.mktemp("plant"), "rate_factor:=10.0", "velocity_max:=0.5",
              "end_acceleration_tolerance:=0.01")
    yield p
    code = p.close()
    assert code == 0, p.proc.output()


def _crane(samples, **changes):
    from robust_traj.trajectory.sampling import TrajectorySamples
    fields = {k: np.array(getattr(samples, k), float)
              for k in ("t", "positions", "velocities", "accelerations")}
    for k, f in changes.items():
        fields[k] = f(fields[k])
    return TrajectorySamples(**fields)


HOSTILE = [
    ("runaway", lambda: _crane(poly5(), velocities=lambda w: np.r_[w[:-1], 1.0]),
     r"does not end at rest: velocity 1 at the last point 300 \(t = 3 s\)"),
    ("spike", lambda: _crane(poly5(), positions=lambda p: np.r_[p[:150], p[150] + 10.0,
                                                                p[151:]]),
     r"inconsistent points: the position changes by 10\.\d+ from point 149 to point 150 "),
    ("travel", lambda: poly5(span=1.0, duration=4.0),
     r"position 0\.80\d* m at point \d+ .* beyond position_max 0\.8"),
    ("velocity", lambda: poly5(span=0.3, duration=1.0),
     r"velocity 0\.50\d* m/s at point \d+ .* beyond velocity_max 0\.5"),
    ("acceleration", lambda: poly5(span=0.1, duration=0.5),
     r"acceleration 2\.\d+ m/s\^2 at point \d+ .* beyond acceleration_max 2 "),
    # points peak at 1.97 m/s^2, the quintic between points 0 and 1 at 2.02
    ("acceleration between", lambda: poly5(span=0.0875, duration=0.5, dt=0.125),
     r"acceleration 2\.02\d* m/s\^2 between point 0 and 1 \(rebuilt reference\)"),
    # with -p end_acceleration_tolerance:=0.01 (by default acceleration_max, 2 m/s^2)
    ("end acceleration", lambda: _crane(poly5(), accelerations=lambda a: np.r_[a[:-1], 0.05]),
     r"does not end at rest: acceleration 0\.05 at the last point 300 \(t = 3 s\) "
     r"\(tolerance 0\.01\)"),
    ("too many points", lambda: poly5(span=0.3, duration=20.0, dt=0.001),
     r"has 20001 points, more than max_points = 20000"),
]


@pytest.mark.parametrize("name, make, words", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_trajectory_is_refused_and_the_cart_stays(plant, name, make, words):
    """Each trajectory no drive should run (not ending at rest, a +10 m spike, beyond the
    travel range, |velocity| (set with -p velocity_max:=0.5), |acceleration| at a point
    or between points (the scenario's limits), a last point's acceleration of 0.05 m/s^2
    (set with -p end_acceleration_tolerance:=0.01), more than max_points) gets a
    "refused" summary naming the point and the reason, and the cart's joint state does
    not move."""
    import re
    before = plant.position()
    seen = len(plant.states)
    summary = plant.send(make(), f"hostile-{name}")
    assert summary is not None, plant.proc.output()
    assert summary.status == "refused", (summary.status, summary.message)
    assert re.search(words, summary.message), summary.message
    if name in ("runaway", "end acceleration"):
        from robust_traj_interfaces.msg import MoveSummary
        assert summary.status_code == MoveSummary.NOT_AT_REST
    plant.client.spin(lambda: len(plant.states) > seen + 5, 5)
    assert all(abs(s.position[s.name.index("cart")] - before) < 1e-12
               for s in plant.states[seen:])


def test_a_good_move_still_runs_and_the_log_names_the_limits(plant):
    """A consistent rest-to-rest move within the limits is executed ("done"); the
    start-up log gives the pace and the limits (velocity_max and the last point's
    acceleration from -p)."""
    summary = plant.send(poly5(), "fine")
    assert summary is not None and summary.status == "done", summary
    plant.client.spin(lambda: abs(plant.position() - 0.3) < 1e-6, 10)
    assert abs(plant.position() - 0.3) < 1e-6
    log = plant.proc.output()
    assert "at 10x real time" in log and "cannot keep up" not in log, log
    assert ("limits: travel [-0.5, 0.8] m, |velocity| 0.5 m/s, |acceleration| 2 "
            "m/s^2, last point's |acceleration| 0.01 m/s^2") in log, log


def test_a_real_lag_is_still_warned_about(plant):
    """rate_factor set live to 1e5, more than the simulation can do: the move back to 0 is
    done and the log warns that it cannot keep up, once.  The move lasts 40 s, so that
    at 1e5x its simulation takes longer than the half second of wall-clock lag that
    counts as falling behind, on a fast machine too."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    def rate(value):
        req = SetParameters.Request(parameters=[
            Parameter("rate_factor", value=value).to_parameter_msg()])
        assert plant.client.call(SetParameters, "/plant/set_parameters", req).results[0]\
            .successful
    start = plant.position()
    rate(1e5)
    try:
        back = poly5(span=-start, start=start, duration=40.0) if abs(start) > 1e-6 \
            else poly5(duration=40.0)
        summary = plant.send(back, "lagging")
        assert summary is not None and summary.status == "done", summary
    finally:
        rate(10.0)
    assert plant.proc.output().count("cannot keep up with 100000x real time") == 1


def test_startup_log_with_rate_factor_zero(tmp_path):
    """rate_factor 0: the start-up log says "as fast as it can while a move runs", not
    "0x real time"."""
    proc = NodeProcess("plant_node", ["-p", "rate_factor:=0.0"], ros_env(pick_domain_id()),
                       tmp_path / "plant.log")
    try:
        deadline = time.monotonic() + 60
        while "simulating" not in proc.output() and time.monotonic() < deadline:
            time.sleep(0.2)
        log = proc.output()
        assert "as fast as it can while a move runs" in log and "0x real" not in log, log
    finally:
        assert proc.stop() == 0, proc.output()


def test_elements_on_a_crane_cannot_start():
    """-p elements:=3 on the crane plant: "cannot start: elements: applies only to beam
    models", exit 2, no traceback."""
    env = ros_env(pick_domain_id())
    out = subprocess.run([str(BIN / "plant_node"), "--ros-args", "-p", "elements:=3"],
                         env=env, capture_output=True, text=True, timeout=120)
    text = out.stdout + out.stderr
    assert out.returncode == 2, text
    assert "cannot start: elements: applies only to beam models" in text, text
    assert "Traceback" not in text and "unexpected keyword" not in text, text


def _rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS")


PLANS, POINTS = 8, 200000
RSS_GROWTH_MB = 150  # allowed growth from the 2nd to the last large plan


@pytest.mark.slow
def test_memory_stays_bounded_after_many_large_plans(tmp_path):
    """8 Plan messages of 200 000 points each (12.8 MB serialised) on the plans topic,
    one after the other: the plant keeps a digest of each (a trajectory naming the plan,
    which says it was made for another plant, is refused as such), and its VmRSS after
    the last exceeds that after the 2nd by less than RSS_GROWTH_MB, where keeping each
    Plan (as before) grew it by 140 MB a plan, 840 MB over these six.  Measured: 12
    plans, 300 MB after the 2nd, flat at 337-340 MB from the 3rd to the 12th; 30 plans
    published without waiting, 292 MB after the 2nd, flat at 392 MB from the 9th to the
    30th (the middleware's and the allocator's pools filled once).  At 1x real time nothing
    is reported as lagging while it is at rest."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message

    from robust_traj.ros.convert import trajectory_msg
    from robust_traj_interfaces.msg import Plan
    plant = Plant(tmp_path)
    try:
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
        pub = plant.client.node.create_publisher(Plan, "plans", qos)
        plan = Plan(plan_id="big-00", sway_name="theta1")
        plan.trajectory = trajectory_msg(poly5(duration=(POINTS - 1) / 1000, dt=0.001),
                                         "cart")
        assert len(plan.trajectory.points) == POINTS
        plan.resolved.plant = "beam"  # so that a trajectory naming it is refused
        template = serialize_message(plan)  # serialised once, published with other ids
        assert template.count(b"big-00") == 1
        del plan
        probe = _crane(poly5(), velocities=lambda w: np.r_[w[:-1], 1.0])
        rss = {}
        for k in range(PLANS):
            pub.publish(template.replace(b"big-00", f"big-{k:02d}".encode()))
            # the plant has taken plan k when a trajectory naming it is refused as made
            # for another plant (else as not ending at rest: it never moves)
            deadline, summary = time.monotonic() + 240, None
            while time.monotonic() < deadline:
                plant.summaries.clear()
                summary = plant.send(probe, f"big-{k:02d}", timeout=5)
                if summary is not None and "was made for 'beam'" in summary.message:
                    break
            assert summary is not None and "was made for 'beam'" in summary.message, (
                summary, plant.proc.output())
            rss[k] = _rss_kb(plant.proc.proc.pid) / 1024
        print("plant VmRSS (MB) after each plan:", [round(v) for v in rss.values()])
        growth = rss[PLANS - 1] - rss[1]
        print(f"plant VmRSS after plan 2: {rss[1]:.0f} MB, after {PLANS}: "
              f"{rss[PLANS - 1]:.0f} MB (growth {growth:.1f} MB)")
        assert growth < RSS_GROWTH_MB, rss
        assert "cannot keep up" not in plant.proc.output()
    finally:
        assert plant.close() == 0
