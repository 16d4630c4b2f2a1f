"""Start the planner and the simulated plant with the package's config files.

    ros2 launch robust_traj demo.launch.py [rate_factor:=1.0] [plant_params:=FILE]
                                           [planner_params:=FILE]

Then plan with ``ros2 service call /plan_motion robust_traj_interfaces/srv/PlanMotion ...``
and execute with ``ros2 run robust_traj execute_plan --wait`` (README).

The arguments are checked before any node starts (``robust_traj.apps.launch_args``):
``rate_factor`` a number >= 0 (passed as a double, ``rate_factor:=0`` included),
``planner_params`` / ``plant_params`` existing, readable YAML parameter files with the
node's section.  A bad one ends the launch with its message and no node started (a node
started before the error would be left running, orphaned).
The discovery range is not set here: it is the user's environment's choice.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = ("planner_params", "plant_params", "rate_factor")


def nodes(context):
    """The node actions, once every launch argument has passed its check."""
    from robust_traj.apps.launch_args import check_launch_arguments

    args = check_launch_arguments({name: LaunchConfiguration(name).perform(context)
                                   for name in ARGUMENTS})
    return [
        Node(package="robust_traj", executable="planner_node", name="planner",
             parameters=[args["planner_params"]], output="screen"),
        Node(package="robust_traj", executable="plant_node", name="plant",
             parameters=[args["plant_params"], {"rate_factor": args["rate_factor"]}],
             output="screen"),
    ]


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
                                          "as it can), a number >= 0"),
        OpaqueFunction(function=nodes),
    ])
