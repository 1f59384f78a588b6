"""
The ROS parameters of every node, each stated once (no rclpy).

One frozen dataclass per node.  Fields declared with :func:`asoc_ros.params.param` are the
node's own parameters; :func:`asoc_ros.params.nested` fields pull in a core config whose
fields are parameters too (the controller's limits, the odometry's noise model, ...), so a
core default is never written again in a node.  Every node declares ``robot.*`` as well
(:class:`asoc_ros.robot_description.RobotDescription`, read-only).

``python -m asoc_ros.node_parameters`` prints the tables of ``doc/parameters.md``; the tests check
that the nodes declare exactly these parameters and that ``config/*.yaml`` and the docs
agree with them.
"""

from __future__ import annotations

import dataclasses
import enum

from asoc_ros.control import ControllerConfig
from asoc_ros.odometry import OdometryConfig
from asoc_ros.params import nested, param, table
from asoc_ros.path import FollowerConfig
from asoc_ros.planning import PlannerConfig
from asoc_ros.robot_description import RobotDescription
from asoc_ros.sim.model import SimConfig
from asoc_ros.sim.noise import FixConfig, SensorNoiseConfig
from asoc_ros.terrain import TerrainConfig
from asoc_ros.terrain_estimation import TerrainEstimatorConfig

JOURNAL = ('publish ~/input_journal (which input messages each computation took), for '
           'replay as regression')
CONTROLLER_JOURNAL = ('publish ~/input_journal (which input messages each computation took '
                      'and the clocks it read), for replay as regression')
WHEEL_ORDER = ('order of the 2N values in a wheel command (empty: asoc_1_wheel_1, '
               'asoc_1_wheel_2, asoc_2_wheel_1, ...)')


class Trigger(str, enum.Enum):
    """What makes the controller compute."""

    TIMER = 'timer'                 # update_rate, the ros2_control way
    JOINT_STATES = 'joint_states'   # one command per joint state, on sensor time
    CMD_VEL = 'cmd_vel'             # one command per velocity command, on sensor time


class FollowerTrigger(str, enum.Enum):
    """What makes the path follower command."""

    TIMER = 'timer'                 # rate, on the ROS clock
    ODOM = 'odom'                   # one velocity command per odom, on its stamps


class TerrainSource(str, enum.Enum):
    """Where the terrain angles come from."""

    FORCE = 'force'                 # the axle force sensors (the paper's estimator)
    GROUND_TRUTH = 'ground_truth'   # the sim's /ground_truth/terrain_inclination


@dataclasses.dataclass(frozen=True)
class ControllerParameters:
    """``controller``: the Fig. 8 control scheme."""

    update_rate: float = param(100.0, 'wheel command rate with trigger timer (otherwise the '
                               "first update's dt), Hz", 1.0, 2000.0)
    trigger: Trigger = param(Trigger.TIMER, "'timer' (update_rate), 'joint_states' (one "
                             'command per joint state, lowest latency, on sensor time) or '
                             "'cmd_vel' (one command per velocity command, on the last joint "
                             "state's stamp; a joint state alone sends zeros once the velocity "
                             'command is older than cmd_vel_timeout): the lockstep chain')
    publish_input_journal: bool = param(False, CONTROLLER_JOURNAL)
    cmd_vel_timeout: float = param(0.5, 'a command expires this long after it arrived '
                                   '(steady and ROS clock), s', 0.01, 60.0,
                                   runtime=True, safety=True)
    joint_state_timeout: float = param(0.2, 'no joint_states this long: the watchdog sends '
                                       'zero wheel commands, s', 0.01, 10.0,
                                       runtime=True, safety=True)
    terrain_timeout: float = param(0.5, 'terrain_inclination age after which flat terrain '
                                   'is assumed, s', 0.01, 60.0, runtime=True, safety=True)
    odom_timeout: float = param(0.5, 'odom age after which inertial commands are refused, s',
                                0.01, 60.0, runtime=True, safety=True)
    stamp_tolerance: float = param(0.5, 'a message stamped further than this in the future '
                                   'or past of the node clock is refused, s', 0.01, 60.0,
                                   runtime=True, safety=True)
    time_jump_threshold: float = param(1.0, 'a forward ROS clock step larger than this (or '
                                       'any backward step) clears every input, s',
                                       0.05, 3600.0)
    watchdog_rate: float = param(10.0, 'rate of the zero commands sent while joint_states '
                                 'are missing (steady clock), Hz', 0.5, 100.0)
    use_stamped_vel: bool = param(False, 'cmd_vel is TwistStamped')
    command_reject_above: float = param(20.0, 'a command component larger than this (m/s or '
                                        'rad/s) is absurd: rejected, wheels to zero',
                                        0.1, 1e6, runtime=True, safety=True)
    wheel_joints: tuple[str, ...] = param([], WHEEL_ORDER)
    control: ControllerConfig = nested(ControllerConfig)


