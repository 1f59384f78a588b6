"""
A reference that plans with the robot's limits: the layer above Fig. 8 (no rclpy).

The paper's desired point turns each 90 degree corner instantly and starts at full speed
from rest, which no robot can follow.  :func:`plan_reference` finds the double-integrator
trajectory closest to that desired point (least squares over the whole path, the error
the paper scores) whose acceleration stays inside the friction circle, ``|a| <= A``:

    minimise  sum_k |p_k - r(t_k)|^2 + lambda sum_k |a_k|^2 dt   over  |a_k| <= A,
    p_{k+1} = p_k + v_k dt + a_k dt^2 / 2,  v_{k+1} = v_k + a_k dt,  p_0 = r(0), v_0 = 0.

Why A = g / sqrt(2) = 6.9 m/s^2 (:data:`FRICTION_ACCELERATION`): with Coulomb mu = 1 the
wheels give at most g = 9.81 m/s^2 in total.  The controller limits each axis
(``linear.x`` / ``linear.y.max_acceleration``, as ros2_controllers do), and at g / sqrt(2)
per axis no command it passes asks for more than mu g.  The plan's circle of the same
radius lies inside that square, so the limiter never cuts the plan, only the feedback,
and the plan keeps 30 % of mu g in reserve for slopes, lifted wheels and feedback.  The
drive torque limit (10 N m / R = 100 N per wheel, 800 N on 22 kg: 36 m/s^2) does not
bind.  Until 2026-12-23 the plan had a box, 5 m/s^2 per axis (``limit: box``): its corners
already asked for 5 sqrt(2) = 7.1 m/s^2, while its start from rest, along one axis, got
5, and the start is most of the floor (3.79 % of the body against 2.47 % in the circle;
doc/paper.md).  The planned follower feeds the planned velocity forward (``lead_time``
ahead, for the inner loop's lag) and feeds back the planned position on the estimate, so
Fig. 8 is the inner loop unchanged.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from typing import Optional

from asoc_ros.control import FRICTION_ACCELERATION
from asoc_ros.geometry import wrap_angle
from asoc_ros.params import param
from asoc_ros.path import FollowerConfig, held_to, Trajectory
import numpy as np


class AccelerationLimit(str, enum.Enum):
    """The shape of the plan's acceleration limit."""

    DISK = 'disk'  # |a| <= A in any direction: the friction circle
    BOX = 'box'    # |a_x|, |a_y| <= A each (up to sqrt(2) A in the corners)


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """
    The planned follower, the ROS graph's default (``acceleration`` 0: the paper's).

    :ivar acceleration: Acceleration limit of the plan, m/s^2 (module docstring).
    :ivar limit: Its shape: the friction circle, or per axis (the plan until 2026-12-23).
    :ivar lead_time: The planned velocity is fed forward this far ahead, s (for the
        inner loop's lag).
    :ivar position_gain: Feedback gain on the planned position, 1/s.  With the friction
        circle's limits, lead 0.11 s and gain 10 took the most off seeds 0-4 with the
        odometry of leads 0.07-0.12 s and gains 4.5-15 (the former 0.09 s and 6, chosen
        with the 5 m/s^2 box on 2026-12-20, lost 0.2 points at 1.5-4.5 cm), and did so on
        seeds 5-9 and 10-14 too; gain 12, best on 0-4, lost on 10-14 (2026-12-23;
        doc/paper.md).
    :ivar dt: Planning step, s.
    """

    acceleration: float = param(FRICTION_ACCELERATION, 'plan the reference with this '
                                'acceleration limit, m/s^2 (0: the paper reference, corners '
                                'turned at once)', 0.0, 20.0)
    limit: AccelerationLimit = param(AccelerationLimit.DISK, "the limit's shape: disk (on "
                                     "the acceleration's length: the friction circle) or box "
                                     '(on each axis)')
    lead_time: float = param(0.11, 'planned velocity feed-forward lead, s', 0.0, 2.0)
    position_gain: float = param(10.0, 'feedback gain on the planned position, 1/s', 0.0,
                                 100.0)
    dt: float = 0.05

    def __post_init__(self) -> None:
        if not (self.acceleration >= 0.0 and self.lead_time >= 0.0
                and self.position_gain >= 0.0 and self.dt > 0.0):
            raise ValueError('planner acceleration, lead_time and gain must be >= 0')


