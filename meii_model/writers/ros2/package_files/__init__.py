"""The static files of the ROS 2 description package (meii_model.writers.ros2 copies them).

``display.launch.py`` and ``joint_states_node.py`` run inside ROS 2, not here: they are data
of this package, compiled and tested as text (tests/writers/test_ros2.py).
"""
