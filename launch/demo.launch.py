"""Start the planner and the simulated plant with the package's config files.

    ros2 launch robust_traj demo.launch.py [rate_factor:=1.0] [plant_params:=FILE]
                                           [planner_params:=FILE]

Then plan with ``ros2 service call /plan_motion robust_traj_interfaces/srv/PlanMotion ...``
and execute with ``ros2 run robust_traj execute_plan --wait`` (README).  ``rate_factor``
is passed as a double whatever is typed (``rate_factor:=0`` included).
The discovery range is not set here: it is the user's environment's choice.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    share = get_package_share_directory("robust_traj")
    planner_yaml = os.path.join(share, "config", "planner.yaml")
    plant_yaml = os.path.join(share, "config", "plant.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("planner_params", default_value=planner_yaml,
                              description="parameter file of planner_node"),
        DeclareLaunchArgument("plant_params", default_value=plant_yaml,
                              description="parameter file of plant_node"),
        DeclareLaunchArgument("rate_factor", default_value="1.0",
                              description="simulated seconds per wall second (0: as fast "
                                          "as it can)"),
        Node(package="robust_traj", executable="planner_node", name="planner",
             parameters=[LaunchConfiguration("planner_params")], output="screen"),
        Node(package="robust_traj", executable="plant_node", name="plant",
             parameters=[LaunchConfiguration("plant_params"),
                         {"rate_factor": ParameterValue(LaunchConfiguration("rate_factor"),
                                                        value_type=float)}],
             output="screen"),
    ])
