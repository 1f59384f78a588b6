"""
``ros2 run asoc_ros regress BAG``: replay as regression, offline (no DDS).

    regress out/run1 --ros-args --params-file out/bringup/parameters.yaml

Feeds a recorded run through the terrain estimator, odometry and controller node code in
each node's recorded input order and compares what they publish with the bag
(:mod:`asoc_ros.bag.regression`).  Exit 0 when reproduced, 1 when not, 2 when the bag
cannot be replayed.  ``replay BAG --offline`` is the same.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
import sys
from typing import Optional, Sequence

from asoc_ros.bag.format import BagError
from asoc_ros.bag.regression import regress
from asoc_ros.cli import split_ros_args
import rclpy
from rclpy._rclpy_pybind11 import RCLError


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros regress``."""
    parser = argparse.ArgumentParser(prog='regress', description=__doc__.split('\n')[0])
    parser.add_argument('bag', type=Path, help='bag directory or .mcap file')
    parser.add_argument('--tolerance', type=float, default=1e-9,
                        help='largest accepted difference (default 1e-9)')
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)
    logging.basicConfig(format='regress: %(message)s')
    try:
        report = regress(args.bag, ros_args)
    except (BagError, ValueError, rclpy.exceptions.ParameterException) as exc:
        print(f'regress: {exc}', file=sys.stderr)
        return 2
    except RCLError as exc:  # an unreadable --params-file
        print(f'regress: cannot start: {str(exc).splitlines()[0]}', file=sys.stderr)
        return 2
    print(report.summary(args.tolerance))
    return 0 if report.ok(args.tolerance) else 1


if __name__ == '__main__':
    sys.exit(main())
