"""Show the MAHI Exo-II model in RViz 2 with joint states that keep the wrist's loops closed.

Written by meii-model (``build --formats ros2``) into the description package. Starts
robot_state_publisher with urdf/meii_exo.urdf, the package's joint-state node (five inputs in,
all 18 joints out through the wrist solver; never joint_state_publisher, which would move the
dependent wrist joints independently) and rviz2 with rviz/display.rviz.

    ros2 launch <package> display.launch.py [mode:=actuated|anatomical] [rviz:=true|false]

The package's files are found through the ament index (its share/ folder), whatever the
folder the sources sit in.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

#: The package's name, as its package.xml has it (meii-model writes it here).
PACKAGE = "meii_exo_description"
NODE = "joint_states_node.py"
MODES = ("actuated", "anatomical")


def package_share(package: str = PACKAGE) -> Path:
    """share/<package>/ of the installed package."""
    return Path(get_package_share_directory(package))


def robot_description(urdf: Path) -> str:
    """The URDF's text, the robot_description parameter of robot_state_publisher."""
    return urdf.read_text(encoding="utf-8")


def generate_launch_description() -> LaunchDescription:
    share = package_share()
    mode = LaunchConfiguration("mode")
    return LaunchDescription([
        DeclareLaunchArgument("mode", default_value=MODES[0], choices=list(MODES),
                              description="inputs of the joint-state node: the five actuated "
                              "joints, or elbow, forearm, alpha, beta, xc (SI units)"),
        DeclareLaunchArgument("rviz", default_value="true", choices=["true", "false"],
                              description="start rviz2 with rviz/display.rviz"),
        Node(package="robot_state_publisher", executable="robot_state_publisher",
             parameters=[{"robot_description": robot_description(
                 share / "urdf" / "meii_exo.urdf")}]),
        Node(package=PACKAGE, executable=NODE, name="meii_joint_states",
             parameters=[{"config": str(share / "config" / "joint_states.json"),
                          "mode": mode}]),
        Node(package="rviz2", executable="rviz2",
             arguments=["-d", str(share / "rviz" / "display.rviz")],
             condition=IfCondition(LaunchConfiguration("rviz"))),
    ])