@dataclasses.dataclass(frozen=True)
class OdometryParameters:
    """``odometry``: dead reckoning fused with absolute position fixes."""

    estimator: OdometryConfig = nested(OdometryConfig)
    use_position_fix: bool = param(True, 'fuse /position_fix')
    terrain_timeout: float = param(0.5, 'terrain data age limit (sensor time), s', 0.01, 60.0,
                                   runtime=True, safety=True)
    imu_timeout: float = param(0.1, '/imu/data age limit (sensor time): older, the wheels '
                               'alone are integrated, s', 0.001, 10.0, runtime=True,
                               safety=True)
    map_frame: str = param('map', 'frame of the fused estimate on odom (REP-105 map: where '
                           'the position fixes are given)')
    odom_frame: str = param('odom', 'frame of the dead reckoning (REP-105 odom: continuous)')
    base_frame: str = param('base_link', 'body frame')
    publish_tf: bool = param(True, 'publish map -> odom and odom -> base_link on /tf')
    diagnostics_rate: float = param(1.0, '/diagnostics rate, Hz', 0.01, 100.0)
    initial_x: float = param(0.0, 'initial x, m')
    initial_y: float = param(0.0, 'initial y, m')
    initial_yaw: float = param(0.0, 'initial yaw, rad')
    initial_z: float = param(0.0, 'initial height of base_link in the map frame, m (held: '
                             'no fix carries one)')
    publish_input_journal: bool = param(False, JOURNAL)


@dataclasses.dataclass(frozen=True)
class TerrainEstimatorParameters:
    """``terrain_estimator``: gamma from the axle force sensors (or the sim's truth)."""

    source: TerrainSource = param(TerrainSource.FORCE, "'force' (axle force sensors) or "
                                  "'ground_truth' (relay the sim's)")
    wrench_timeout: float = param(0.1, 'axle wrench age limit, s', 0.001, 10.0, runtime=True,
                                  safety=True)
    estimator: TerrainEstimatorConfig = nested(TerrainEstimatorConfig)
    publish_input_journal: bool = param(False, JOURNAL)


@dataclasses.dataclass(frozen=True)
class PathFollowerParameters:
    """``path_follower``: the paper's square (or waypoints), scored at the end."""

    side: float = param(4.5, 'square side, m', 0.1, 1000.0)
    speed: float = param(1.5, 'path speed, m/s', 0.01, 20.0)
    waypoints: tuple[float, ...] = param([0.0], 'x0, y0, x1, y1, ... relative to the start '
                                         '(a single value: use the square)')
    start_delay: float = param(1.0, 'wait after the first odom, s', 0.0, 600.0)
    origin_at_start: bool = param(True, 'the path starts where the robot is at the start '
                                  '(false: at origin_x, origin_y)')
    origin_x: float = param(0.0, 'path start x in the odom frame with origin_at_start false, m')
    origin_y: float = param(0.0, 'path start y in the odom frame with origin_at_start false, m')
    rate: float = param(100.0, 'command rate with trigger timer, Hz', 1.0, 1000.0)
    trigger: FollowerTrigger = param(FollowerTrigger.TIMER, "'timer' (rate, ROS clock) or "
                                     "'odom' (one command per odom, on its stamps; zeros "
                                     'before the start and after the end): the lockstep chain')
    follower: FollowerConfig = nested(FollowerConfig)
    planner: PlannerConfig = nested(PlannerConfig, 'planner.')
    report_file: str = param('', 'write the trace here as JSON at the end')
    ground_truth_topic: str = param('/ground_truth/odom', 'score against this Odometry topic '
                                    'too ("" = off)')


