"""The odometry's noise model: its covariance grows with the distance and the roughness."""
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.odometry import OdometryConfig, OdometryEstimator
from asoc_ros.robot_description import RobotDescription
import numpy as np
import pytest

pytestmark = pytest.mark.unit

ROBOT = RobotDescription()


def _grown(config: OdometryConfig, beta) -> float:
    """Return the x variance one metre (1 m/s for 1 s, straight ahead) adds."""
    kin = AsocKinematics(ROBOT)
    alpha, dt = np.zeros(4), 0.01
    wheels = kin.wheel_speeds([1.0, 0.0, 0.0], alpha)
    odom = OdometryEstimator(ROBOT, config)
    before = odom.covariance[0, 0]
    for _ in range(100):
        odom.predict(wheels, alpha, dt, beta=beta)
    return odom.covariance[0, 0] - before


@pytest.mark.parametrize('terrain', [True, False])
def test_the_position_variance_grows_per_metre_with_the_axles_roll(terrain):
    """distance_noise^2 + beta_noise^2 mean(beta^2) per metre, terrain knowledge or not."""
    config = OdometryConfig(distance_noise=0.005, beta_noise=0.1,
                            terrain_compensation=terrain)
    flat = _grown(config, np.zeros(4))
    rough = _grown(config, np.array([0.1, -0.1, 0.2, 0.0]))  # mean square 0.015 rad^2
    assert flat == pytest.approx(0.005 ** 2, abs=1e-9)
    assert rough == pytest.approx(0.005 ** 2 + 0.1 ** 2 * 0.015, abs=1e-9)
    assert _grown(config, None) == pytest.approx(flat, rel=1e-9)  # no encoder: flat's
    assert _grown(OdometryConfig(distance_noise=0.005, beta_noise=0.0,
                                 terrain_compensation=terrain), np.full(4, 0.2)) \
        == pytest.approx(flat, rel=1e-9)


def test_a_nan_beta_is_refused_and_changes_nothing():
    """Bad input: one ValueError, the pose and covariance as they were."""
    odom = OdometryEstimator(ROBOT, OdometryConfig(terrain_compensation=False))
    alpha = np.zeros(4)
    wheels = AsocKinematics(ROBOT).wheel_speeds([1.0, 0.0, 0.0], alpha)
    odom.predict(wheels, alpha, 0.01, beta=np.zeros(4))
    pose, covariance = odom.pose.copy(), odom.covariance.copy()
    with pytest.raises(ValueError, match='beta'):
        odom.predict(wheels, alpha, 0.01, beta=np.array([0.0, np.nan, 0.0, 0.0]))
    np.testing.assert_array_equal(odom.pose, pose)
    np.testing.assert_array_equal(odom.covariance, covariance)


def test_a_negative_beta_noise_is_an_invalid_parameter():
    with pytest.raises(ValueError, match='beta_noise'):
        OdometryConfig(beta_noise=-0.1)
