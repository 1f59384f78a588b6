"""
A skid the wheels do not show: their acceleration against the IMU's (pure, no rclpy).

While the wheels grip, the world velocity they give changes as fast as the IMU says the
base accelerates. In a skid (a corner asked faster than the friction allows, a wheel
lifted or sliding on a slope) the two disagree, even when every wheel agrees with one
rigid motion and the least-squares residual shows nothing. The disagreement, smoothed over
``SKID_TAU``, is what the odometry's covariance grows with: the velocity's error was
about 5 cm/s RMS per m/s^2 of it on flat ground with the paper's follower and 2.5 on
sigma = 3 cm terrain with the planned one (doc/paper.md, 2026-12-24).
"""

from __future__ import annotations

import math
from typing import Optional

#: Smoothing time constant, s: the wheels' velocity error lasts about 0.1 s on rough
#: terrain (its autocorrelation is 0.5 at 0.1 s and 0 at 0.5 s), and a 100 Hz difference
#: of encoder velocities alone is noise.
SKID_TAU = 0.1


class SkidMonitor:
    """The wheels' world acceleration minus the IMU's, low-passed (module docstring)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget the last velocity and the disagreement (a restart, a time jump)."""
        self._velocity: Optional[tuple] = None
        self.disagreement = (0.0, 0.0)

    def update(self, velocity, acceleration, dt: float) -> float:
        """
        Take one interval and return the smoothed disagreement's square, (m/s^2)^2.

        :param velocity: The wheels' world velocity (vx, vy) at the interval's end, m/s.
        :param acceleration: The IMU's world horizontal acceleration (ax, ay), m/s^2, or
            None without an IMU reading (the velocity is kept, the disagreement held).
        :param dt: Interval, s (> 0).
        """
        vx, vy = float(velocity[0]), float(velocity[1])
        last, self._velocity = self._velocity, (vx, vy)
        dx, dy = self.disagreement
        if last is not None and acceleration is not None:
            ex = (vx - last[0]) / dt - float(acceleration[0])
            ey = (vy - last[1]) / dt - float(acceleration[1])
            if math.isfinite(ex) and math.isfinite(ey):
                k = min(1.0, dt / SKID_TAU)
                dx, dy = dx + k * (ex - dx), dy + k * (ey - dy)
                self.disagreement = (dx, dy)
        return dx * dx + dy * dy
