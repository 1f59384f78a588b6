"""
Run and score one design point: the ``experiments`` trial with a probe (no rclpy).

:func:`run_point` is what a worker process or a Ray task runs; it takes and returns plain
data and never raises, so a failing point is a row with its error, not a lost study.

Besides the tracking errors, the probe reads the ground truth every control period:

- ``isotropy``: the robot-level isotropy (:func:`~asoc_ros.isotropy.robot_isotropy`,
  paper §IV) for this terrain, averaged like Fig. 6 over caster headings uniform in
  [0, 2 pi) per module, with the axle roll ``beta`` and wheel inclination ``gamma``
  the robot met on this terrain (one recorded control period per sample);
- ``isotropy_on_path``: the same at the caster headings the robot actually had;
- ``isotropy_best_ratio``: the ``l_split / l_offset`` (Table II's grid, 1.50 to 4.00 by
  0.01) of the highest mean isotropy for the terrain angles this trial met: the
  isotropy optimum for this terrain, to set beside the ratio that tracks best;
- ``peak_wheel_speed`` (rad/s) and ``peak_wheel_torque`` (N m): the largest magnitude
  over all wheels and periods (on rough terrain the torque peak is often the drive's
  limit), and ``rms_wheel_torque`` (N m) over all wheels and periods;
- ``contact_fraction``: of wheels x periods with a normal force over ``CONTACT_N``;
- ``slip_rms``: RMS of the odometry's rigid-body residual (eqs 7/9 forwards, eq 6 by
  least squares, :meth:`~asoc_ros.kinematics.AsocKinematics.body_twist`) on the true
  wheel speeds, alpha and terrain angles, m/s: what no rigid motion explains.
"""

from __future__ import annotations

import time
import traceback

from asoc_ros.closed_loop import run_trial, TrialConfig
from asoc_ros.design.study import RATIO, TrialSettings
from asoc_ros.isotropy import robot_isotropy, TABLE_RATIOS
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.module_kinematics import MAX_TILT
from asoc_ros.path import square
from asoc_ros.robot_description import RobotDescription
from asoc_ros.sim.world import World
import numpy as np
from threadpoolctl import threadpool_limits

#: A wheel with more normal force than this touches the ground, N.
CONTACT_N = 1.0
#: Seed of the uniform caster headings the isotropy is averaged over.
ISOTROPY_SEED = 2008
#: Result columns, in the store's order (the point's parameters come first).
PARAMETER_COLUMNS = (RATIO, 'num_modules', 'l_split', 'l_offset', 'wheel_radius',
                     'suspension_stiffness', 'suspension_damping', 'sigma_cm', 'seed',
                     'planner_acceleration', 'planner_gain', 'torque_limit', 'friction',
                     'side_m', 'speed', 'suspension_travel', 'terrain', 'absolute_position',
                     'fix_noise', 'imu_yaw')
#: The parameter columns that hold true or false.
BOOLEAN_COLUMNS = ('terrain', 'absolute_position', 'imu_yaw')
METRIC_COLUMNS = ('rms_pct_body', 'contour_rms_pct_body', 'max_pct_body', 'isotropy',
                  'isotropy_on_path', 'isotropy_best_ratio', 'peak_wheel_speed',
                  'peak_wheel_torque', 'rms_wheel_torque', 'contact_fraction', 'slip_rms')
COLUMNS = ('key', 'version', 'status', 'error', *PARAMETER_COLUMNS, *METRIC_COLUMNS,
           'wall_s')


