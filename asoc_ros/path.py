"""
Desired paths, the path follower, and tracking-error metrics (pure numpy, no rclpy).

The paper's experiment (§VI): "a desired 4.5 m square path was commanded at a constant
speed of 1.5 m/s".  The robot is omnidirectional, so it translates round the square
with a constant heading.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

from asoc_ros.geometry import wrap_angle
from asoc_ros.params import param
import numpy as np


class Trajectory:
    """
    A polyline traversed at constant speed from t = 0, then held at its last point.

    :param waypoints: (K, 2) points, K >= 2, in the inertial (odom) frame.
    :param speed: m/s along the path.
    :param yaw: Desired constant heading, rad.
    """

    def __init__(self, waypoints: Sequence[Sequence[float]], speed: float, yaw: float = 0.0):
        points = np.asarray(waypoints, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2:
            raise ValueError(f'waypoints must be (K >= 2, 2), got shape {points.shape}')
        if not np.all(np.isfinite(points)):
            raise ValueError('waypoints must be finite')
        if not (speed > 0.0 and math.isfinite(speed)):
            raise ValueError(f'speed must be > 0, got {speed}')
        seg = np.diff(points, axis=0)
        length = np.linalg.norm(seg, axis=1)
        if np.any(length <= 0.0):
            raise ValueError('consecutive waypoints must differ')
        self.points, self.speed, self.yaw = points, float(speed), float(yaw)
        self._seg, self._len = seg, length
        self._cum = np.concatenate([[0.0], np.cumsum(length)])
        self.length = float(self._cum[-1])
        self.duration = self.length / self.speed

    def sample(self, t):
        """Desired position (…, 2) and velocity (…, 2) at time(s) t."""
        t = np.asarray(t, dtype=float)
        s = np.clip(t * self.speed, 0.0, self.length)
        i = np.clip(np.searchsorted(self._cum, s, side='right') - 1, 0, len(self._len) - 1)
        frac = (s - self._cum[i]) / self._len[i]
        position = self.points[i] + frac[..., None] * self._seg[i]
        moving = (t >= 0.0) & (t < self.duration)
        velocity = np.where(moving[..., None], self._seg[i] / self._len[i, None] * self.speed, 0.0)
        return position, velocity

    def contour_distance(self, xy: np.ndarray) -> np.ndarray:
        """Distance from each point (…, 2) to the nearest point of the polyline."""
        xy = np.asarray(xy, dtype=float)[..., None, :]
        rel = xy - self.points[:-1]
        u = np.clip(np.sum(rel * self._seg, -1) / self._len ** 2, 0.0, 1.0)
        nearest = self.points[:-1] + u[..., None] * self._seg
        return np.min(np.linalg.norm(xy - nearest, axis=-1), axis=-1)


def square(side: float = 4.5, speed: float = 1.5, origin=(0.0, 0.0)) -> Trajectory:
    """Return the paper's square: +x, +y, -x, -y from ``origin``, counter-clockwise."""
    x0, y0 = origin
    return Trajectory([(x0, y0), (x0 + side, y0), (x0 + side, y0 + side), (x0, y0 + side),
                       (x0, y0)], speed)


@dataclasses.dataclass(frozen=True)
class FollowerConfig:
    """
    Parameters of the path follower.

    :ivar position_gain: Feedback gain on the position error, 1/s.
    :ivar yaw_gain: Feedback gain on the heading error, 1/s.
    :ivar lead_time: The velocity feed-forward is taken this far ahead, s.  At a corner
        the path's velocity jumps; an acceleration-limited robot needs ``v / a`` to
        follow, so starting half of that before the corner centres the manoeuvre on
        the corner instead of overshooting it by ``v^2 / 2a``.  The position
        feedback stays on the reference at t.
    """

    position_gain: float = param(3.0, 'position feedback gain, 1/s', 0.0, 100.0)
    yaw_gain: float = param(2.0, 'heading feedback gain, 1/s', 0.0, 100.0)
    lead_time: float = param(0.2, 'velocity feed-forward lead, s', 0.0, 5.0)
    max_speed: float = param(3.0, "the commanded velocity's length is held to this, m/s (a "
                             'robot far behind its path, e.g. under a controller that started '
                             'late, is asked for what it can do, not more)', 0.01, 100.0)

    def __post_init__(self) -> None:
        if not (self.position_gain >= 0.0 and self.yaw_gain >= 0.0 and self.lead_time >= 0.0
                and self.max_speed > 0.0):
            raise ValueError('gains and lead_time must be >= 0, max_speed > 0')


def held_to(v: np.ndarray, max_speed: float) -> np.ndarray:
    """
    Return velocity ``v`` scaled down to length ``max_speed`` if it is longer.

    Feedback on a reference that runs on while the robot is held (a controller that got no
    joint states for its first second) grows without bound: once past the controller's
    ``command_reject_above`` every command was refused and the robot never moved (one
    launch-layout run scored 410 %).  Held, the robot is asked to catch up at full speed.
    """
    speed = math.hypot(float(v[0]), float(v[1]))
    return v if speed <= max_speed else v * (max_speed / speed)


class PathFollower:
    """
    Feed-forward of the path velocity plus proportional feedback on the estimate.

    :param trajectory: The path.
    :param config: Gains.
    """

    def __init__(self, trajectory: Trajectory, config: FollowerConfig = FollowerConfig()):
        self.trajectory = trajectory
        self.config = config

    def command(self, t: float, pose: np.ndarray):
        """Inertial-frame velocity (2,) and yaw rate for estimated pose (x, y, yaw) at t."""
        p_d, _ = self.trajectory.sample(t)
        _, v_d = self.trajectory.sample(t + self.config.lead_time)
        pose = np.asarray(pose, dtype=float)
        v = held_to(v_d + self.config.position_gain * (p_d - pose[:2]), self.config.max_speed)
        omega = self.config.yaw_gain * wrap_angle(self.trajectory.yaw - pose[2])
        return v, omega

    def done(self, t: float) -> bool:
        return t >= self.trajectory.duration


@dataclasses.dataclass(frozen=True)
class TrackingErrors:
    """
    Tracking metrics of a run, in percent of the body length.

    :ivar rms_pct_body: RMS over the run's samples (uniform in time, t in [0, duration]) of
        the distance between the true position at t and the desired position at t:
        the paper's "RMS path tracking error (% body)".
    :ivar contour_rms_pct_body: RMS distance to the nearest point of the path (no timing).
    :ivar max_pct_body: The largest time-indexed error.
    :ivar samples: How many samples were scored.
    """

    rms_pct_body: float
    contour_rms_pct_body: float
    max_pct_body: float
    samples: int

    def as_dict(self) -> dict:
        """For JSON reports."""
        return dataclasses.asdict(self)


def tracking_errors(times: np.ndarray, xy: np.ndarray, trajectory: Trajectory,
                    body_length: float) -> TrackingErrors:
    """Return the :class:`TrackingErrors` of positions ``xy`` at ``times`` against a trajectory."""
    times = np.asarray(times, dtype=float)
    xy = np.asarray(xy, dtype=float)
    keep = (times >= 0.0) & (times <= trajectory.duration)
    desired, _ = trajectory.sample(times[keep])
    err = np.linalg.norm(xy[keep] - desired, axis=1)
    contour = trajectory.contour_distance(xy[keep])
    scale = 100.0 / body_length
    return TrackingErrors(float(np.sqrt(np.mean(err ** 2)) * scale),
                          float(np.sqrt(np.mean(contour ** 2)) * scale),
                          float(err.max() * scale), int(keep.sum()))
