"""ROS 2 nodes (the optional ``ros`` extra): the controller on a robot's topics, and the
simulator as a node (docs/ros2.md).

``params.py`` and ``pilot.py`` need no ROS; everything else imports rclpy and the message
packages, so nothing here is imported by the rest of the package. The command is
``mpc-casadi-ros`` (``command.py``).
"""
