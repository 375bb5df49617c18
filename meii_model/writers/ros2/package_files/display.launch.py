"""Show the MAHI Exo-II model in RViz 2 with joint states that keep the wrist's loops closed.

Written by meii-model (``build --formats ros2``) into the description package. Starts
robot_state_publisher with urdf/meii_exo.urdf, the package's joint-state node (five inputs in,
all 18 joints out through the wrist solver; never joint_state_publisher, which would move the
dependent wrist joints independently) and rviz2 with rviz/display.rviz.

    ros2 launch <package> display.launch.py [mode:=actuated|anatomical] [rviz:=true|false]
"""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

#: This file is installed as share/<package>/launch/display.launch.py.
PACKAGE_SHARE = Path(__file__).resolve().parents[1]
PACKAGE = PACKAGE_SHARE.name
URDF = PACKAGE_SHARE / "urdf" / "meii_exo.urdf"
RVIZ = PACKAGE_SHARE / "rviz" / "display.rviz"
CONFIG = PACKAGE_SHARE / "config" / "joint_states.json"
NODE = "joint_states_node.py"
MODES = ("actuated", "anatomical")


def robot_description(urdf: Path = URDF) -> str:
    """The URDF's text, the robot_description parameter of robot_state_publisher."""
    return urdf.read_text(encoding="utf-8")


def generate_launch_description() -> LaunchDescription:
    mode = LaunchConfiguration("mode")
    return LaunchDescription([
        DeclareLaunchArgument("mode", default_value=MODES[0], choices=list(MODES),
                              description="inputs of the joint-state node: the five actuated "
                              "joints, or elbow, forearm, alpha, beta, xc (SI units)"),
        DeclareLaunchArgument("rviz", default_value="true", choices=["true", "false"],
                              description="start rviz2 with rviz/display.rviz"),
        Node(package="robot_state_publisher", executable="robot_state_publisher",
             parameters=[{"robot_description": robot_description()}]),
        Node(package=PACKAGE, executable=NODE, name="meii_joint_states",
             parameters=[{"config": str(CONFIG), "mode": mode}]),
        Node(package="rviz2", executable="rviz2", arguments=["-d", str(RVIZ)],
             condition=IfCondition(LaunchConfiguration("rviz"))),
    ])
