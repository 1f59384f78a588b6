"""
Full-Jazzy mirror of ``ros2 run asoc_ros bringup``: the same nodes and parameters.

    ros2 launch asoc_ros asoc_sim.launch.py sigma:=0.03 seed:=0 terrain_source:=ground_truth \
        fix_noise:=0.0 accelerometer:=0.05

The sensors are bringup's defaults, the paper's (``accelerometer:=off``: the wheels alone).

Kept thin on purpose: bringup (asoc_ros/nodes/bringup.py) is the reference, tested in CI; this
file only starts the same executables with the same parameters.
"""
import os

from ament_index_python.packages import get_package_share_directory
from asoc_ros.nodes.bringup_options import ACCELEROMETER_BIAS, FIX_NOISE
from asoc_ros.robot_description import load_robot_description
from asoc_ros.sim.start import trial_parameters
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('sigma', default_value='0.03', description='terrain std, m'),
        DeclareLaunchArgument('seed', default_value='0', description='terrain seed'),
        DeclareLaunchArgument('terrain_source', default_value='ground_truth',
                              description='ground_truth or force'),
        DeclareLaunchArgument('fix_noise', default_value=str(FIX_NOISE),
                              description="std of each position fix's x and y, m "
                                          "(0: exact, as the paper's updates)"),
        DeclareLaunchArgument('accelerometer', default_value=str(ACCELEROMETER_BIAS),
                              description="std of the accelerometer's bias, m/s^2, with the "
                                          "odometry's velocity carried by the IMU; off: the "
                                          'wheels alone'),
        OpaqueFunction(function=_nodes),
    ])


def _nodes(context):
    """The nodes, once the arguments are known: the sim's seeds and the settled start."""
    share = get_package_share_directory('asoc_ros')
    robot = os.path.join(share, 'config', 'robot.yaml')
    controller_yaml = os.path.join(share, 'config', 'controller.yaml')
    with open(os.path.join(share, 'urdf', 'asoc_robot.urdf')) as stream:
        urdf = stream.read()  # generated from config/robot.yaml (ros2 run asoc_ros urdf)
    # bringup's: the headless trial's terrain and sensor seeds, and the odometry told
    # where the robot settles (its height too, or RViz draws it sunk into the ground).
    trial = trial_parameters(load_robot_description(robot),
                             float(LaunchConfiguration('sigma').perform(context)),
                             int(LaunchConfiguration('seed').perform(context)))
    source = LaunchConfiguration('terrain_source').perform(context)
    sensors = {'fix_position_noise': float(LaunchConfiguration('fix_noise').perform(context))}
    bias = LaunchConfiguration('accelerometer').perform(context)
    imu = bias.strip().lower() != 'off'
    sensors['accel_bias_noise'] = float(bias) if imu else 0.0
    sim_time = {'use_sim_time': True}
    return [
        Node(package='asoc_ros', executable='sim', name='sim',
             parameters=[robot, trial['sim'], sensors]),
        Node(package='asoc_ros', executable='controller', name='controller',
             parameters=[robot, controller_yaml, sim_time, {'trigger': 'joint_states'}]),
        Node(package='asoc_ros', executable='odometry', name='odometry',
             parameters=[robot, sim_time, trial['odometry'], {'use_accelerometer': imu}]),
        Node(package='asoc_ros', executable='terrain_estimator', name='terrain_estimator',
             parameters=[robot, sim_time, {'source': source}]),
        Node(package='asoc_ros', executable='path_follower', name='path_follower',
             parameters=[robot, sim_time]),
        # The real robot_state_publisher on a full install (asoc_ros's state_publisher
        # plays its part in bringup): the same URDF, /tf and /tf_static.
        Node(package='robot_state_publisher', executable='robot_state_publisher',
             name='robot_state_publisher',
             parameters=[sim_time, {'robot_description': urdf}]),
    ]
