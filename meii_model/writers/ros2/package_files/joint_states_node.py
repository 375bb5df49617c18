#!/usr/bin/env python3
"""Publish consistent joint states of the MAHI Exo-II: five inputs in, all 18 joints out.

Written by meii-model (``build --formats ros2``) into the description package's scripts/.
Every published sensor_msgs/JointState holds the 18 joints of the URDF, with the wrist
solved from the inputs (meii_model.writers.ros2.joint_states: the rails l1-l3 by forward
kinematics, or alpha, beta, xc in closed form), so that the loops stay closed. Commands arrive on
``~/command`` (sensor_msgs/JointState naming some of the mode's inputs, SI units); a command
the wrist cannot take is refused with a warning and the last consistent state stays.

Parameters: ``config`` (the package's config/joint_states.json), ``mode`` (actuated or
anatomical), ``rate`` (Hz, default 30). Needs rclpy and sensor_msgs (ROS 2) and the meii-model
Python package (``pip install meii-model``) in the same Python environment.
"""

import sys

DEFAULT_RATE = 30.0


def _solver_module():
    try:
        from meii_model.writers.ros2 import joint_states
    except ImportError as exc:  # the node runs under ROS's Python: name the missing package
        raise SystemExit(
            f"joint_states_node: cannot import meii_model ({exc}); install meii-model into "
            "the Python environment that runs ROS 2 (pip install meii-model)"
        ) from None
    return joint_states


def make_state(config: str, mode: str):
    """The CommandState the node publishes (testable without ROS)."""
    joint_states = _solver_module()
    return joint_states.CommandState(joint_states.JointStateSolver.from_file(config), mode)


def main(argv=None) -> int:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    class JointStates(Node):
        def __init__(self) -> None:
            super().__init__("meii_joint_states")
            config = self.declare_parameter("config", "").value
            mode = self.declare_parameter("mode", "actuated").value
            rate = float(self.declare_parameter("rate", DEFAULT_RATE).value)
            self.state = make_state(config, mode)
            self.publisher = self.create_publisher(JointState, "joint_states", 10)
            self.create_subscription(JointState, "~/command", self.on_command, 10)
            self.create_timer(1.0 / rate, self.publish)

        def on_command(self, msg) -> None:
            refused = self.state.command(list(msg.name), list(msg.position))
            if refused is not None:
                self.get_logger().warning(f"command refused: {refused}")

        def publish(self) -> None:
            names, positions = self.state.joint_state()
            msg = JointState()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.name, msg.position = list(names), positions
            self.publisher.publish(msg)

    rclpy.init(args=argv)
    node = JointStates()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
