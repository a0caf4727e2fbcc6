"""ros2 launch litevla_ros litevla.launch.py [mode:=infer|capture] [params:=FILE] [sim:=true]

``infer`` runs litevla-infer (camera -> action chunks on /cmd_vel); ``capture`` records teleop
with litevla-capture. ``sim:=true`` adds the MuJoCo sim bridge (with its scripted operator in
capture mode) instead of a real robot.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, LaunchConfigurationEquals
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

SHARE = Path(get_package_share_directory("litevla_ros"))


def generate_launch_description() -> LaunchDescription:
    params = LaunchConfiguration("params")
    mode, sim = LaunchConfiguration("mode"), LaunchConfiguration("sim")
    return LaunchDescription(
        [
            DeclareLaunchArgument("mode", default_value="infer"),
            DeclareLaunchArgument("sim", default_value="false"),
            DeclareLaunchArgument("params", default_value=str(SHARE / "config/turtlebot4.yaml")),
            Node(
                package="litevla_ros",
                executable="litevla-infer",
                name="litevla_infer",
                parameters=[params],
                condition=LaunchConfigurationEquals("mode", "infer"),
                output="screen",
            ),
            Node(
                package="litevla_ros",
                executable="litevla-capture",
                name="litevla_capture",
                parameters=[params],
                condition=LaunchConfigurationEquals("mode", "capture"),
                output="screen",
            ),
            Node(
                package="litevla_ros",
                executable="litevla-sim-bridge",
                name="litevla_sim_bridge",
                parameters=[params, {"operator": PythonExpression(["'", mode, "' == 'capture'"])}],
                condition=IfCondition(sim),
                output="screen",
            ),
        ]
    )
