"""
asoc_ros: ASOC omnidirectional robot kinematics, isotropy, control and simulation.

The modules ``robot_description``, ``kinematics`` and ``isotropy`` form the pure core:
they never import rclpy and are tested without a ROS context.
"""

__version__ = '0.1.0'
