"""The wheels rolling in 3D (asoc_ros.rolling) and the odometry's use of it."""
import dataclasses
import math

from asoc_ros.closed_loop import run_trial, TrialConfig
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.module_kinematics import link_velocity, module_chain
from asoc_ros.odometry import OdometryConfig, OdometryEstimator
from asoc_ros.path import square
from asoc_ros.robot_description import RobotDescription
from asoc_ros.rolling import (
    axle_axes, effort_share, load_shares, MIN_SHARE, rolling_link_velocity, wheel_loads)
from asoc_ros.twist_fit import TwistFit
import mujoco
import numpy as np
import pytest

pytestmark = pytest.mark.unit

ROBOT = RobotDescription()


def test_the_axle_axes_are_the_dh_chains_axle_frame():
    rng = np.random.default_rng(20261219)
    alpha, beta = rng.uniform(-math.pi, math.pi, 4), rng.uniform(-0.6, 0.6, 4)
    chain = module_chain(ROBOT, alpha, beta)
    x_a, y_a, z_a = axle_axes(alpha, beta)
    rotation = chain.body_to_axle[:, :3, :3]
    # The D-H axle frame (eq 3) has its x along the axle to wheel 1, its y up, its z back.
    np.testing.assert_allclose(rotation[:, :, 0], -y_a, atol=1e-12)
    np.testing.assert_allclose(rotation[:, :, 1], z_a, atol=1e-12)
    np.testing.assert_allclose(rotation[:, :, 2], -x_a, atol=1e-12)
    # Beta > 0 lowers wheel 1 (on the right, -y_a); the link is l_offset ahead, h above.
    mid = chain.body_to_axle[:, :3, 3]
    wheel_1 = chain.body_to_wheel[:, 0, :3, 3]
    np.testing.assert_allclose(wheel_1, mid - 0.5 * ROBOT.l_split * y_a, atol=1e-12)
    assert np.all((wheel_1[:, 2] < mid[:, 2]) == (beta > 0.0))
    arm = chain.body_to_base[:, :3, 3] - mid
    np.testing.assert_allclose(arm, ROBOT.l_offset * x_a + [0.0, 0.0, ROBOT.h], atol=1e-12)


def test_a_level_rigid_motion_rolls_as_eq_7_says():
    kin = AsocKinematics(ROBOT)
    alpha = np.array([0.4, -1.1, 2.2, 3.0])
    twist = np.array([0.7, -0.4, 0.5])
    wheels = kin.wheel_speeds(twist, alpha).ravel()
    alpha_rate = kin.alpha_rates(twist, wheels)
    links = rolling_link_velocity(alpha, wheels, [0.0, 0.0, twist[2]], alpha_rate, 0.0,
                                  ROBOT.wheel_radius, ROBOT.l_offset, ROBOT.h)
    np.testing.assert_allclose(links, link_velocity(ROBOT, twist), atol=1e-12)
    fit = TwistFit(kin).body_twist(wheels, alpha, rates=([0.0, 0.0, twist[2]], alpha_rate,
                                                         np.zeros(4)))
    np.testing.assert_allclose(fit.twist, twist, atol=1e-12)
    assert fit.slip < 1e-12


def test_a_rolling_axle_moves_its_link_sideways_without_turning_its_wheels():
    # The body still, an axle rolling at 1 rad/s (beta_dot) on flat ground: the wheels
    # roll sideways like balls, and the axle centre moves by R times the rate to wheel 1.
    alpha = np.zeros(4)
    links = rolling_link_velocity(alpha, np.zeros(8), np.zeros(3), np.zeros(4),
                                  [1.0, 0.0, 0.0, 0.0], ROBOT.wheel_radius, ROBOT.l_offset,
                                  ROBOT.h)
    np.testing.assert_allclose(links[0], [0.0, -ROBOT.wheel_radius], atol=1e-12)
    np.testing.assert_allclose(links[1:], 0.0, atol=1e-12)


def test_each_wheel_gives_the_midpoint_as_its_centre_less_the_axles_turn():
    # A level rigid motion turning the casters: both wheels agree, so any shares give
    # eq 7's link velocities; the lean term has the wrong sign if they do not.
    kin = AsocKinematics(ROBOT)
    alpha = np.array([0.4, -1.1, 2.2, 3.0])
    twist = np.array([0.7, -0.4, 0.5])
    wheels = kin.wheel_speeds(twist, alpha).ravel()
    rates = ([0.0, 0.0, twist[2]], kin.alpha_rates(twist, wheels), np.zeros(4))
    for share in ([1.0, 0.0], [0.0, 1.0], [0.3, 0.7]):
        links = rolling_link_velocity(alpha, wheels, *rates, ROBOT.wheel_radius,
                                      ROBOT.l_offset, ROBOT.h, wheel_share=share,
                                      l_split=ROBOT.l_split)
        np.testing.assert_allclose(links, link_velocity(ROBOT, twist), atol=1e-12)
    # A wheel spinning in the air (no torque) moves its module's link by its least share.
    free = wheels.copy()
    free[1] += 10.0
    effort = np.ones(8)
    effort[1] = 0.0
    fit = TwistFit(kin)
    with_share = fit.body_twist(free, alpha, rates=rates, wheel_effort=effort)
    half = fit.body_twist(free, alpha, rates=rates)
    error = np.abs(with_share.twist - twist).max()
    assert error < 0.2 * np.abs(half.twist - twist).max()
    assert error < MIN_SHARE * 10.0 * ROBOT.wheel_radius


