"""The URDF from the robot description, checked by an independent parser (tier 1: no rclpy)."""
import io
import subprocess
import sys

from asoc_ros.robot_description import JointNames, load_robot_description, RobotDescription
from asoc_ros.sim.world import World
from asoc_ros.terrain import TerrainConfig
from asoc_ros.urdf import BASE_LINK, build_urdf, URDF_FILE
import mujoco
import numpy as np
import pytest
import yourdfpy

pytestmark = pytest.mark.unit


def parse(text: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False,
                              build_collision_scene_graph=False)


def test_installed_urdf_is_what_the_robot_description_builds():
    assert URDF_FILE.read_text() == build_urdf(load_robot_description()), \
        'urdf/asoc_robot.urdf is stale: run `python -m asoc_ros.urdf --write`'


@pytest.mark.parametrize('robot', [RobotDescription(), RobotDescription(num_modules=3),
                                   RobotDescription(num_modules=6, suspension_travel=0.0)],
                         ids=['4 modules', '3 modules', '6 rigid'])
def test_an_independent_parser_reads_every_joint_state_and_the_mass(robot):
    urdf = parse(build_urdf(robot))
    assert urdf.validate(), urdf.errors
    names = JointNames(robot.num_modules)
    published = names.state_joints(robot.suspension_travel > 0.0)
    assert set(published) <= set(urdf.joint_map), set(published) - set(urdf.joint_map)
    # Every moving URDF joint is on /joint_states, so a state publisher can place every link.
    assert set(urdf.actuated_joint_names) == set(published)
    assert urdf.base_link == BASE_LINK
    assert len(urdf.link_map) == 1 + 5 * robot.num_modules
    total = sum(link.inertial.mass for link in urdf.link_map.values())
    assert total == pytest.approx(robot.mass, abs=1e-9)
    assert len(urdf.robot.links[0].visuals) == 1
    wheels = [urdf.link_map[w] for w in names.wheel]
    assert all(w.collisions[0].geometry.sphere.radius == robot.wheel_radius for w in wheels)
    assert all(not urdf.link_map[a].collisions for a in names.axle)


def _pose_error(expected: np.ndarray, got: np.ndarray) -> tuple[float, float]:
    distance = float(np.linalg.norm(expected[:3, 3] - got[:3, 3]))
    relative = expected[:3, :3].T @ got[:3, :3]
    angle = float(np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1.0, 1.0))))
    return distance, angle


def test_forward_kinematics_of_the_urdf_matches_mujoco_on_rough_terrain():
    robot = RobotDescription()
    world = World(robot, terrain=TerrainConfig(sigma=0.045, seed=3))
    kinematics_targets = np.tile([4.0, 6.0], robot.num_modules)  # turns and rolls the casters
    for _ in range(150):
        world.step(kinematics_targets)
    mujoco.mj_forward(world.model, world.data)  # bodies, sensors and qpos of one instant
    reading = world.read()
    names = JointNames(robot.num_modules)
    cfg = dict(zip(names.wheel, reading.wheel_position))
    cfg.update(zip(names.alpha, reading.alpha))
    cfg.update(zip(names.beta, reading.beta))
    cfg.update(zip(names.suspension, reading.suspension))
    assert np.ptp(reading.alpha) > 0.05 and np.abs(reading.beta).max() > np.radians(1.0)
    assert np.abs(reading.suspension).max() > 1e-4, 'the suspension must be exercised too'
    urdf = parse(build_urdf(robot))
    urdf.update_cfg(cfg)
    chassis = world.data.body('chassis')
    world_from_base = np.eye(4)
    world_from_base[:3, :3], world_from_base[:3, 3] = chassis.xmat.reshape(3, 3), chassis.xpos
    worst = (0.0, 0.0)
    for n in range(1, robot.num_modules + 1):
        p = names.module(n)
        for body in (f'{p}_carriage', f'{p}_link', f'{p}_axle', f'{p}_wheel_1', f'{p}_wheel_2'):
            b = world.data.body(body)
            world_from_body = np.eye(4)
            world_from_body[:3, :3], world_from_body[:3, 3] = b.xmat.reshape(3, 3), b.xpos
            expected = np.linalg.inv(world_from_base) @ world_from_body
            got = urdf.get_transform(body, BASE_LINK)
            error = _pose_error(expected, got)
            worst = max(worst[0], error[0]), max(worst[1], error[1])
    assert worst[0] < 1e-3 and worst[1] < 0.1, f'worst {worst[0] * 1e3:.3f} mm, {worst[1]:.3f} deg'


def test_urdf_executable_prints_it_and_refuses_a_bad_robot(tmp_path):
    out = subprocess.run([sys.executable, '-m', 'asoc_ros.executables', 'urdf'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout == URDF_FILE.read_text()
    bad = tmp_path / 'robot.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    robot:\n      num_modules: 1\n')
    out = subprocess.run([sys.executable, '-m', 'asoc_ros.executables', 'urdf', '--robot',
                          str(bad)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and 'num_modules must be >= 2' in out.stderr