@dataclasses.dataclass(frozen=True)
class PlannedReference:
    """Planned positions and velocities at ``times`` (then held at the last point)."""

    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray

    def shifted(self, offset) -> 'PlannedReference':
        """Return the same plan moved by ``offset`` (x, y): it depends only on the shape."""
        return PlannedReference(self.times, self.position + np.asarray(offset, float),
                                self.velocity)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Return the planned position (2,) and velocity (2,) at ``t`` (linear in between)."""
        p = np.array([np.interp(t, self.times, self.position[:, i]) for i in (0, 1)])
        v = np.array([np.interp(t, self.times, self.velocity[:, i]) for i in (0, 1)])
        if t >= self.times[-1]:
            v[:] = 0.0
        return p, v


def effect_matrix(steps: int, dt: float) -> np.ndarray:
    """Return E with ``p_k - p_0 = (E a)_k``: sum over j < k of a_j dt^2 (k - j - 1/2)."""
    k = np.arange(1, steps + 1)[:, None]
    j = np.arange(steps)[None, :]
    return np.where(j < k, dt * dt * (k - j - 0.5), 0.0)


@functools.lru_cache(maxsize=16)
def _plan_axis(reference: tuple, dt: float, acceleration: float,
               smoothing: float) -> np.ndarray:
    from scipy.optimize import lsq_linear
    ref = np.asarray(reference)
    steps = len(ref) - 1
    # The squared error plus smoothing * sum a^2 dt, as one bounded least-squares problem.
    matrix = np.vstack([effect_matrix(steps, dt), math.sqrt(smoothing * dt) * np.eye(steps)])
    target = np.concatenate([ref[1:] - ref[0], np.zeros(steps)])
    return lsq_linear(matrix, target, bounds=(-acceleration, acceleration),
                      method='bvls').x  # an active-set method: exact (trf stops short)


@functools.lru_cache(maxsize=16)
def _plan_disk(reference: tuple, dt: float, acceleration: float,
               smoothing: float) -> np.ndarray:
    """
    Return the (steps, 2) accelerations of the least-squares plan with ``|a_k| <= A``.

    ADMM on ``a = z``, ``z`` in the disks: the a-step is the unconstrained least squares
    (one Cholesky factor for all iterations), the z-step projects each step's
    acceleration onto its disk.  Gradient methods need about 10^5 iterations here (the
    double integrator makes the problem stiff); ADMM with rho = 20 lambda dt (twenty times
    the Hessian's smallest eigenvalue) converges in about 300, 40 ms for the square.
    """
    from scipy.linalg import cho_factor, cho_solve
    from threadpoolctl import threadpool_limits
    rel = np.asarray(reference)
    steps = len(rel) - 1
    matrix = effect_matrix(steps, dt)
    rho = 20.0 * max(smoothing, 1e-4) * dt  # (without smoothing: as for lambda = 1e-4)
    tolerance = 1e-10 * acceleration
    # One BLAS thread: OpenBLAS's product and Cholesky round differently on one thread and
    # on two, so the plan (and every trial after it) would depend on OMP_NUM_THREADS.
    with threadpool_limits(limits=1, user_api='blas'):
        factor = cho_factor(matrix.T @ matrix + (smoothing * dt + rho) * np.eye(steps))
        rhs = matrix.T @ rel[1:]
        z = np.zeros((steps, 2))
        u = np.zeros((steps, 2))
        for _ in range(20000):
            a = cho_solve(factor, rhs + rho * (z - u))
            w = a + u
            z_new = w / np.maximum(np.hypot(w[:, 0], w[:, 1]) / acceleration, 1.0)[:, None]
            u += a - z_new
            done = (np.abs(a - z_new).max() < tolerance
                    and np.abs(z_new - z).max() < tolerance)
            z = z_new
            if done:
                return z
    raise RuntimeError('the disk-limited plan did not converge in 20000 iterations')


def plan_reference(trajectory: Trajectory, acceleration: float, dt: float = 0.05,
                   tail: float = 1.0, smoothing: float = 1e-3,
                   limit: AccelerationLimit = AccelerationLimit.DISK) -> PlannedReference:
    """
    Plan the reference closest to ``trajectory`` with ``|a| <= acceleration``.

    ``limit`` DISK bounds the acceleration's length, BOX each axis apart.

    Solved for the path relative to its first point (cached), so the same shape planned
    again elsewhere costs nothing.  ``smoothing`` weighs ``sum a^2 dt`` against the squared
    error: without it the optimum chatters between +A and -A along the straight sides (as
    good, in position, as rest); 1e-3 gives a clean profile for 0.04 % of the body of floor.
    About 0.4 s for the paper's square at dt = 50 ms (the floor differs from 10 ms steps by
    0.02 % of the body).

    :raises ValueError: for a non-positive acceleration or step.
    """
    if not (acceleration > 0.0 and math.isfinite(acceleration) and dt > 0.0):
        raise ValueError(f'acceleration and dt must be > 0, got {acceleration}, {dt}')
    steps = int(round((trajectory.duration + tail) / dt))
    times = np.arange(steps + 1) * dt
    ref, _ = trajectory.sample(times)
    origin = ref[0]
    rel = ref - origin
    if AccelerationLimit(limit) is AccelerationLimit.DISK:
        acc = _plan_disk(tuple(map(tuple, np.round(rel, 12))), dt, acceleration, smoothing)
    else:
        acc = np.column_stack([_plan_axis(tuple(np.round(rel[:, i], 12)), dt,
                                          acceleration, smoothing) for i in (0, 1)])
    velocity = np.vstack([np.zeros(2), np.cumsum(acc, axis=0) * dt])
    # The same recursion forwards: exact positions of the planned accelerations.
    position = np.zeros((steps + 1, 2))
    for step in range(steps):
        position[step + 1] = position[step] + velocity[step] * dt + 0.5 * acc[step] * dt * dt
    return PlannedReference(times, position + origin, velocity)


class PlannedFollower:
    """
    Feed-forward of the planned velocity plus feedback on the planned position.

    The same interface as :class:`asoc_ros.path.PathFollower`.

    :param trajectory: The desired path (scored against, as the paper does).
    :param config: The planner's settings (``acceleration`` > 0).
    :param yaw_gain: Heading feedback gain, 1/s.
    :param reference: Its plan, if already solved (else planned here).
    :param max_speed: The command's length is held to this, m/s (:func:`path.held_to`).
    """

    def __init__(self, trajectory: Trajectory, config: PlannerConfig, yaw_gain: float = 2.0,
                 reference: Optional[PlannedReference] = None,
                 max_speed: float = FollowerConfig.max_speed):
        self.trajectory = trajectory
        self.config = config
        self.yaw_gain = yaw_gain
        self.max_speed = max_speed
        self.reference = reference if reference is not None else plan_reference(
            trajectory, config.acceleration, config.dt, limit=config.limit)

    def command(self, t: float, pose: np.ndarray):
        """Inertial-frame velocity (2,) and yaw rate for estimated pose (x, y, yaw) at t."""
        p, _ = self.reference.sample(t)
        _, v = self.reference.sample(t + self.config.lead_time)
        pose = np.asarray(pose, dtype=float)
        v = held_to(v + self.config.position_gain * (p - pose[:2]), self.max_speed)
        return v, self.yaw_gain * wrap_angle(self.trajectory.yaw - pose[2])

    def done(self, t: float) -> bool:
        return t >= self.trajectory.duration