@dataclasses.dataclass(frozen=True)
class TeleopParameters:
    """``teleop``: keyboard teleop (teleop_twist_keyboard's holonomic keys)."""

    speed: float = param(0.5, 'linear speed, m/s', 0.0, 20.0, runtime=True)
    turn: float = param(1.0, 'yaw rate, rad/s', 0.0, 20.0, runtime=True)
    stamped: bool = param(False, 'publish TwistStamped')
    key_timeout: float = param(0.6, 'stop after this long without a key, s (0 = never)',
                               0.0, 60.0, runtime=True, safety=True)
    repeat_rate: float = param(10.0, 'republish rate, Hz', 0.5, 100.0)


@dataclasses.dataclass(frozen=True)
class SimParameters:
    """``sim``: the MuJoCo robot behind the topics a real robot exposes."""

    physics: SimConfig = nested(SimConfig)
    terrain: TerrainConfig = nested(TerrainConfig, 'terrain.')
    start_x: float = param(0.0, 'start x, m (applied on ~/reset)', runtime=True)
    start_y: float = param(0.0, 'start y, m (applied on ~/reset)', runtime=True)
    start_yaw: float = param(0.0, 'start yaw, rad (applied on ~/reset)', -3.141592653589793,
                             3.141592653589793, runtime=True)
    real_time_factor: float = param(1.0, 'sim time per wall time; 0 = as fast as possible. '
                                    'Paced, a held-up sim catches up and skips the states '
                                    'already superseded', 0.0, 1000.0, runtime=True,
                                    safety=True)
    publish_rate: float = param(100.0, 'sensor publish rate, Hz', 0.1, 1000.0)
    command_timeout: float = param(0.5, 'hold the last command this long (in sim time and in '
                                   'wall time, s), then brake every wheel', 0.01, 60.0,
                                   runtime=True, safety=True)
    wheel_joints: tuple[str, ...] = param([], WHEEL_ORDER)
    fixes: FixConfig = nested(FixConfig)
    noise: bool = param(True, 'add sensor noise (false: exact sensors)', runtime=True)
    noise_seed: int = param(0, 'sensor noise seed', 0, 2 ** 31 - 1)
    fix_seed: int = param(1, 'position fix noise seed (a generator of its own)', 0, 2 ** 31 - 1)
    lockstep: bool = param(False, 'step k+1 only once a wheel command answers the sensors of '
                           'step k (as fast as the graph answers; real_time_factor unused)')
    lockstep_timeout: float = param(1.0, 'lockstep: no wheel command this long (wall time, '
                                    's) brakes every wheel for one step, and says so',
                                    0.01, 60.0, runtime=True, safety=True)
    sensors: SensorNoiseConfig = nested(SensorNoiseConfig)
    map_frame: str = param('map', 'frame of the ground truth and the position fixes (the '
                           "sim's world, which a map frame is)")
    base_frame: str = param('base_link', 'body frame of the IMU')
    ground_truth_frame: str = param('base_link_ground_truth', 'child frame of the ground '
                                    'truth odometry: never base_link, so truth and estimate '
                                    'never fight')
    publish_ground_truth_tf: bool = param(True, 'publish map -> ground_truth_frame on /tf '
                                          '(a ghost of the true pose in RViz)')
    viewer: bool = param(False, "open MuJoCo's passive viewer (needs a display; without one "
                         'the node says so once and runs headless)')
    start_paused: bool = param(False, 'start paused (~/pause false to run): lets a recorder '
                               'subscribe before the first step')


