"""
When an input may still be used: freshness, time jumps and stamp checks (no rclpy).

A trusted base controller (ros2_controllers, a real robot's base driver) never drives on
an expired command.  The rules the controller node applies, written once here so they are
unit-tested without ROS:

* An input is *fresh* while it is younger than its timeout on **both** clocks: the ROS
  clock (sim time under ``use_sim_time``, or the sensor time of the joint_states trigger)
  and a steady clock that no ``/clock`` publisher, reset or bag loop can move.  So a
  command expires at most ``timeout`` after it arrived, whatever the ROS clock does, and a
  sim that outruns the wall clock still ages it in sim time.
* A time jump of either sign (the ROS clock going back, or leaping forward by more than
  ``jump_threshold``) clears every stored input: nothing received before a jump is used
  after it.
* A message stamped in the future beyond a tolerance, or older than the same tolerance,
  is refused before it can move any clock a timeout relies on.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Optional

from asoc_ros.geometry import yaw_of
import numpy as np


@dataclasses.dataclass(frozen=True)
class Clocks:
    """
    The two clocks a node ages its inputs with, as float seconds.

    ``ros``: the node's ROS clock (0.0 while a sim-time clock has not started).
    ``steady``: a monotonic clock (``time.monotonic``).  A replay that feeds recorded
    messages without spinning injects both, so its decisions repeat the recorded ones.
    """

    ros: Callable[[], float]
    steady: Callable[[], float]


@dataclasses.dataclass(frozen=True)
class Stamped:
    """One stored input: its value, its ROS time and its steady arrival time."""

    value: Any
    ros_time: float
    steady_time: float


class Freshness:
    """
    Named inputs with the two times they arrived at, and time-jump detection.

    :param jump_threshold: A forward step of the ROS clock larger than this (s) between two
        observations is a jump, like any backward step.
    """

    def __init__(self, jump_threshold: float = 1.0) -> None:
        if not jump_threshold > 0.0:
            raise ValueError(f'jump_threshold must be > 0, got {jump_threshold}')
        self.jump_threshold = jump_threshold
        self._inputs: dict[str, Stamped] = {}
        self._last_ros: Optional[float] = None

    def put(self, name: str, value: Any, ros_time: float, steady_time: float) -> None:
        """Store an input received now."""
        self._inputs[name] = Stamped(value, ros_time, steady_time)

    def drop(self, name: str) -> None:
        """Forgets one input (a rejected command means: no command)."""
        self._inputs.pop(name, None)

    def clear(self) -> None:
        """Forgets every input (after a time jump)."""
        self._inputs.clear()

    def stamped(self, name: str) -> Optional[Stamped]:
        """Return the stored input, fresh or not (None if there is none)."""
        return self._inputs.get(name)

    def fresh(self, name: str, ros_now: float, steady_now: float, timeout: float) -> Any:
        """
        Return the input's value if it is younger than ``timeout`` on both clocks, else None.

        An input stamped after ``ros_now`` (the clock went back without a jump being seen
        yet) is not fresh either: its age is unknown.
        """
        entry = self._inputs.get(name)
        if entry is None:
            return None
        ros_age = ros_now - entry.ros_time
        steady_age = steady_now - entry.steady_time
        if not (0.0 <= ros_age <= timeout) or not (steady_age <= timeout):
            return None
        return entry.value

    def observe(self, ros_now: float) -> Optional[float]:
        """
        Note the ROS clock; on a jump clear every input.

        Returns the jump's size (s, negative when the clock went back), else None.
        """
        last, self._last_ros = self._last_ros, ros_now
        if last is None:
            return None
        step = ros_now - last
        if step < 0.0 or step > self.jump_threshold:
            self.clear()
            return step
        return None


def stamp_error(stamp: float, now: float, tolerance: float) -> Optional[str]:
    """
    Why a message stamp cannot be trusted against the receiver's clock, or None.

    ``now == 0`` means the receiver's (sim-time) clock has not started: there is nothing
    to compare with, and the time-jump rule of :class:`Freshness` protects instead.
    """
    if not math.isfinite(stamp):
        return f'non-finite stamp {stamp}'
    if now <= 0.0:
        return None
    if stamp - now > tolerance:
        return (f"stamped {stamp - now:.3f} s in the future of this node's clock "
                f'(tolerance {tolerance} s)')
    if now - stamp > tolerance:
        return (f"stamped {now - stamp:.3f} s in the past of this node's clock "
                f'(tolerance {tolerance} s; is use_sim_time set alike on both sides?)')
    return None


#: A quaternion whose norm is this far from 1 is a fault, not rounding.
QUATERNION_NORM_TOLERANCE = 0.05


def _unit(w: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """
    Return :func:`unit_quaternion` as floats.

    Checked on floats: numpy's ``isfinite``, ``all`` and ``norm`` made a yaw cost 7.6-9.6
    us, 2.2 us so (2026-12-20), and every odometry message's pose is checked here.  The
    norm is still numpy's dot product, so the values are those of before to the bit
    (replay and lockstep compare bits; a sum of squares on floats rounds differently in
    about 1 case of 10).
    """
    w, x, y, z = float(w), float(x), float(y), float(z)
    if not (math.isfinite(w) and math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise ValueError(f'non-finite quaternion {[w, x, y, z]}')
    q = np.array((w, x, y, z))
    norm = math.sqrt(q.dot(q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise ValueError(f'quaternion norm {norm:.4g} is not 1 (tolerance '
                         f'{QUATERNION_NORM_TOLERANCE})')
    return w / norm, x / norm, y / norm, z / norm


def unit_quaternion(w: float, x: float, y: float, z: float) -> np.ndarray:
    """
    (w, x, y, z) normalised, after checking it is a rotation at all.

    :raises ValueError: for a non-finite quaternion, or one whose norm is not within
        :data:`QUATERNION_NORM_TOLERANCE` of 1 (zero, or scaled: a x3 quaternion read
        as a rotation gives tens of degrees of heading error).
    """
    return np.array(_unit(w, x, y, z))


def yaw_of_quaternion(w: float, x: float, y: float, z: float) -> float:
    """Yaw (rad) of a checked, normalised quaternion (see :func:`unit_quaternion`)."""
    return yaw_of(_unit(w, x, y, z))


#: Physical bounds of the joint readings: beyond them a value is a sensor fault.
#: alpha is a continuous caster joint (it may wind up, but not to 1e300); beta, the axle
#: roll, cannot pass 90 degrees; no wheel turns at 1e4 rad/s.
JOINT_LIMITS = {'alpha': 1e4, 'beta': math.pi / 2, 'wheel_velocity': 1e4,
                'wheel_effort': 1e6}


def check_joint_values(**arrays: np.ndarray) -> None:
    """
    Raise ValueError naming the first joint array that is non-finite or out of range.

    The ranges are :data:`JOINT_LIMITS` (keys: alpha, beta, wheel_velocity,
    wheel_effort).
    """
    for name, values in arrays.items():
        values = np.asarray(values, dtype=float)
        limit = JOINT_LIMITS[name]
        if (np.abs(values) <= limit).all():  # NaN fails <=: one test for the usual case
            continue
        if not np.all(np.isfinite(values)):
            raise ValueError(f'joint_states holds non-finite {name} values')
        if values.size and float(np.max(np.abs(values))) > limit:
            raise ValueError(f'{name} {float(np.max(np.abs(values))):.3g} beyond the '
                             f'physical bound {limit:.3g}: sensor fault')


def check_tilt(beta: np.ndarray, gamma: np.ndarray, max_tilt: float) -> None:
    """
    Terrain angles the robot cannot stand on are a sensor fault, not terrain.

    :raises ValueError: when any |beta| or |gamma| exceeds ``max_tilt`` (rad).
    """
    worst = max(float(np.max(np.abs(beta), initial=0.0)),
                float(np.max(np.abs(gamma), initial=0.0)))
    if worst > max_tilt:
        raise ValueError(f'terrain angle {math.degrees(worst):.1f} deg beyond '
                         f'{math.degrees(max_tilt):.0f} deg, which the robot cannot stand on: '
                         'sensor fault')
