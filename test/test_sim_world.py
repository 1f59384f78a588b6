"""The headless MuJoCo world (tier 1: no rclpy)."""
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.robot_description import JointNames, RobotDescription
from asoc_ros.sim.model import SimConfig
from asoc_ros.sim.world import World
from asoc_ros.terrain import Terrain, TerrainConfig
import mujoco
import numpy as np
import pytest

pytestmark = pytest.mark.unit

G = 9.81


@pytest.fixture(scope='module')
def flat_world():
    return World(RobotDescription())


@pytest.mark.parametrize('num_modules', [2, 3, 4, 5, 6])
def test_robot_settles_on_flat_ground_with_every_wheel_loaded(num_modules):
    robot = RobotDescription(num_modules=num_modules)
    world = World(robot)
    for _ in range(50):
        world.step(np.zeros(robot.num_wheels))
    normal = world.wheel_normal_forces()
    assert normal.shape == (num_modules, 2)
    assert np.all(normal > 1.0), normal
    assert normal.sum() == pytest.approx(robot.mass * G, rel=0.05)
    reading = world.read()
    # The axle sensors carry everything but the mass below them (axle and wheels).
    axle_load = reading.axle_force[:, 2].sum() + num_modules * robot.unsprung_mass_per_module * G
    assert axle_load == pytest.approx(robot.mass * G, rel=0.05)
    assert np.all(reading.axle_force[:, 2] > 0)  # load points up in the axle frame
    x, y, yaw = world.base_pose()
    assert abs(x) < 0.02 and abs(y) < 0.02 and abs(yaw) < 0.01


def test_equal_wheel_speeds_move_the_body_as_eq7_predicts(flat_world):
    world = flat_world
    world.reset()
    robot = world.robot
    omega = 6.0
    for _ in range(150):  # 1.5 s: spin-up, then steady rolling
        world.step(np.full(robot.num_wheels, omega))
    start = world.base_pose()
    t0 = world.time
    for _ in range(100):
        world.step()
    end = world.base_pose()
    reading = world.read()
    speed = np.hypot(end[0] - start[0], end[1] - start[1]) / (world.time - t0)
    heading = np.arctan2(np.sin(reading.alpha).mean(), np.cos(reading.alpha).mean())
    # Eq 7 with V1 = V2 = R omega: the link, hence the body, moves at R omega along alpha.
    assert speed == pytest.approx(robot.wheel_radius * omega, rel=0.10)
    assert abs(heading) < 0.05
    assert abs(end[1] - start[1]) < 0.05 * abs(end[0] - start[0])


def test_inverse_kinematics_strafes_the_body(flat_world):
    world = flat_world
    world.reset()
    kin = AsocKinematics(world.robot)
    for _ in range(300):
        r = world.read()
        world.step(kin.wheel_speeds([0.0, 0.4, 0.0], r.alpha).ravel())
    x, y, yaw = world.base_pose()
    assert y == pytest.approx(0.4 * world.time, rel=0.15)
    assert abs(x) < 0.1 and abs(yaw) < np.radians(5)


@pytest.mark.parametrize('sigma', [0.015, 0.022, 0.03, 0.045])
def test_generated_terrain_reproduces_sigma(sigma):
    for seed in range(3):
        stats = Terrain(TerrainConfig(sigma=sigma, seed=seed)).statistics()
        assert stats['sigma_m'] == pytest.approx(sigma, rel=0.10)


def test_hfield_matches_the_terrain_model():
    world = World(RobotDescription(), terrain=TerrainConfig(sigma=0.045, seed=3))
    rng = np.random.default_rng(0)
    model, data = world.model, world.data
    geom = np.zeros(1, np.int32)
    terrain_group = np.array([1, 0, 0, 0, 0, 0], np.uint8)  # hit group 0 geoms only
    # Away from the robot (at the origin, 0.7 m reach), every downward ray hits the ground.
    for x, y in rng.uniform(1.5, 6.5, (50, 2)):
        dist = mujoco.mj_ray(model, data, np.array([x, y, 3.0]), np.array([0.0, 0.0, -1.0]),
                             terrain_group, 1, -1, geom)
        assert geom[0] == model.geom('terrain').id, (x, y)
        assert 3.0 - dist == pytest.approx(float(world.terrain.height(x, y)), abs=1e-6)
    n = world.terrain.normal(1.0, 1.0)
    assert n[2] > 0 and np.linalg.norm(n) == pytest.approx(1.0)


