"""
``ros2 run asoc_ros replay BAG``: play a bag (directory or bare .mcap) back onto topics.

Publishes the recorded serialized bytes with the recorded timing and QoS:

    replay run1 --rate 2 --loop --start-offset 3 --topics /joint_states /imu/data
    replay run1 --exclude-regex '/ground_truth/.*' --remap /cmd_vel:=/cmd_vel_old
    replay run1 --clock 100 --start-paused      # then call ~/resume (std_srvs/Trigger)
    replay run1 --by-publish-time               # the publishers' timing, not the recorder's
    replay run1 --offline --ros-args --params-file out/bringup/parameters.yaml
                                                # replay as regression (asoc_ros.bag.regression)
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
import re
import sys
import time
from typing import Optional, Sequence

from asoc_ros.bag.format import BagError
from asoc_ros.bag.player import parse_remaps, PlayerNode, select, timing_error
from asoc_ros.bag.reader import read_messages
from asoc_ros.cli import split_ros_args
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros replay``."""
    parser = argparse.ArgumentParser(prog='replay', description=__doc__.split('\n')[0])
    parser.add_argument('bag', type=Path, help='bag directory or .mcap file')
    parser.add_argument('-r', '--rate', type=float, default=1.0)
    parser.add_argument('-l', '--loop', action='store_true')
    parser.add_argument('--start-offset', type=float, default=0.0, help='skip this many s')
    parser.add_argument('--topics', nargs='+', default=[], help='only these topics')
    parser.add_argument('-e', '--exclude-regex', default=None)
    parser.add_argument('--remap', nargs='+', default=[], metavar='OLD:=NEW')
    parser.add_argument('--clock', type=float, nargs='?', const=100.0, default=0.0,
                        metavar='HZ', help='publish /clock (default 100 Hz when given)')
    parser.add_argument('--start-paused', action='store_true',
                        help='wait for the ~/resume service')
    parser.add_argument('--by-publish-time', action='store_true',
                        help="pace by each message's publish (send) time instead of the "
                        'time the recorder logged it: a recorder that fell behind logged '
                        'bursts (not with --clock)')
    parser.add_argument('--offline', action='store_true',
                        help='replay as regression: feed the bag through the estimator, '
                        'odometry and controller code (no DDS) and compare their outputs '
                        'with the recorded ones; exit 1 when they differ')
    parser.add_argument('--tolerance', type=float, default=1e-9,
                        help='--offline: largest accepted difference (default 1e-9)')
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)
    logging.basicConfig(format='replay: %(message)s')
    if args.offline:  # the regress executable, kept here for the command people know
        from asoc_ros.bag.regress import main as regress_main
        return regress_main([str(args.bag), '--tolerance', str(args.tolerance), *ros_args])
    if args.rate <= 0 or args.start_offset < 0 or args.clock < 0:
        parser.error('--rate must be > 0, --start-offset and --clock >= 0')
    if args.by_publish_time and args.clock:
        parser.error("--clock publishes the bag's log time: not with --by-publish-time")
    try:
        remap = parse_remaps(args.remap)
        messages = select(list(read_messages(args.bag)), args.topics, args.exclude_regex,
                          args.start_offset)
        why = timing_error(messages, 'publish' if args.by_publish_time else 'log')
        if why:  # before rclpy.init: PlayerNode would raise the same
            raise ValueError(f'--by-publish-time: {why}')
    except (BagError, ValueError, re.error) as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return 2
    try:
        rclpy.init(args=['replay', *ros_args])
    except RCLError as exc:
        print(f'replay: cannot start: {str(exc).splitlines()[0]}', file=sys.stderr)
        return 2
    node = None
    try:
        node = PlayerNode(messages, args.rate, args.loop, remap, args.clock, args.start_paused,
                          'publish' if args.by_publish_time else 'log')
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.done.is_set():
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.2)  # let the last messages leave
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        published = node.published if node else 0
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    print(f'replay: published {published} of {len(messages)} messages')
    return 0


if __name__ == '__main__':
    sys.exit(main())
