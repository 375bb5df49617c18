#!/usr/bin/env python3
"""Publish consistent joint states of the MAHI Exo-II: five inputs in, all 18 joints out.

Written by meii-model (``build --formats ros2``) into the description package's scripts/.
Every published sensor_msgs/JointState holds the 18 joints of the URDF, with the wrist
solved from the inputs (the rails l1-l3 by forward kinematics, or alpha, beta, xc in closed
form), so that the loops stay closed. Commands arrive on ``~/command`` (sensor_msgs/JointState
naming some of the mode's inputs, SI units); a command the wrist cannot take is refused with a
warning and the last consistent state stays.

The solver is the package's own ``meii_joint_states.py``, installed beside this file: it
needs numpy and the standard library only (meii-model itself is not needed on the ROS
machine). Parameters: ``config`` (the package's config/joint_states.json), ``mode``
(actuated or anatomical), ``rate`` (Hz, default 30).
"""

import functools
import importlib.util
import sys
from pathlib import Path

DEFAULT_RATE = 30.0
SOLVER = "meii_joint_states.py"


@functools.lru_cache(maxsize=1)
def solver_module():
    """The package's solver, loaded once from the file beside this one (through a symbolic
    link of a --symlink-install too)."""
    path = Path(__file__).resolve().with_name(SOLVER)
    spec = importlib.util.spec_from_file_location("meii_joint_states", path)
    if spec is None or not path.is_file():
        raise SystemExit(f"joint_states_node: {path} is missing; build the package again")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


def make_state(config: str, mode: str):
    """The CommandState the node publishes (testable without ROS)."""
    solver = solver_module()
    return solver.CommandState(solver.JointStateSolver.from_file(config), mode)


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
