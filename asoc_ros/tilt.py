"""
The base's roll and pitch: REP-105's ``odom -> base_link`` in 3D (pure, no rclpy).

The planar estimate (x, y, yaw; :mod:`asoc_ros.odometry`) is what the fixes correct and
what the followers steer by.  On rough terrain the base also tilts, and a frame tree
without that puts its wheels and axles off their places: the wheels hang 0.1 m under the
base, so a 3 degree tilt moves them 0.5 cm sideways (0.7 cm mean at sigma = 3 cm in
MuJoCo, 2026-12-24), and an axle wrench drawn in its frame points 3 degrees off.  Roll
and pitch are the IMU's, referenced to gravity, so they do not drift (0.07 degrees from
MuJoCo's, mean, at sigma = 0 and 3 cm).

The height is held at the start's: no fix carries one, and integrating the wheels'
velocity through the chassis's tilt (z' = -sin(pitch) vx + sin(roll) cos(pitch) vy)
drifted 57 cm low over the square even on flat ground, where the chassis leans on its
suspension under the drive torque while the wheels roll level (doc/paper.md).

The fused pose and dead reckoning share this tilt and height, so ``map -> odom`` stays
a planar transform: Rz(yaw_1) T (Rz(yaw_2) T)^-1 = Rz(yaw_1 - yaw_2) for the same T =
Ry(pitch) Rx(roll), and the heights cancel.
"""

from __future__ import annotations

import math


def roll_pitch(q) -> tuple[float, float]:
    """Return the ZYX roll and pitch (rad) of a w-x-y-z unit quaternion."""
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - x * z))))
    return roll, pitch


def pose_quaternion(yaw: float, roll: float = 0.0,
                    pitch: float = 0.0) -> tuple[float, float, float, float]:
    """Return the w-x-y-z quaternion of Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


class Tilt:
    """
    The base's roll and pitch (rad) and its height z (m), held at the start's.

    :param z: The base's height in the map frame where the robot starts, m.
    """

    def __init__(self, z: float = 0.0) -> None:
        if not math.isfinite(z):
            raise ValueError(f'the initial height must be finite, got {z}')
        self.z = float(z)
        self.roll = self.pitch = 0.0  # level until the IMU says otherwise

    def update(self, attitude) -> None:
        """Take the roll and pitch of the IMU's w-x-y-z ``attitude`` (checked: finite, unit)."""
        self.roll, self.pitch = roll_pitch(attitude)
