"""The base's roll, pitch and height in the odometry's 3D poses (REP-105 in 3D)."""
import math

from asoc_ros.geometry import axis_angle_quaternion, quat_to_matrix, quaternion_multiply, yaw_of
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.odometry import OdometryEstimator
from asoc_ros.robot_description import RobotDescription
from asoc_ros.tf_buffer import matrix_of
from asoc_ros.tilt import pose_quaternion, roll_pitch, Tilt
from asoc_ros.wire import wire_yaw
import numpy as np
import pytest

pytestmark = pytest.mark.unit

ROBOT = RobotDescription()
X, Y, Z = np.eye(3)


def test_the_pose_quaternion_is_yaw_after_pitch_after_roll():
    rng = np.random.default_rng(3)
    for yaw, roll, pitch in rng.uniform([-3.1, -1.0, -1.2], [3.1, 1.0, 1.2], (50, 3)):
        q = pose_quaternion(yaw, roll, pitch)
        expected = quaternion_multiply(axis_angle_quaternion(Z, yaw), quaternion_multiply(
            axis_angle_quaternion(Y, pitch), axis_angle_quaternion(X, roll)))
        np.testing.assert_allclose(q, expected, atol=1e-12)
        assert roll_pitch(q) == pytest.approx((roll, pitch), abs=1e-12)
        assert yaw_of(q) == pytest.approx(yaw, abs=1e-12)  # the followers' heading
    assert pose_quaternion(0.7) == pytest.approx(axis_angle_quaternion(Z, 0.7), abs=1e-15)


def test_map_to_odom_stays_planar_when_both_poses_share_the_tilt_and_height():
    # map -> base_link (the fixes moved it) and odom -> base_link (dead reckoning) with one
    # roll, pitch and height: their difference, map -> odom, turns about z only.
    roll, pitch, z = 0.2, -0.15, 0.31
    fused = matrix_of((1.3, -0.4, z), pose_quaternion(0.9, roll, pitch))
    dead = matrix_of((1.1, -0.2, z), pose_quaternion(0.8, roll, pitch))
    map_odom = fused @ np.linalg.inv(dead)
    expected = quat_to_matrix(pose_quaternion(0.1))
    np.testing.assert_allclose(map_odom[:3, :3], expected, atol=1e-12)
    assert map_odom[2, 3] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(map_odom[:2, 3], [1.3, -0.4] - expected[:2, :2] @ [1.1, -0.2],
                               atol=1e-12)


def test_the_odometry_takes_the_imus_tilt_and_holds_the_start_height():
    kin = AsocKinematics(ROBOT)
    alpha = np.zeros(4)
    wheels = kin.wheel_speeds([0.5, 0.0, 0.0], alpha).ravel()
    tilted = axis_angle_quaternion((1.0, -0.5, 0.0), math.radians(8.0))
    level, still = OdometryEstimator(ROBOT, z=0.25), OdometryEstimator(ROBOT, z=0.25)
    for _ in range(100):
        level.predict(wheels, alpha, 0.01, specific_force=[0.0, 0.0, 9.81],
                      attitude=tilted)
        still.predict(wheels, alpha, 0.01)  # no IMU attitude: level, as it started
    assert (level.tilt.roll, level.tilt.pitch) == pytest.approx(roll_pitch(tilted), abs=1e-12)
    assert math.degrees(math.hypot(level.tilt.roll, level.tilt.pitch)) == pytest.approx(
        8.0, rel=0.02)
    assert (still.tilt.roll, still.tilt.pitch) == (0.0, 0.0)
    assert level.tilt.z == still.tilt.z == 0.25  # no fix carries a height
    # A bad attitude is refused and leaves the tilt as it was.
    with pytest.raises(ValueError):
        level.predict(wheels, alpha, 0.01, specific_force=[0.0, 0.0, 9.81],
                      attitude=[math.nan, 0.0, 0.0, 1.0])
    assert (level.tilt.roll, level.tilt.pitch) == pytest.approx(roll_pitch(tilted), abs=1e-12)
    with pytest.raises(ValueError):
        Tilt(math.inf)


def test_the_trials_heading_is_read_back_from_the_tilted_quaternion():
    from asoc_ros.safety import yaw_of_quaternion
    rng = np.random.default_rng(5)
    headings = rng.uniform(-math.pi, math.pi, 200)
    for yaw in headings:
        q = pose_quaternion(yaw, 0.03, -0.02)
        assert wire_yaw(yaw, 0.03, -0.02) == yaw_of_quaternion(*q)
    # Untilted, the nodes' yaw quaternion to the bit: the fixes' headings read back as before.
    from asoc_ros.geometry import yaw_quaternion
    for yaw in headings:
        assert pose_quaternion(yaw) == yaw_quaternion(yaw)
        assert wire_yaw(yaw) == yaw_of_quaternion(*yaw_quaternion(yaw))