def test_maximum_inclination_grows_with_sigma():
    incl = [Terrain(TerrainConfig(sigma=s, seed=0)).statistics()['max_inclination_deg']
            for s in (0.0, 0.015, 0.03, 0.045)]
    assert incl[0] == 0.0
    assert incl == sorted(incl)
    assert 10 < incl[1] < 30 and 25 < incl[2] < 45 and 35 < incl[3] < 60


def test_same_seed_gives_a_bit_identical_run():
    def run(seed):
        world = World(RobotDescription(), terrain=TerrainConfig(sigma=0.03, seed=seed))
        kin = AsocKinematics(world.robot)
        for _ in range(100):
            r = world.read()
            world.step(kin.wheel_speeds([0.8, 0.3, 0.2], r.alpha).ravel())
        return world.data.qpos.copy(), world.read().axle_force

    a, b, c = run(5), run(5), run(6)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_control_period_must_be_a_whole_multiple_of_the_timestep():
    with pytest.raises(ValueError, match='whole multiple'):
        SimConfig(timestep=0.003, control_period=0.01)
    assert SimConfig(timestep=0.001, control_period=0.01).substeps == 10


def test_bad_setpoints_raise_and_change_nothing(flat_world):
    world = flat_world
    world.reset()
    world.step(np.full(8, 1.0))
    for bad in (np.zeros(7), [np.nan] * 8, [np.inf] * 8):
        with pytest.raises(ValueError):
            world.step(bad)
    np.testing.assert_array_equal(world.setpoints, np.full(8, 1.0))


def test_readings_are_stamped_with_the_pre_step_time(flat_world):
    world = flat_world
    world.reset()
    world.step()
    world.step()
    assert world.read().stamp == pytest.approx(world.time - world.config.timestep)


def test_ground_truth_terrain_angles():
    flat = World(RobotDescription())
    beta, gamma = flat.terrain_inclination()
    assert np.all(np.abs(beta) < 1e-3)
    # On flat ground gamma is the body's own pitch seen from the wheels rolling along +x
    # (the casters start aligned with x): sin(gamma) = x-component of the body z axis.
    body_z = flat.data.body('chassis').xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(np.sin(gamma), body_z[0], atol=1e-3)
    rough = World(RobotDescription(), terrain=TerrainConfig(sigma=0.045, seed=1))
    beta, gamma = rough.terrain_inclination()
    assert gamma.shape == (4, 2) and beta.shape == (4,)
    assert np.all(np.abs(gamma) < np.radians(70)) and np.any(np.abs(gamma) > np.radians(2))
    # beta is the axle roll relative to the body: the wheels' height difference in the
    # body frame over the split (beta > 0 lowers wheel 1).
    chassis = rough.data.body('chassis')
    rot, origin = chassis.xmat.reshape(3, 3), chassis.xpos

    def wheel(n, m):
        return rough.data.body(f'{JointNames.module(n)}_wheel_{m}').xpos
    in_body = [[rot.T @ (wheel(n, m) - origin) for m in (1, 2)] for n in range(1, 5)]
    drop = np.array([w2[2] - w1[2] for w1, w2 in in_body])
    np.testing.assert_allclose(np.sin(beta) * rough.robot.l_split, drop, atol=1e-6)
    assert np.any(np.abs(beta) > np.radians(1))


