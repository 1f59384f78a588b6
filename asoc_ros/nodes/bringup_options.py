"""
bringup's command line (no rclpy): its options, their ranges and how they combine.

Every option that sets a node parameter takes that parameter's range from its field
(:func:`asoc_ros.params.option_type`), so the command line refuses what the node would.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Optional, Sequence

from asoc_ros.cli import split_ros_args
from asoc_ros.node_parameters import PathFollowerParameters, SimParameters, TerrainSource
from asoc_ros.params import option_type
from asoc_ros.planning import PlannerConfig


#: The first line of bringup's help.
DESCRIPTION = 'ros2 run asoc_ros bringup: the whole graph in one process (the main job).'


def parse_args(argv: Optional[Sequence[str]]) -> tuple[argparse.Namespace, list[str]]:
    """Parse bringup's own options, and the ROS arguments after ``--ros-args``."""
    parser = argparse.ArgumentParser(prog='bringup', description=DESCRIPTION)
    parser.add_argument('--sigma-cm', type=option_type(SimParameters, 'terrain.sigma', 100.0),
                        default=3.0, help='terrain roughness, cm')
    parser.add_argument('--seed', type=int, default=0, help='terrain seed')
    parser.add_argument('--teleop', action='store_true',
                        help='keyboard teleop instead of the path (needs a terminal)')
    parser.add_argument('--rtf', type=option_type(SimParameters, 'real_time_factor'), default=1.0,
                        help='real-time factor of the sim (default 1.0)')
    parser.add_argument('--lockstep', action='store_true',
                        help='the sim steps when the command for its last joint state is in: '
                        'deterministic, as fast as the CPUs allow (--rtf unused)')
    parser.add_argument('--order', choices=('auto', 'chain', 'sensor'), default='auto',
                        help="chain: lockstep's order at real time, the follower answers "
                        'each odom and the controller each velocity command, so a command '
                        'always follows from the joint state it answers; sensor: the '
                        'controller answers each joint state at once with the last velocity '
                        "command (ros2_control's order, the least latency); auto (default): "
                        'chain for the path, sensor with --teleop or --record')
    parser.add_argument('--terrain-source', choices=[s.value for s in TerrainSource],
                        default=TerrainSource.GROUND_TRUTH.value,
                        help="terrain angles: the sim's ground truth (the paper's perfect "
                             'knowledge) or the force-sensor estimator')
    parser.add_argument('--no-terrain', action='store_true',
                        help='controller and odometry assume flat terrain')
    parser.add_argument('--no-position-fix', action='store_true',
                        help='dead reckoning only (no 0.5 Hz absolute position)')
    parser.add_argument('--fix-noise', type=option_type(SimParameters, 'fix_position_noise'),
                        default=SimParameters().fixes.position_noise, metavar='M',
                        help="std of each fix's x and y, m (the sim's fix_position_noise, "
                        "default %(default)s; 0: exact, as the paper's updates)")
    parser.add_argument('--accelerometer', type=option_type(SimParameters, 'accel_bias_noise'),
                        default=None, metavar='BIAS',
                        help="the odometry's velocity carried by the IMU (use_accelerometer, "
                        'the Kalman filter), the sim giving its accelerometer a bias of std '
                        'BIAS m/s^2 (0.05: a MEMS part)')
    parser.add_argument('--planner', default=PlannerConfig().acceleration, metavar='A',
                        type=option_type(PathFollowerParameters, 'planner.acceleration'),
                        help='plan the reference with |a| <= A m/s^2 '
                        '(default %(default)s; 0: the paper reference and follower)')
    parser.add_argument('--no-tf', action='store_true',
                        help='no /tf, /tf_static or /robot_description (state publisher off)')
    parser.add_argument('--out-dir', type=Path, default=Path('out/bringup'))
    parser.add_argument('--record', type=Path, nargs='?', const=Path('auto'), default=None,
                        metavar='BAG', help='record every topic of the run to a bag '
                        '(default name out-dir/rosbag2_<time>)')
    parser.add_argument('--sched-fifo', type=int, default=0, metavar='PRIORITY',
                        help='run the graph at SCHED_FIFO PRIORITY (1-99, as ros2_control '
                        "runs its loop at 50), so other work on the CPUs can't delay it; "
                        'needs CAP_SYS_NICE or ulimit -r; 0: normal scheduling (default)')
    parser.add_argument('--executor', choices=('lean', 'rclpy'), default='lean',
                        help="the graph's executor (and the recorder's): lean keeps its "
                             'wait set and calls callbacks directly '
                             "(asoc_ros/nodes/lean_executor.py); rclpy is rclpy's "
                             'SingleThreadedExecutor (default lean)')
    parser.add_argument('--timeout', type=float, default=120.0,
                        help='wall-clock limit for the path run, s')
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)
    if args.sched_fifo and not 1 <= args.sched_fifo <= 99:
        parser.error(f'--sched-fifo must be 0 (off) or a priority in [1, 99], got '
                     f'{args.sched_fifo}')
    if args.sched_fifo and (args.lockstep or args.rtf == 0.0):
        # A sim stepping as fast as it can at a real-time priority takes a whole CPU from
        # everything else, which is the opposite of what the priority is for.
        parser.error('--sched-fifo is for a paced sim (--rtf > 0): not with --lockstep or '
                     '--rtf 0')
    if args.order == 'chain' and (args.teleop or args.record is not None):
        # Replay as a regression needs the controller on joint_states; teleop's commands
        # come at a person's rate, not one per step.
        parser.error('--order chain: not with --teleop or --record')
    if args.lockstep and args.order == 'sensor':
        parser.error('--lockstep runs in chain order: not with --order sensor')
    if args.order == 'auto':
        args.order = 'sensor' if args.teleop or args.record is not None else 'chain'
    if args.lockstep and (args.teleop or args.record is not None):
        # Teleop is paced by a person; the recorder is not in the loop, so at many times
        # real time it could miss messages of a run that would not wait for it.
        parser.error('--lockstep runs the path alone: not with --teleop or --record')
    return args, ros_args
