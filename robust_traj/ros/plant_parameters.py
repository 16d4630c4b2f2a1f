"""The plant node's parameters (``plant_node``; ``config/plant.yaml`` lists them all)."""
from __future__ import annotations

from ..simulation.plant_simulator import START_TOLERANCE
from ..trajectory.checks import MAX_POINTS
from .parameters import Param

_NAN = float("nan")

PARAMETERS = (
    Param("plant", "crane", "scenario name (crane, beam, joint) or file: the simulated "
          "model and its nominal parameters"),
    Param("parameter_names", [""], "the simulated plant's parameters where they differ "
          "from the scenario's (with parameter_values)"),
    Param("parameter_values", [0.0], "values of parameter_names, same order"),
    Param("model", "planning", "which of the scenario's models is simulated: 'planning' "
          "(the one its plans are made on) or 'evaluation' (its evaluation.model_options: "
          "the beam's two elements, beam5's full five-element model)",
          choices=("planning", "evaluation")),
    Param("elements", 0, "beam elements of the simulated model (0: the scenario's)", low=0),
    Param("residual_window", 0.0, "time watched after each move (0: the scenario's)", "s",
          low=0.0),
    Param("initial_position", float("nan"), "actuated position at rest at start-up and "
          "after reset (NaN: the scenario's start)", "m or rad", nan_ok=True),
    Param("start_tolerance", START_TOLERANCE, "a trajectory is refused when its first "
          "point is farther than this from where the plant will be (position; also its "
          "first velocity and its last, per s)", "m or rad", low=0.0, low_open=True,
          live=True),
    Param("step", 0.001, "integration step (at rest; longer trajectory intervals are "
          "split)", "s", low=0.0, low_open=True),
    Param("publish_rate", 100.0, "rate of sway and joint_states, in simulation time", "Hz",
          low=0.0, low_open=True, live=True),
    Param("rate_factor", 1.0, "simulated seconds per wall second (0: as fast as it can "
          "while a move runs)", low=0.0, live=True),
    Param("queue_size", 10, "trajectories waiting while a move runs", low=1),
    Param("max_points", MAX_POINTS, "a trajectory with more points is refused", low=2),
    Param("position_min", _NAN, "travel range: a point or the rebuilt position between "
          "points below it is refused (NaN: the scenario's limits)", "m or rad",
          nan_ok=True),
    Param("position_max", _NAN, "travel range: above it is refused (NaN: the "
          "scenario's limits)", "m or rad", nan_ok=True),
    Param("velocity_max", _NAN, "largest |velocity| of the points and the rebuilt "
          "reference (NaN: the scenario's limits)", "m/s or rad/s", nan_ok=True),
    Param("acceleration_max", _NAN, "largest |acceleration| of the points and the "
          "rebuilt reference; a torque-driven plant's points' (motor side) only (NaN: "
          "the scenario's limits)", "m/s^2 or rad/s^2", nan_ok=True),
    Param("effort_max", _NAN, "a torque-driven plant's largest |effort|, the points' and "
          "the spline's between them (NaN: the scenario's limits)", "Nm", nan_ok=True),
    Param("end_acceleration_tolerance", _NAN, "largest |acceleration| of the last point "
          "(the step to zero the drive makes at the end; NaN: acceleration_max)",
          "m/s^2 or rad/s^2", nan_ok=True),
    Param("joint_name", "", "the actuated joint's name, which a trajectory must name "
          "('': crane cart, beam beam_cart, joint motor)"),
    Param("trajectory_topic", "trajectory", "trajectory_msgs/JointTrajectory in"),
    Param("plan_topic", "plans", "robust_traj_interfaces/Plan in (transient local)"),
    Param("sway_topic", "sway", "robust_traj_interfaces/Sway out"),
    Param("joint_state_topic", "joint_states", "sensor_msgs/JointState out"),
    Param("summary_topic", "move_summary", "robust_traj_interfaces/MoveSummary out "
          "(transient local, the last one)"),
    Param("reset_service", "reset", "std_srvs/Trigger: back at rest, queue dropped"),
)
