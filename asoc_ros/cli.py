"""Command-line helpers shared by the executables (no rclpy)."""

from __future__ import annotations

from typing import Optional, Sequence


def split_ros_args(argv: Optional[Sequence[str]]) -> tuple[list[str], list[str]]:
    """
    Split ``argv`` at ``--ros-args``: (the program's own arguments, the ROS ones).

    Everything from ``--ros-args`` on belongs to ROS (``-r``, ``-p``, ``--params-file``,
    ...), as with every ``ros2 run`` executable, so a program's own short options (``-r``
    for a rate, say) never swallow a ROS remap.  The ROS part keeps its ``--ros-args``.
    """
    import sys
    args = list(sys.argv[1:] if argv is None else argv)
    if '--ros-args' not in args:
        return args, []
    cut = args.index('--ros-args')
    return args[:cut], args[cut:]