class Probe:
    """Collects the ground truth the metrics need, one control period at a time."""

    def __init__(self, robot: RobotDescription) -> None:
        self.kinematics = AsocKinematics(robot)
        self.alpha, self.beta, self.gamma = [], [], []
        self.peak_speed = self.peak_torque = self.torque_sq = 0.0
        self.contacts = self.wheels = 0
        self.slip = []

    def __call__(self, world: World, t: float) -> None:
        """Record one period (``run_trial``'s ``on_step``)."""
        reading = world.read()
        beta, gamma = world.terrain_inclination()
        self.alpha.append(reading.alpha)
        self.beta.append(beta)
        self.gamma.append(gamma)
        self.peak_speed = max(self.peak_speed, float(np.abs(reading.wheel_velocity).max()))
        self.peak_torque = max(self.peak_torque, float(np.abs(reading.wheel_effort).max()))
        self.torque_sq += float(np.square(reading.wheel_effort).sum())
        normal = world.wheel_normal_forces()
        self.contacts += int((normal > CONTACT_N).sum())
        self.wheels += normal.size
        if np.abs(gamma).max() < MAX_TILT and np.abs(beta).max() < MAX_TILT:
            self.slip.append(self.kinematics.body_twist(reading.wheel_velocity, reading.alpha,
                                                        beta, gamma).slip)

    def metrics(self, ratio: float) -> dict:
        """Return the metric columns this probe measured (module docstring)."""
        alpha, beta = np.array(self.alpha), np.array(self.beta)
        gamma = np.array(self.gamma)
        uniform = np.random.default_rng(ISOTROPY_SEED).uniform(0.0, 2.0 * np.pi, alpha.shape)
        curve = robot_isotropy(TABLE_RATIOS, uniform, beta, gamma).mean(axis=1)
        return {
            'isotropy': float(robot_isotropy(ratio, uniform, beta, gamma).mean()),
            'isotropy_on_path': float(robot_isotropy(ratio, alpha, beta, gamma).mean()),
            'isotropy_best_ratio': float(TABLE_RATIOS[int(np.argmax(curve))]),
            'peak_wheel_speed': self.peak_speed,
            'peak_wheel_torque': self.peak_torque,
            'rms_wheel_torque': float(np.sqrt(self.torque_sq / max(self.wheels, 1))),
            'contact_fraction': self.contacts / max(self.wheels, 1),
            'slip_rms': float(np.sqrt(np.mean(np.square(self.slip)))) if self.slip
            else float('nan'),
        }


def parameters(robot: RobotDescription, trial: TrialSettings) -> dict:
    """Return the parameter columns of a point."""
    values = {**{k: getattr(robot, k) for k in PARAMETER_COLUMNS if hasattr(robot, k)},
              **{k: getattr(trial, k) for k in PARAMETER_COLUMNS if hasattr(trial, k)}}
    values[RATIO] = round(robot.split_offset_ratio, 9)
    return values


def score(robot: RobotDescription, trial: TrialSettings) -> dict:
    """
    Run the square with this robot and these settings; return the metric columns.

    :raises Exception: whatever the trial raises.
    """
    probe = Probe(robot)
    config = TrialConfig(sigma_cm=trial.sigma_cm, seed=trial.seed,
                         planner_acceleration=trial.planner_acceleration,
                         planner_gain=trial.planner_gain, terrain=trial.terrain,
                         absolute_position=trial.absolute_position, fix_noise=trial.fix_noise,
                         imu_yaw=trial.imu_yaw)
    result = run_trial(config, robot, square(trial.side_m, trial.speed), trial.sim_config(),
                       on_step=probe)
    errors = result.metrics
    return {'rms_pct_body': errors.rms_pct_body,
            'contour_rms_pct_body': errors.contour_rms_pct_body,
            'max_pct_body': errors.max_pct_body, **probe.metrics(robot.split_offset_ratio)}


def run_point(payload: dict) -> dict:
    """
    Run one point given as :meth:`DesignPoint.payload`; return its result row.

    Never raises: a failure is a row with ``status`` ``failed`` and the error.  It runs
    with one BLAS thread: OpenBLAS's result bits depend on its thread count, and Ray
    gives a one-CPU task one thread (``OMP_NUM_THREADS=1``), so without the limit the
    same point differed in the 9th digit between backends (and grew to percent in
    chaotic trials).  One thread per trial is also what a pool of busy workers wants.
    """
    start = time.monotonic()
    row = {'key': payload.get('key', ''), 'version': payload.get('version', ''),
           'status': 'ok', 'error': ''}
    try:
        robot = RobotDescription.from_mapping(payload['robot'])
        trial = TrialSettings(**payload['trial'])
        row.update(parameters(robot, trial))
        with threadpool_limits(limits=1, user_api='blas'):
            row.update(score(robot, trial))
    except Exception as exc:  # noqa: B902 - a failed trial is a result, not a crash
        row['status'] = 'failed'
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        row['error'] = (f'{type(exc).__name__}: {exc} '
                        f'({frame.filename.rsplit("/", 1)[-1]}:{frame.lineno})')
    row['wall_s'] = round(time.monotonic() - start, 3)
    return row