def test_effort_shares_split_each_axle_by_its_drive_torque():
    share = effort_share([2.0, -2.0, 3.0, -1.0, 0.0, 0.0, 0.0, 5.0])
    np.testing.assert_allclose(share.sum(axis=1), 1.0)
    root = math.sqrt(3.0)  # the square roots of the torques: 3 N m against 1
    np.testing.assert_allclose(share[:3], [[0.5, 0.5], [root / (root + 1.0), 1.0 / (root + 1.0)],
                                           [0.5, 0.5]])
    assert share[3, 0] == pytest.approx(MIN_SHARE / (1.0 + MIN_SHARE))  # in the air
    with pytest.raises(ValueError, match='wheel_effort'):
        effort_share([math.nan] * 8)
    with pytest.raises(ValueError, match='wheel split'):
        rolling_link_velocity(np.zeros(4), np.ones(8), np.zeros(3), np.zeros(4), np.zeros(4),
                              ROBOT.wheel_radius, ROBOT.l_offset, ROBOT.h, wheel_share=share)


def test_load_shares_split_each_axle_by_its_load():
    share = load_shares([[30.0, 10.0], [0.0, 0.0], [-5.0, 20.0]])
    np.testing.assert_allclose(share[:2], [[0.75, 0.25], [0.5, 0.5]])
    assert share[2, 0] == pytest.approx(MIN_SHARE / (1.0 + MIN_SHARE))  # no load: the least
    # An axle's lateral force is balanced by its load difference: R F_y = (N1 - N2) l / 2.
    loads = wheel_loads([[0.0, 10.0, 40.0], [0.0, -100.0, 40.0]], 0.2, 0.1)
    np.testing.assert_allclose(loads, [[25.0, 15.0], [0.0, 70.0]])
    with pytest.raises(ValueError, match='axle_force'):
        wheel_loads([[math.nan, 0.0, 1.0]], 0.2, 0.1)


def test_the_axle_force_sensor_tells_each_wheels_load_as_mujocos_contacts_do():
    """wheel_loads of the sensor's reading against MuJoCo's contact forces, sigma 3 cm."""
    pairs = []

    def on_step(world, t):
        force = world.read().axle_force
        pairs.append((wheel_loads(force, ROBOT.l_split, ROBOT.wheel_radius),
                      wheel_loads(force * [1.0, -1.0, 1.0], ROBOT.l_split, ROBOT.wheel_radius),
                      world.wheel_normal_forces()))

    run_trial(TrialConfig(sigma_cm=3.0, seed=0, perfect_state=True, noise=False,
                          planner_acceleration=5.0), trajectory=square(2.0), on_step=on_step)
    est, mirrored, truth = (np.concatenate([p[k] for p in pairs]).ravel() for k in range(3))
    corr = np.corrcoef(est, truth)[0, 1]
    rms = float(np.sqrt(np.mean((est - truth) ** 2)))
    wrong = np.corrcoef(mirrored, truth)[0, 1]
    print(f'loads: correlation {corr:.3f} (wheels swapped {wrong:.3f}), RMS {rms:.1f} N '
          f'against a std of {truth.std():.1f} N')
    # Measured on 2026-12-20 (seed 0, a 2 m square): 0.87 and 11.2 N against 19.7; the
    # sensor also feels the axle's own weight and inertia.  The lateral force's moment with
    # the wrong sign (the wheels swapped) tells nothing: -0.14.
    assert corr > 0.8 and rms < 0.7 * truth.std(), (corr, rms)
    assert wrong < 0.2, wrong