@dataclasses.dataclass(frozen=True)
class StatePublisherParameters:
    """``state_publisher``: robot_state_publisher's role (URDF, /tf_static, /tf)."""

    publish_frequency: float = param(20.0, 'most /tf messages per second from /joint_states, '
                                     'Hz (0 = one per joint state)', 0.0, 1000.0,
                                     runtime=True)
    frame_prefix: str = param('', 'prefix of every published frame id (several robots)')


#: node name -> its parameters.
NODE_PARAMETERS = {
    'controller': ControllerParameters,
    'odometry': OdometryParameters,
    'terrain_estimator': TerrainEstimatorParameters,
    'path_follower': PathFollowerParameters,
    'teleop': TeleopParameters,
    'sim': SimParameters,
    'state_publisher': StatePublisherParameters,
}


def document() -> str:
    """``doc/parameters.md``: every node's table, generated from the dataclasses."""
    parts = ['# Parameters',
             '',
             'Generated from `asoc_ros/node_parameters.py` by '
             '`python -m asoc_ros.node_parameters --write`; '
             'do not edit. "runtime" parameters take effect at once when set (WARN: the '
             'change is logged as safety-relevant); read-only ones are refused with a '
             'reason. Every node also declares the read-only `robot.*` parameters of '
             '`config/robot.yaml`, and for each topic it subscribes to the ROS 2 QoS '
             'overrides `qos_overrides.<topic>.subscription.{depth,history,reliability}` '
             '(read-only; the sensor topics default to depth 10, best effort), e.g. '
             '`--ros-args -p qos_overrides./joint_states.subscription.depth:=1`.', '']
    for node, cls in NODE_PARAMETERS.items():
        what = cls.__doc__.split(':', 1)[1].strip()
        parts += [f'## `{node}`', '', what[0].upper() + what[1:], '', table(cls), '']
    parts += ['## `robot.*` (every node)', '', table(RobotDescription, 'robot.'), '']
    return '\n'.join(parts)


#: The parameter files under config/ this module generates (name -> node, class, prefix).
CONFIG_FILES = {
    'robot.yaml': ('/**', RobotDescription, 'robot.'),
    'controller.yaml': ('controller', ControllerParameters, ''),
}
CONFIG_HEADER = {
    'robot.yaml': ('The one robot description every asoc_ros node and tool reads (paper §VI).\n'
                   'An ordinary ROS 2 parameter file: `/**` gives every node the `robot.*`\n'
                   'parameters, so `--params-file config/robot.yaml` works for any node.'),
    'controller.yaml': ("Defaults of the controller node (ros2_controllers' names where "
                        'they exist).'),
}


def config_file(name: str) -> str:
    """Return the text of ``config/<name>``, generated from the dataclasses."""
    from asoc_ros.params import yaml_text
    node, cls, prefix = CONFIG_FILES[name]
    header = CONFIG_HEADER[name] + (
        '\nGenerated from asoc_ros/node_parameters.py by `python -m '
        'asoc_ros.node_parameters --write`; edit the dataclasses, not this.')
    return yaml_text(node, cls, prefix, header)


README_BEGIN = '<!-- generated: controller parameters -->'
README_END = '<!-- end generated -->'


def readme_with_tables(text: str) -> str:
    """README.md with its generated controller table brought up to date."""
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    return f'{head}{README_BEGIN}\n{table(ControllerParameters)}\n{README_END}{tail}'


def main(argv=None) -> int:
    """
    Print doc/parameters.md; ``--write`` regenerates the generated files.

    Those are doc/parameters.md, config/*.yaml and the README's table.
    """
    from pathlib import Path
    import sys
    args = sys.argv[1:] if argv is None else argv
    if '--write' not in args:
        print(document())
        return 0
    root = Path(__file__).resolve().parent.parent
    (root / 'doc').mkdir(exist_ok=True)
    (root / 'doc' / 'parameters.md').write_text(document())
    for name in CONFIG_FILES:
        (root / 'config' / name).write_text(config_file(name))
    readme = root / 'README.md'
    readme.write_text(readme_with_tables(readme.read_text()))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