def test_wheel_contact_normals_are_each_wheels_last_contact_turned_up():
    """The lookup against one contact at a time through MuJoCo's own accessors."""
    world = World(RobotDescription(), terrain=TerrainConfig(sigma=0.045, seed=3))
    wheels = [world.model.geom(name).id for name in world.names.wheel]
    touched = 0
    for k in range(600):
        world.step(np.array([4.0, 4.0, -3.0, 3.0, 2.0, 5.0, 4.0, 1.0]) * (-1) ** (k // 200))
        if k % 20:
            continue
        centres = world.data.xpos[world._wheel_bodies]
        expected = world.terrain.normal(centres[:, 0], centres[:, 1])
        for i in range(world.data.ncon):
            contact = world.data.contact[i]
            for geom in (contact.geom1, contact.geom2):
                if geom in wheels:
                    normal = np.array(contact.frame[:3])
                    expected[wheels.index(geom)] = normal if normal[2] > 0 else -normal
                    touched += 1
        np.testing.assert_array_equal(world.wheel_contact_normals().reshape(-1, 3), expected)
    assert touched > 100  # the contacts were there to be matched


def test_the_point_normal_is_the_vectorised_one():
    terrain = Terrain(TerrainConfig(sigma=0.045, seed=5))
    rng = np.random.default_rng(5)
    rx, ry = terrain.half_extent
    # Inside the grid, beyond its edges (clamped), and on grid lines and diagonals.
    x = np.r_[rng.uniform(-1.2 * rx, 1.2 * rx, 500), terrain.x0 + terrain.spacing * np.arange(5)]
    y = np.r_[rng.uniform(-1.2 * ry, 1.2 * ry, 500), terrain.y0 + terrain.spacing * np.arange(5)]
    expected = terrain.normal(x, y)
    got = np.array([terrain.normal_at(a, b) for a, b in zip(x.tolist(), y.tolist())])
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-15)


def test_terrain_angles_are_the_vectorised_formula():
    """terrain_inclination (floats, wheel by wheel) against the same geometry in numpy."""
    world = World(RobotDescription(), terrain=TerrainConfig(sigma=0.045, seed=3))
    for k in range(300):
        world.step(np.array([4.0, 4.0, -3.0, 3.0, 2.0, 5.0, 4.0, 1.0]) * (-1) ** (k // 100))
        if k % 10:
            continue
        data = world.data
        normals = world.wheel_contact_normals().reshape(-1, 3)
        axles = np.stack([data.body(name).xmat.reshape(3, 3)[:, 1] for name in world.names.wheel])
        forward = np.cross(axles, normals)
        forward /= np.linalg.norm(forward, axis=1, keepdims=True)
        body_z = data.body('chassis').xmat.reshape(3, 3)[:, 2]
        expected = np.arcsin(np.clip(forward @ body_z, -1.0, 1.0)).reshape(4, 2)
        beta, gamma = world.terrain_inclination()
        np.testing.assert_allclose(gamma, expected, rtol=0.0, atol=1e-12)
        np.testing.assert_array_equal(beta, [data.joint(j).qpos[0] for j in world.names.beta])


def test_a_wheel_on_its_side_has_no_terrain_angle_and_the_others_keep_theirs():
    world = World(RobotDescription())
    _, before = world.terrain_inclination()
    wheel = world._wheel_bodies[3]
    # Its axle (the frame's y axis) along the flat ground's normal: no forward direction.
    world.data.xmat[wheel] = [1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0]
    _, gamma = world.terrain_inclination()
    assert np.isnan(gamma.ravel()[3])
    np.testing.assert_array_equal(np.delete(gamma.ravel(), 3), np.delete(before.ravel(), 3))


def test_terrain_triangles_are_the_surface_mujoco_collides_with():
    terrain = Terrain(TerrainConfig(sigma=0.03, seed=4))
    tri = terrain.triangles()
    rows, cols = terrain.heights.shape
    assert tri.shape == (2 * (rows - 1) * (cols - 1), 3, 3)
    # The same diagonal split: each triangle's centroid lies on the terrain surface.
    centroid = tri.mean(axis=1)
    np.testing.assert_allclose(terrain.height(centroid[:, 0], centroid[:, 1]), centroid[:, 2],
                               atol=1e-12)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(normals[:, 2] > 0)  # counter-clockwise from above: the ground faces up
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    np.testing.assert_allclose(unit, terrain.normal(centroid[:, 0], centroid[:, 1]), atol=1e-12)


def test_the_accelerometer_is_the_mean_over_the_period_like_an_imu():
    """
    Integrated over the readings' stamps, the IMU's specific force is the body's velocity.

    As the odometry integrates it, from the first reading on: the first period's values
    span 8 ms (the reset's state at 0, then the last substep's), and the mean over 10 ms
    had lost a fifth of the start's acceleration (0.64 cm/s, held for the whole run).
    """
    from asoc_ros.geometry import quat_to_matrix
    world = World(terrain=TerrainConfig(sigma=0.03, seed=1))
    last = world.reset()
    start = last.base_linear_velocity.copy()
    speeds = AsocKinematics(world.robot).wheel_speeds([1.0, 0.4, 0.3], last.alpha).ravel()
    velocity = start.copy()
    for _ in range(150):  # 1.5 s over rough ground, wheels slipping and bouncing
        world.step(speeds)
        r = world.read()
        velocity += (quat_to_matrix(r.imu_orientation) @ r.imu_linear_acceleration
                     + world.model.opt.gravity) * (r.stamp - last.stamp)
        np.testing.assert_allclose(velocity, r.base_linear_velocity, atol=1e-9)
        last = r
    assert np.linalg.norm(velocity - start) > 0.5  # it really moved


def test_an_accelerometer_bias_shifts_the_imu_and_nothing_else(flat_world):
    import dataclasses
    from asoc_ros.sim.noise import SensorNoise, SensorNoiseConfig
    reading = flat_world.reset()
    plain = SensorNoise(True, seed=4)(reading)
    biased_noise = SensorNoise(True, seed=4, config=SensorNoiseConfig(accel_bias=0.05))
    biased = biased_noise(reading)
    assert np.linalg.norm(biased_noise.accel_bias) > 0.0
    np.testing.assert_allclose(biased.imu_linear_acceleration - plain.imu_linear_acceleration,
                               biased_noise.accel_bias, atol=1e-12)
    for field in dataclasses.fields(plain):  # every other value, bit for bit
        if field.name != 'imu_linear_acceleration':
            np.testing.assert_array_equal(getattr(plain, field.name),
                                          getattr(biased, field.name))


def test_the_noise_is_six_seeded_normal_draws_per_reading():
    """One draw a reading gives the numbers of one draw per sensor in the reading's order."""
    from asoc_ros.sim.noise import _small_rotation, SensorNoise, SensorNoiseConfig
    world = World(RobotDescription(), terrain=TerrainConfig(sigma=0.03, seed=2))
    config = SensorNoiseConfig(accel_bias=0.05)
    noise, rng = SensorNoise(True, seed=7, config=config), np.random.default_rng(7)
    for _ in range(20):
        world.step(np.full(8, 3.0))
        reading = world.read()
        got = noise(reading)
        wheel = rng.normal(0.0, config.wheel_velocity, 8)
        force = rng.normal(0.0, config.force, (4, 3))
        torque = rng.normal(0.0, config.torque, (4, 3))
        tilt, gyro = rng.normal(0.0, config.orientation, 3), rng.normal(0.0, config.gyro, 3)
        accel = rng.normal(0.0, config.accel, 3)
        np.testing.assert_array_equal(got.wheel_velocity, reading.wheel_velocity + wheel)
        np.testing.assert_array_equal(got.axle_force, reading.axle_force + force)
        np.testing.assert_array_equal(got.axle_torque, reading.axle_torque + torque)
        np.testing.assert_array_equal(got.imu_orientation,
                                      _small_rotation(reading.imu_orientation, tilt))
        np.testing.assert_array_equal(got.imu_angular_velocity,
                                      reading.imu_angular_velocity + gyro)
        np.testing.assert_array_equal(got.imu_linear_acceleration,
                                      reading.imu_linear_acceleration + noise.accel_bias + accel)