@pytest.mark.parametrize('num_modules', [3, 4, 6])
def test_the_float_fit_rolls_as_numpys(num_modules):
    rng = np.random.default_rng(20261219 + num_modules)
    kin = AsocKinematics(RobotDescription(num_modules=num_modules))
    fit = TwistFit(kin)
    n = num_modules
    for _ in range(40):
        case = {'wheel_speeds': rng.uniform(-20.0, 20.0, 2 * n),
                'alpha': rng.uniform(-math.pi, math.pi, n),
                'beta': rng.uniform(-0.6, 0.6, n), 'gamma': rng.uniform(-0.6, 0.6, (n, 2)),
                'robust_scale': 0.1,
                'rates': (rng.uniform(-2.0, 2.0, 3), rng.uniform(-2.0, 2.0, n),
                          rng.uniform(-2.0, 2.0, n)),
                'wheel_effort': rng.uniform(-2.0, 2.0, 2 * n) * rng.integers(0, 2, 2 * n)}
        shares = {'wheel_share': load_shares(rng.uniform(-5.0, 50.0, (n, 2)))}
        for extra in ({}, shares):  # the torque's shares, or given ones in their place
            ref, got = kin.body_twist(**case, **extra), fit.body_twist(**case, **extra)
            np.testing.assert_allclose(got.twist, ref.twist, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(got.residual, ref.residual, rtol=1e-10, atol=1e-12)
            assert got.slip == pytest.approx(ref.slip, rel=1e-12, abs=1e-15)
        assert not np.allclose(got.twist, fit.body_twist(**case).twist)  # the shares count
    with pytest.raises(ValueError, match='alpha_rate'):
        fit.body_twist(case['wheel_speeds'], case['alpha'],
                       rates=(np.zeros(3), np.full(n, np.nan), np.zeros(n)))


def test_mujocos_links_move_as_the_wheels_roll_in_3d():
    """On sigma 3 cm the 3D model predicts MuJoCo's link velocities better than eq 7."""
    errors = {'planar': [], 'rolling': [], 'contact': []}
    along = {name: [] for name in errors}  # the error along the link's own velocity
    kin = AsocKinematics(ROBOT)

    def on_step(world, t):
        model, data, r = world.model, world.data, world.read()
        rotation = data.xmat[model.body('chassis').id].reshape(3, 3)
        beta, gamma = world.terrain_inclination()
        truth = []
        for n in range(1, ROBOT.num_modules + 1):
            velocity = np.zeros(6)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY,
                                     model.body(f'asoc_{n}_link').id, velocity, 0)
            truth.append((rotation.T @ velocity[3:])[:2])  # the body frame's x-y
        truth = np.array(truth)
        speed = np.linalg.norm(truth, axis=1)
        rates = (r.imu_angular_velocity, r.alpha_rate, r.beta_rate)  # body frame
        for name, share in (('planar', None), ('rolling', None),
                            ('contact', effort_share(r.wheel_effort))):
            if name == 'planar':
                links = kin.body_twist(r.wheel_velocity, r.alpha, r.beta, gamma)
                predicted = links.residual + (kin.link_map @ links.twist).reshape(-1, 2)
            else:
                predicted = rolling_link_velocity(r.alpha, r.wheel_velocity, *rates,
                                                  ROBOT.wheel_radius, ROBOT.l_offset,
                                                  ROBOT.h, r.beta, gamma, share,
                                                  ROBOT.l_split)
            errors[name].append(np.linalg.norm(predicted - truth, axis=1))
            moving = speed > 0.3
            along[name].append(np.sum((predicted - truth)[moving] * truth[moving], axis=1)
                               / speed[moving])

    run_trial(TrialConfig(sigma_cm=3.0, seed=0, perfect_state=True,
                          planner_acceleration=5.0), trajectory=square(2.0), on_step=on_step)
    rms = {k: float(np.sqrt(np.mean(np.square(np.concatenate(v))))) for k, v in errors.items()}
    bias = {k: float(np.mean(np.concatenate(v))) for k, v in along.items()}
    print({k: f'RMS {rms[k] * 100:.1f} cm/s, along-track {bias[k] * 100:+.2f} cm/s'
           for k in rms})
    # Measured on 2026-12-19: 23.2 cm/s planar, 15.1 rolling (the rest is slip: corners).
    assert rms['rolling'] < 0.8 * rms['planar'], rms
    # A wheel in the air spins with nothing under it: rolling on half each, the links run
    # 3.46 cm/s behind MuJoCo's; by the torque shares 2.28, at 14.9 cm/s RMS against 15.1
    # (2026-12-20; by |tau| rather than its root: 1.64 behind, 15.3 RMS).
    assert abs(bias['contact']) < 0.8 * abs(bias['rolling']), bias
    assert rms['contact'] < rms['rolling'], rms


def test_the_odometry_rolls_only_with_the_gyro_and_the_joint_rates():
    alpha = np.array([0.4, -1.1, 2.2, 3.0])
    wheels = np.array([3.0, 2.0, 3.5, 2.5, 3.0, 3.1, 2.0, 2.2])
    gyro, alpha_rate, beta_rate = np.array([0.3, -0.2, 0.1]), np.full(4, 0.2), np.full(4, 0.5)

    def twist(config, **rates):
        odometry = OdometryEstimator(ROBOT, config)
        odometry.predict(wheels, alpha, 0.01, angular_velocity=gyro, **rates)
        return odometry.twist

    both = {'alpha_rate': alpha_rate, 'beta_rate': beta_rate}
    planar = twist(OdometryConfig(rolling=False), **both)
    rolling = twist(OdometryConfig(), **both)
    assert not np.allclose(rolling, planar)
    np.testing.assert_array_equal(twist(OdometryConfig(), alpha_rate=alpha_rate), planar)
    no_gyro = dataclasses.replace(OdometryConfig(), use_gyro=False)
    np.testing.assert_array_equal(twist(no_gyro, **both),
                                  twist(dataclasses.replace(no_gyro, rolling=False), **both))
