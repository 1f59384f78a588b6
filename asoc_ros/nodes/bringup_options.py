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

# The main job's sensors are the paper's (§VI: "absolute position updates at 0.5 Hz",
# given no noise) with the IMU allowed, as issue 11 counts them: the odometry's velocity
# carried by an accelerometer biased as a MEMS part is, the bias learnt from the fixes.
# The sim's own default fixes (2 cm per axis) and the wheels-only odometry are ours, and
# the fused estimate they give is 2.5 cm from MuJoCo's base: more than issue 10's 2 cm for
# the whole chain (doc/status.md).  The launch file takes these too.
#: Std of each fix's x and y, m: the paper's exact updates.
FIX_NOISE = 0.0
#: Std of the sim accelerometer's constant bias, m/s^2, with the Kalman IMU velocity on.
ACCELEROMETER_BIAS = 0.05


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
                        default=FIX_NOISE, metavar='M',
                        help="std of each fix's x and y, m (the sim's fix_position_noise; "
                        "default %(default)s, the paper's exact updates; the sim node's own "
                        f'default is {SimParameters().fixes.position_noise})')
    imu = parser.add_mutually_exclusive_group()
    imu.add_argument('--accelerometer', type=option_type(SimParameters, 'accel_bias_noise'),
                     default=ACCELEROMETER_BIAS, metavar='BIAS',
                     help="the odometry's velocity carried by the IMU (use_accelerometer, "
                     'the Kalman filter), the sim giving its accelerometer a bias of std '
                     'BIAS m/s^2 (default %(default)s: a MEMS part)')
    imu.add_argument('--no-accelerometer', action='store_true',
                     help="the wheels' odometry alone (the odometry node's default), the "
                     "sim's accelerometer unbiased")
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
    parser.add_argument('--typed-messages', action='store_true',
                        help='take and publish every message as rclpy builds it, not as '
                        'bytes read by asoc_ros/cdr.py and written by asoc_ros/cdr_write.py '
                        "(the benchmarks' baseline; the same fields)")
    parser.add_argument('--timeout', type=float, default=120.0,
                        help='wall-clock limit for the path run, s')
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)
    if args.no_accelerometer:
        args.accelerometer = None  # what every use reads: None is the wheels alone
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


def trial_config(args: argparse.Namespace):
    """
    Return the headless trial that bringup's path run of ``args`` is.

    Its terrain, seeds, sensors, estimators and follower: what ``--lockstep`` reproduces
    to the last digit and what the real-time graph is measured against (benchmarks,
    tests).
    """
    from asoc_ros.closed_loop import TrialConfig, with_accelerometer
    return with_accelerometer(TrialConfig(
        sigma_cm=args.sigma_cm, seed=args.seed, absolute_position=not args.no_position_fix,
        terrain=not args.no_terrain, terrain_source=TerrainSource(args.terrain_source),
        fix_noise=args.fix_noise, planner_acceleration=args.planner), args.accelerometer)
