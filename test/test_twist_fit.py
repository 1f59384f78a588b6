"""The odometry's float least squares (twist_fit) against numpy's body_twist, its reference."""
import math

from asoc_ros.kinematics import AsocKinematics
from asoc_ros.robot_description import RobotDescription
from asoc_ros.twist_fit import TwistFit
import numpy as np
import pytest

pytestmark = pytest.mark.unit


def random_case(rng, n):
    tilt = math.radians(35)
    return {'wheel_speeds': rng.uniform(-20.0, 20.0, 2 * n),
            'alpha': rng.uniform(-math.pi, math.pi, n),
            'beta': rng.uniform(-tilt, tilt, n), 'gamma': rng.uniform(-tilt, tilt, (n, 2))}


@pytest.mark.parametrize('num_modules', [3, 4, 6])
@pytest.mark.parametrize('variant', ['flat', 'terrain', 'robust', 'weights', 'both'])
def test_float_fit_is_numpys_least_squares(num_modules, variant):
    rng = np.random.default_rng(20261218 + num_modules)
    kin = AsocKinematics(RobotDescription(num_modules=num_modules))
    fit = TwistFit(kin)
    for _ in range(40):
        case = random_case(rng, num_modules)
        if variant == 'flat':
            del case['beta'], case['gamma']
        if variant in ('robust', 'both'):
            case['robust_scale'] = 0.1
        if variant in ('weights', 'both'):
            case['weights'] = rng.uniform(0.0, 2.0, num_modules)
        ref, got = kin.body_twist(**case), fit.body_twist(**case)
        np.testing.assert_allclose(got.twist, ref.twist, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.residual, ref.residual, rtol=1e-10, atol=1e-12)
        assert got.residual.shape == (num_modules, 2)
        assert got.slip == pytest.approx(ref.slip, rel=1e-12, abs=1e-15)


def test_a_rigid_motion_fits_exactly_and_a_slipping_module_is_discounted():
    kin = AsocKinematics(RobotDescription())
    fit = TwistFit(kin)
    alpha = np.array([0.3, -0.2, 1.0, 2.0])
    twist = np.array([0.8, 0.3, 0.2])
    wheels = kin.wheel_speeds(twist, alpha).ravel()
    exact = fit.body_twist(wheels, alpha)
    np.testing.assert_allclose(exact.twist, twist, atol=1e-12)
    assert exact.slip < 1e-12
    wheels[2] *= 2.5  # module 2 spins (airborne or slipping)
    plain = fit.body_twist(wheels, alpha).twist
    robust = fit.body_twist(wheels, alpha, robust_scale=0.1).twist
    assert np.linalg.norm(robust - twist) < 0.5 * np.linalg.norm(plain - twist)


@pytest.mark.parametrize('change, match', [
    ({'wheel_speeds': np.zeros(7)}, '8 values'),
    ({'alpha': np.zeros(3)}, '4 values'),
    ({'wheel_speeds': np.r_[np.zeros(7), np.nan]}, 'finite'),
    ({'alpha': np.r_[np.zeros(3), np.inf]}, 'finite'),
    ({'beta': np.full(4, 1.6)}, 'beta'),
    ({'gamma': np.r_[np.zeros(7), np.nan]}, 'gamma must be finite'),
    ({'weights': np.r_[1.0, 1.0, 1.0, -1.0]}, '>= 0'),
    ({'weights': np.zeros(4)}, 'not all zero'),
])
def test_bad_input_is_rejected_as_the_reference_rejects_it(change, match):
    kin = AsocKinematics(RobotDescription())
    args = {'wheel_speeds': np.ones(8), 'alpha': np.zeros(4), 'beta': np.zeros(4),
            'gamma': np.zeros((4, 2))}
    args.update(change)
    with pytest.raises(ValueError):
        kin.body_twist(**args)
    with pytest.raises(ValueError, match=match):
        TwistFit(kin).body_twist(**args)
