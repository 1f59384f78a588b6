"""
What a value becomes on the wire, without rclpy.

A stamp travels as ``builtin_interfaces/Time`` (whole nanoseconds) and a planar heading as
a quaternion; both round a float by an ulp or so.  The nodes' message helpers
(:mod:`asoc_ros.nodes.messages`) are built on these functions, and the headless trial
(:func:`asoc_ros.closed_loop.run_trial`) passes its stamps and headings through them, so
the two compute the same numbers to the last bit: on rough terrain a difference of
1e-20 rad in the first steps grows into a percent of RMS within seconds.
"""

from __future__ import annotations

import math

from asoc_ros.safety import yaw_of_quaternion
from asoc_ros.tilt import pose_quaternion


def stamp_parts(seconds: float) -> tuple[int, int]:
    """Return ``(sec, nanosec)`` of a time in float seconds, as a Time message holds it."""
    sec = int(math.floor(seconds))
    return sec, min(int(round((seconds - sec) * 1e9)), 999_999_999)


def stamp_seconds(sec: int, nanosec: int) -> float:
    """Float seconds of a Time message's ``(sec, nanosec)``."""
    return sec + nanosec * 1e-9


def wire_stamp(seconds: float) -> float:
    """Return a time as a node reads it back from a message stamp."""
    return stamp_seconds(*stamp_parts(seconds))


def wire_yaw(yaw: float, roll: float = 0.0, pitch: float = 0.0) -> float:
    """
    Return a heading as a node reads it back from a quaternion (normalised), tilted too.

    Untilted, ``pose_quaternion`` gives ``yaw_quaternion``'s four floats exactly.
    """
    return yaw_of_quaternion(*pose_quaternion(yaw, roll, pitch))
