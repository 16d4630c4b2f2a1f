"""The live plant against the offline re-simulation on the beam, where the drive lag
shows: its first mode (1.53 Hz) against the lag tau = 20 ms is omega tau = 0.19, where
the crane's (0.73 Hz, tau = 2 ms) is 0.01, so a plant that executed the points without
the lag would still match on the crane.  A second plant_node process simulates the beam
(m_p + 20 %) on topics of its own, next to the session's planner and crane plant.
(The default run has the beam's execution path in process: the plant simulator against
solve_ivp, test/simulation/test_execution.py.)"""
import pytest

from ros_support import NodeProcess, call, ros_env, spin_until

from robust_traj.models.scenarios import load_scenario
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest
from robust_traj.simulation.verify import sway_peaks

BEAM = load_scenario("beam")
FACTOR = 1.2  # the simulated beam's m_p, times the scenario's
NS = "live_beam"


class BeamPlant:
    """plant_node as a process with the beam scenario, its topics and reset service
    under ``NS``; the session's client node publishes to it and listens."""

    def __init__(self, system, tmp):
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory

        from robust_traj.ros.qos import LATCHED_QOS
        from robust_traj_interfaces.msg import MoveSummary
        self.system = system
        self.m_p = BEAM.parameters["m_p"] * FACTOR
        self.proc = NodeProcess("plant_node", [
            "-r", f"__node:={NS}_plant", "-p", "plant:=beam",
            "-p", "parameter_names:=['m_p']", "-p", f"parameter_values:=[{self.m_p!r}]",
            "-p", "rate_factor:=0.0",
            "-p", f"trajectory_topic:={NS}/trajectory", "-p", f"sway_topic:={NS}/sway",
            "-p", f"joint_state_topic:={NS}/joint_states",
            "-p", f"summary_topic:={NS}/move_summary", "-p", f"reset_service:={NS}/reset",
        ], ros_env(system.domain_id), tmp / "beam_plant.log")
        node = system.node
        self.summaries = []
        self.pub = node.create_publisher(JointTrajectory, f"{NS}/trajectory", 10)
        self.sub = node.create_subscription(MoveSummary, f"{NS}/move_summary",
                                            self.summaries.append, LATCHED_QOS)
        self.reset = node.create_client(Trigger, f"{NS}/reset")
        if not self.reset.wait_for_service(timeout_sec=30):
            raise RuntimeError("the beam plant's reset service did not appear:\n"
                               + self.proc.output())

    def execute(self, trajectory, plan_id, timeout=60.0):
        """Reset, publish, and the summary of ``plan_id`` (None if none came)."""
        from std_srvs.srv import Trigger
        node = self.system.node
        assert call(node, self.reset, Trigger.Request(), timeout=30).success
        before = len(self.summaries)
        self.pub.publish(trajectory)
        return spin_until(node, lambda: next(
            (m for m in self.summaries[before:] if m.plan_id == plan_id), None), timeout)

    def close(self):
        node = self.system.node
        node.destroy_publisher(self.pub)
        node.destroy_subscription(self.sub)
        node.destroy_client(self.reset)
        return self.proc.stop()


@pytest.fixture(scope="module")
def beam_plant(ros_system, tmp_path_factory):
    plant = BeamPlant(ros_system, tmp_path_factory.mktemp("beam_plant"))
    yield plant
    code = plant.close()
    assert code == 0, f"the beam plant did not shut down cleanly ({code}):\n" \
                      f"{plant.proc.output()}"


@pytest.mark.slow  # a plant process of its own: about 10 s, most of it its start-up
def test_beam_plant_node_matches_offline_simulation(ros_system, beam_plant, planner):
    """A robust beam plan (m_p) from the planner node executed by the beam plant node
    (m_p + 20 %) measures the transient peak and the residual of the offline
    re-simulation of the same plan (solve_ivp through the numpy model, the lag
    a' = (v - a) / tau included) on the plant this test configured (not the parameters
    the node reports), within max(1 %, 1e-3 mm); and the planner's prediction at
    m_p * 1.2 is what the live plant measured, within 1 %."""
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="beam", uncertain_parameters=["m_p"]))
    assert res.success, res.message
    summary = beam_plant.execute(res.trajectory, res.plan_id)
    assert summary is not None, beam_plant.proc.output()
    reported = dict(zip(summary.parameter_names, summary.parameter_values))
    assert summary.plant == "beam" and reported["m_p"] == pytest.approx(beam_plant.m_p)
    offline = plan_motion(planner, MotionRequest("beam", uncertain_parameters=["m_p"]),
                          {"beam": BEAM})
    assert offline.success, offline.message
    plant = offline.resolved.plant
    simulated = dict(BEAM.parameters, m_p=beam_plant.m_p)
    ref = sway_peaks(plant, plant.parameter_vector(simulated), offline.plan,
                     summary.residual_window, summary.sway_name, compiled=False)
    assert summary.sway_name == "tip" and summary.sway_unit == "m"
    assert summary.residual_window == BEAM.residual_window
    for measured, expected in ((summary.transient_peak_sway, ref["transient_peak"]),
                               (summary.residual_peak_sway, ref["residual_peak"])):
        assert abs(measured - expected) <= max(0.01 * expected, 1e-6), (measured, expected)
    # robustness shows live: the residual is well above the nominal model's (m_p off by
    # 20 %), and it is the one predicted at m_p * 1.2
    assert summary.residual_peak_sway > 100 * res.predicted_residual_sway
    predicted = dict(zip(res.perturbation_labels, res.perturbed_residual_sway))
    assert summary.residual_peak_sway == pytest.approx(predicted[f"m_p*{FACTOR:g}"],
                                                       rel=0.01)
