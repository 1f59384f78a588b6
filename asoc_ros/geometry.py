"""
Rotations, angles and the planar pose step the core shares (pure numpy).

Quaternions are w-x-y-z, MuJoCo's order and the ROS messages' order of fields as the
nodes read them.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike


def quat_to_matrix(q: ArrayLike) -> np.ndarray:
    """Rotation matrix of a w-x-y-z unit quaternion."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def yaw_of(q: ArrayLike) -> float:
    """Yaw (rad) of a w-x-y-z unit quaternion (rotation about z of its x axis)."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def heading_rate(angular_velocity: ArrayLike, q: ArrayLike) -> float:
    """
    Return the rate of the heading (the yaw of :func:`yaw_of`) of a body at attitude ``q``.

    ``angular_velocity`` is in the body frame (a gyro's reading), ``q`` the body's w-x-y-z
    attitude.  The ZYX yaw's rate is (sin(roll) w_y + cos(roll) w_z) / cos(pitch), in the
    rotation's terms (R[2, 1] w_y + R[2, 2] w_z) / (1 - R[2, 0]^2): it depends on roll and
    pitch only.  On level ground it is the gyro's z rate; tilted by theta, a turn in place
    reads cos(theta) of it on z.  The rate about the world vertical (the z row of R times
    the rates), which the odometry integrated until 2026-12-20, differs from it by
    sin(pitch) times the roll rate: on a body that rocks, a drift (doc/paper.md).
    """
    # The rotation's bottom row alone, on floats: the odometry calls this every joint state.
    w, x, y, z = (float(v) for v in q)
    r0, r1, r2 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    level = 1.0 - r0 * r0  # cos(pitch)^2
    if not level > 1e-9:
        raise ValueError(f'a pitch of 90 degrees has no heading (attitude {list(q)})')
    _, rate_y, rate_z = (float(v) for v in angular_velocity)
    return (r1 * rate_y + r2 * rate_z) / level


def horizontal_rows(q, yaw: float) -> tuple[list, list]:
    """
    Return the x and y rows of the rotation ``q`` (w, x, y, z, floats) turned to ``yaw``.

    Its roll and pitch with its own heading replaced by ``yaw``: only the horizontal rows,
    on floats, because numpy's per-call cost made a 3 x 3 product most of the odometry's
    IMU step.
    """
    w, x, y, z = q
    t0 = (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y))
    t1 = (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x))
    d = yaw - math.atan2(t1[0], t0[0])
    cd, sd = math.cos(d), math.sin(d)
    return ([cd * a - sd * b for a, b in zip(t0, t1)],
            [sd * a + cd * b for a, b in zip(t0, t1)])


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Return the w-x-y-z quaternion of a pure yaw."""
    return math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)


def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def quaternion_multiply(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Return the w-x-y-z product ``a * b`` (rotation ``b`` first, then ``a``)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def axis_angle_quaternion(axis: ArrayLike, angle: float) -> np.ndarray:
    """Return the w-x-y-z quaternion of a rotation by ``angle`` (rad) about ``axis``."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2.0)], math.sin(angle / 2.0) * axis])


def rpy_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Return the w-x-y-z quaternion of URDF's fixed-axis roll, pitch, yaw (Rz Ry Rx)."""
    q = axis_angle_quaternion((0.0, 0.0, 1.0), yaw)
    q = quaternion_multiply(q, axis_angle_quaternion((0.0, 1.0, 0.0), pitch))
    return quaternion_multiply(q, axis_angle_quaternion((1.0, 0.0, 0.0), roll))


def integrate_planar(pose: np.ndarray, vx: float, vy: float, omega: float, dt: float,
                     previous: Optional[tuple] = None):
    """
    Return ``pose`` moved over ``dt`` by the body velocity, turning at omega, and dx, dy.

    A joint state gives the velocity at its own instant, so with ``previous`` (the body
    velocity at the interval's start) the step is the trapezoidal rule, each end rotated by
    its own heading; the end value alone put the estimate dt / 2 ahead of the robot (0.75
    cm at 1.5 m/s) and turned it early at each corner.  Without, the midpoint rule.
    """
    x, y, yaw = pose
    if previous is None:
        mid = yaw + 0.5 * omega * dt
        c, s = math.cos(mid), math.sin(mid)
        dx, dy = (c * vx - s * vy) * dt, (s * vx + c * vy) * dt
    else:
        c0, s0 = math.cos(yaw), math.sin(yaw)
        c1, s1 = math.cos(yaw + omega * dt), math.sin(yaw + omega * dt)
        px, py = previous
        dx = 0.5 * dt * (c0 * px - s0 * py + c1 * vx - s1 * vy)
        dy = 0.5 * dt * (s0 * px + c0 * py + s1 * vx + c1 * vy)
    return np.array([x + dx, y + dy, wrap_angle(yaw + omega * dt)]), dx, dy
