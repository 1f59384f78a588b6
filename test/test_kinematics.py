"""Kinematics against analytic truth: round trips, rigid-body consistency, D-H geometry."""
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.module_kinematics import (
    axle_yaw_rate, dh_transform, link_velocity, module_angles, module_chain, module_forward,
    module_inverse, module_jacobian
)
from asoc_ros.robot_description import RobotDescription
import numpy as np
import pytest

pytestmark = pytest.mark.unit

ROBOT = RobotDescription()
RNG_SEED = 20261212


@pytest.fixture
def rng():
    return np.random.default_rng(RNG_SEED)


def random_state(rng, n=ROBOT.num_modules, tilt=np.radians(35)):
    return (rng.uniform(-np.pi, np.pi, n), rng.uniform(-tilt, tilt, n),
            rng.uniform(-tilt, tilt, (n, 2)))


def test_eq7_times_eq8_is_identity(rng):
    alpha = rng.uniform(-np.pi, np.pi, 500)
    beta = rng.uniform(-1.2, 1.2, 500)
    gamma = rng.uniform(-1.2, 1.2, (500, 2))
    jac = module_jacobian(alpha, 0.1, 0.2, beta, gamma)
    # The inverse of eq 9 column by column: apply module_inverse to the unit vectors.
    inv = np.stack([module_inverse(alpha, np.broadcast_to(e, (500, 2)), 0.1, 0.2, beta, gamma)
                    for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(jac @ inv, np.broadcast_to(np.eye(2), (500, 2, 2)), atol=1e-12)
    np.testing.assert_allclose(inv @ jac, np.broadcast_to(np.eye(2), (500, 2, 2)), atol=1e-12)


def test_eq7_determinant_is_minus_offset_over_effective_split(rng):
    alpha = rng.uniform(-np.pi, np.pi, 100)
    beta = rng.uniform(-1.0, 1.0, 100)
    det = np.linalg.det(module_jacobian(alpha, 0.1, 0.2, beta))
    np.testing.assert_allclose(det, -0.1 / (0.2 * np.cos(beta)), rtol=1e-12)


def test_module_forward_inverse_round_trip(rng):
    alpha, beta, gamma = random_state(rng, 200)
    link = rng.normal(size=(200, 2))
    wheels = module_inverse(alpha, link, 0.1, 0.2, beta, gamma)
    np.testing.assert_allclose(module_forward(alpha, wheels, 0.1, 0.2, beta, gamma), link,
                               atol=1e-12)


def test_straight_rolling_when_caster_points_along_the_motion():
    # alpha = direction of travel: both wheels roll at the link speed (eq 8).
    for alpha in (0.0, 0.7, -2.0):
        v = module_inverse(np.array(alpha), 1.3 * np.array([np.cos(alpha), np.sin(alpha)]),
                           0.1, 0.2)
        np.testing.assert_allclose(v, [1.3, 1.3], atol=1e-12)


def test_wheel_speeds_to_twist_round_trip(rng):
    kin = AsocKinematics(ROBOT)
    for _ in range(50):
        alpha, beta, gamma = random_state(rng)
        twist = rng.normal(size=3)
        omega = kin.wheel_speeds(twist, alpha, beta, gamma)
        assert omega.shape == (4, 2)
        solution = kin.body_twist(omega, alpha, beta, gamma)
        np.testing.assert_allclose(solution.twist, twist, atol=1e-12)
        assert solution.slip < 1e-12


def test_slip_residual_detects_a_slipping_wheel(rng):
    kin = AsocKinematics(ROBOT)
    alpha = rng.uniform(-np.pi, np.pi, 4)
    omega = kin.wheel_speeds([1.0, 0.5, 0.2], alpha)
    omega[2, 1] *= 0.7  # one wheel slips by 30 %
    assert kin.body_twist(omega, alpha).slip > 1e-3


def _joint_velocities_from_axles(robot, wheel_v, alpha, beta, gamma):
    """
    Velocity of each alpha axis implied by its axle's wheels, shape (N, 2).

    The axle is built from the D-H chain (positions); the wheels move along the caster
    heading with the given forward speeds and no lateral slip.  Nothing from eqs 6-9 is
    used, so this is an independent check of the wheel speeds.
    """
    chain = module_chain(robot, alpha, beta)
    wheels = chain.body_to_wheel[:, :, :2, 3]          # (N, 2, 2) horizontal projections
    joints = chain.body_to_base[:, :2, 3]              # (N, 2) alpha axes
    heading = np.stack([np.cos(alpha), np.sin(alpha)], -1)
    u = (wheel_v * np.cos(gamma))[..., None] * heading[:, None, :]  # horizontal velocities
    out = []
    for n in range(robot.num_modules):
        d, du = wheels[n, 1] - wheels[n, 0], u[n, 1] - u[n, 0]
        yaw_rate = (d[0] * du[1] - d[1] * du[0]) / (d @ d)
        # The same rigid-body yaw rate is what axle_yaw_rate reports.
        assert axle_yaw_rate(wheel_v[n], robot.l_split, beta[n], gamma[n]) == \
            pytest.approx(yaw_rate, abs=1e-9)
        arm = joints[n] - wheels[n, 0]
        out.append(u[n, 0] + yaw_rate * np.array([-arm[1], arm[0]]))
    return np.array(out), joints


def _distance_rates(points, velocities):
    """d/dt |p_i - p_j|^2 / 2 for every pair: all zero for a rigid body."""
    i, j = np.triu_indices(len(points), 1)
    return np.einsum('kd,kd->k', velocities[i] - velocities[j], points[i] - points[j])


@pytest.mark.parametrize('num_modules', [2, 3, 4, 6])
def test_wheel_speeds_are_one_rigid_body_motion(rng, num_modules):
    robot = RobotDescription(num_modules=num_modules)
    kin = AsocKinematics(robot)
    for _ in range(20):
        alpha, beta, gamma = random_state(rng, num_modules)
        twist = rng.normal(size=3)
        wheel_v = kin.wheel_speeds(twist, alpha, beta, gamma) * robot.wheel_radius
        v_joint, p = _joint_velocities_from_axles(robot, wheel_v, alpha, beta, gamma)
        # Every alpha axis moves as the point p of one body translating and yawing.
        expected = twist[:2] + twist[2] * np.stack([-p[:, 1], p[:, 0]], -1)
        np.testing.assert_allclose(v_joint, expected, atol=1e-9)
        np.testing.assert_allclose(_distance_rates(p, v_joint), 0.0, atol=1e-9)


def test_printed_eq6_rotation_term_is_not_rigid(rng):
    """Wheel speeds from the printed (radial) eq 6 would stretch the body."""
    alpha, beta, gamma = random_state(rng)
    zeta = module_angles(4)
    omega = 1.0
    printed = omega * ROBOT.body_radius * np.stack([np.cos(zeta), np.sin(zeta)], -1)
    wheel_v = module_inverse(alpha, printed, ROBOT.l_offset, ROBOT.l_split, beta, gamma)
    v_joint, p = _joint_velocities_from_axles(ROBOT, wheel_v, alpha, beta, gamma)
    assert np.max(np.abs(_distance_rates(p, v_joint))) > 0.1
    # The corrected term is tangential, and rigid.
    corrected = link_velocity(ROBOT, [0.0, 0.0, omega])
    wheel_v = module_inverse(alpha, corrected, ROBOT.l_offset, ROBOT.l_split, beta, gamma)
    v_joint, p = _joint_velocities_from_axles(ROBOT, wheel_v, alpha, beta, gamma)
    np.testing.assert_allclose(_distance_rates(p, v_joint), 0.0, atol=1e-9)


def test_dh_chain_matches_hand_built_pose(rng):
    robot = RobotDescription(body_radius=0.45, h=0.12, l_offset=0.11, l_split=0.23)
    alpha, beta, _ = random_state(rng)
    chain = module_chain(robot, alpha, beta)
    zeta = module_angles(4)
    up = np.array([0.0, 0.0, 1.0])
    for n in range(4):
        heading = np.array([np.cos(alpha[n]), np.sin(alpha[n]), 0.0])
        left = np.array([-np.sin(alpha[n]), np.cos(alpha[n]), 0.0])
        joint = np.array([robot.body_radius * np.cos(zeta[n]),
                          robot.body_radius * np.sin(zeta[n]), 0.0])
        axle = joint - robot.h * up - robot.l_offset * heading
        axle_dir = np.cos(beta[n]) * -left - np.sin(beta[n]) * up  # toward wheel 1
        np.testing.assert_allclose(chain.body_to_base[n, :3, 3], joint, atol=1e-12)
        np.testing.assert_allclose(chain.body_to_axle[n, :3, 3], axle, atol=1e-12)
        for m, side in enumerate((1.0, -1.0)):
            np.testing.assert_allclose(chain.body_to_wheel[n, m, :3, 3],
                                       axle + side * robot.l_split / 2 * axle_dir, atol=1e-12)
            rot = chain.body_to_wheel[n, m, :3, :3]
            np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
            assert np.linalg.det(rot) == pytest.approx(1.0)
            # The wheel frame's x axis is the axle; its -z axis the rolling direction.
            np.testing.assert_allclose(rot[:, 0], axle_dir, atol=1e-12)
            np.testing.assert_allclose(-rot[:, 2], heading, atol=1e-12)


def test_dh_transform_is_the_standard_link():
    t = dh_transform(0.3, np.pi / 2, 2.0, np.pi / 2)
    # Rz(90) Tz(0.3) Tx(2) Rx(90): origin at (0, 2, 0.3), z axis along -x.
    np.testing.assert_allclose(t[:3, 3], [0.0, 2.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(t[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize('bad', [
    {'twist': [np.nan, 0, 0]}, {'twist': [1, 2]}, {'alpha': np.zeros(3)},
    {'alpha': [0, 0, np.inf, 0]}, {'beta': np.full(4, np.radians(89))},
    {'gamma': np.zeros((4, 3))},
])
def test_bad_input_raises_value_error(bad):
    kin = AsocKinematics(ROBOT)
    args = {'twist': [1.0, 0.0, 0.0], 'alpha': np.zeros(4), 'beta': None, 'gamma': None}
    args.update(bad)
    with pytest.raises(ValueError):
        kin.wheel_speeds(**args)


def test_body_twist_rejects_wrong_length():
    with pytest.raises(ValueError, match='8 values'):
        AsocKinematics(ROBOT).body_twist(np.zeros(7), np.zeros(4))


@pytest.mark.parametrize('num_modules', [3, 4, 6])
def test_the_per_module_loop_is_the_vectorised_eqs_6_and_9(rng, num_modules):
    """wheel_speeds (plain floats: the hot path) against link_velocity and module_inverse."""
    robot = RobotDescription(num_modules=num_modules)
    kin = AsocKinematics(robot)
    for _ in range(50):
        alpha, beta, gamma = random_state(rng, num_modules)
        twist = rng.normal(size=3)
        links = link_velocity(robot, twist)
        for b, g in ((None, None), (beta, None), (None, gamma), (beta, gamma)):
            expected = module_inverse(alpha, links, robot.l_offset, robot.l_split, b, g)
            np.testing.assert_allclose(kin.wheel_speeds(twist, alpha, b, g) * robot.wheel_radius,
                                       expected, rtol=1e-12, atol=1e-12)
        # Lists, tuples and arrays are the same input.
        assert kin.wheel_speed_list(twist.tolist(), tuple(alpha), list(beta), gamma) == \
            kin.wheel_speeds(twist, alpha, beta, gamma).reshape(-1).tolist()
