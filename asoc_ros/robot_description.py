"""
The robot description shared by every node: geometry and mass of an ASOC robot.

Pure Python (no rclpy).  The defaults are the paper's §VI robot; the values live in
``config/robot.yaml``, which is also a ROS 2 parameter file (``/**: ros__parameters:``),
so a node started with ``--params-file robot.yaml`` and a headless tool reading the
file with :func:`load_robot_description` see the same robot.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Mapping

from asoc_ros.checks import check_numbers
from asoc_ros.params import param
import yaml

PACKAGE = 'asoc_ros'
#: Prefix of the robot parameters inside ``ros__parameters``.
PARAM_PREFIX = 'robot'
#: Thickness of the body plate, m: its inertia and its picture (MuJoCo model and URDF).
BODY_THICKNESS = 0.06


@dataclasses.dataclass(frozen=True)
class RobotDescription:
    """
    Geometry of an N-module ASOC robot (paper Table I and §VI).

    Each field's meaning and unit is its :func:`~asoc_ros.params.param` description (the
    ``robot.*`` parameters, ``config/robot.yaml`` and ``doc/parameters.md`` say the same,
    generated from here).  N >= 2: one ASOC cannot control body yaw.  The body gets
    ``mass - N * (2 wheel_mass + axle_mass + link_mass)``.
    """

    num_modules: int = param(4, 'number of ASOC modules N, at zeta_n = 2 pi (n-1)/N')
    body_length: float = param(1.0, 'longest side of the body, m (isotropy normalisation)')
    body_radius: float = param(0.5, 'r: body centre to each alpha axis, m')
    h: float = param(0.10, 'alpha-joint base to the axle plane, m (Table I, d_2)')
    l_offset: float = param(0.10, 'alpha axis to axle midpoint, m')
    l_split: float = param(0.20, 'distance between the two wheels of a module, m')
    wheel_radius: float = param(0.10, 'R, m')
    wheel_width: float = param(0.04, 'tyre width, m (simulation only)')
    mass: float = param(22.0, 'total robot mass, kg')
    wheel_mass: float = param(0.4, 'mass of one wheel, kg')
    axle_mass: float = param(0.3, 'mass of one axle (below the axle force sensor, with its '
                             'wheels), kg')
    link_mass: float = param(0.3, 'mass of one offset link and suspension carriage, kg')
    suspension_stiffness: float = param(1000.0, 'module suspension spring rate, N/m')
    suspension_damping: float = param(60.0, 'module suspension damping, N s/m')
    suspension_travel: float = param(0.10, 'module suspension half range, m (0 = rigid)')
    beta_limit_deg: float = param(60.0, 'axle roll (beta) joint range, +- degrees', 1.0, 85.0)
    max_wheel_speed: float = param(40.0, "the drive's wheel speed limit, rad/s (motor "
                                   'drivers saturate here)')

    def __post_init__(self) -> None:
        if isinstance(self.num_modules, bool) or not isinstance(self.num_modules, int):
            raise ValueError(f'num_modules must be an integer, got {self.num_modules!r}')
        if self.num_modules < 2:
            raise ValueError(
                f'num_modules must be >= 2 (one ASOC cannot control body yaw), '
                f'got {self.num_modules}')
        check_numbers(self, positive=('body_length', 'body_radius', 'l_offset', 'l_split',
                                      'wheel_radius', 'wheel_width', 'mass', 'wheel_mass',
                                      'axle_mass', 'link_mass', 'max_wheel_speed'),
                      nonnegative=('h', 'suspension_stiffness', 'suspension_damping',
                                   'suspension_travel'))
        if self.body_mass <= 0.0:
            raise ValueError(f'mass {self.mass} kg leaves nothing for the body after the '
                             f'modules ({self.mass - self.body_mass:.2f} kg)')
        if not 1.0 <= self.beta_limit_deg <= 85.0:
            raise ValueError(f'beta_limit_deg must be in [1, 85], got {self.beta_limit_deg}')
        if self.suspension_travel > 0.0 and self.suspension_stiffness <= 0.0:
            raise ValueError('suspension_stiffness must be > 0 when suspension_travel > 0')

    @property
    def body_mass(self) -> float:
        """Mass of the body alone: total minus every module."""
        return self.mass - self.num_modules * (
            2.0 * self.wheel_mass + self.axle_mass + self.link_mass)

    @property
    def unsprung_mass_per_module(self) -> float:
        """Mass below each axle force sensor (axle and its two wheels)."""
        return self.axle_mass + 2.0 * self.wheel_mass

    @property
    def num_wheels(self) -> int:
        """Two driven wheels per module."""
        return 2 * self.num_modules

    @property
    def split_offset_ratio(self) -> float:
        """l_split / l_offset: the ratio that alone sets isotropy (paper Fig. 4)."""
        return self.l_split / self.l_offset

    def to_parameters(self) -> dict[str, Any]:
        """Flat ``robot.<field>`` dict, the form ROS parameters take."""
        return {f'{PARAM_PREFIX}.{f.name}': getattr(self, f.name)
                for f in dataclasses.fields(self)}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'RobotDescription':
        """
        Build a description from a mapping of field names (unknown keys rejected).

        :raises ValueError: on an unknown key or an invalid value (the message names it).
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f'unknown robot description field(s): {", ".join(unknown)}')
        kwargs = dict(values)
        # YAML writes 1.0 as float but users write `mass: 22`; accept ints for floats.
        for f in dataclasses.fields(cls):
            value = kwargs.get(f.name)
            if f.type in ('float', float) and isinstance(value, int) \
                    and not isinstance(value, bool):
                kwargs[f.name] = float(kwargs[f.name])
        return cls(**kwargs)

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> 'RobotDescription':
        """Build a description from flat ``robot.<field>`` parameters (others ignored)."""
        prefix = PARAM_PREFIX + '.'
        return cls.from_mapping({k[len(prefix):]: v for k, v in params.items()
                                 if k.startswith(prefix)})


def default_robot_yaml() -> Path:
    """
    Path of the package's ``config/robot.yaml``.

    The source tree's copy wins (a developer running from a checkout); otherwise the
    installed share directory found through the ament index.
    """
    source = Path(__file__).resolve().parent.parent / 'config' / 'robot.yaml'
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE)) / 'config' / 'robot.yaml'
    except Exception as exc:  # PackageNotFoundError, or no ament index at all
        raise FileNotFoundError(
            'config/robot.yaml not found next to the sources nor in the ament index '
            f'(AMENT_PREFIX_PATH={os.environ.get("AMENT_PREFIX_PATH", "")!r})') from exc


def load_robot_description(path: str | os.PathLike | None = None) -> RobotDescription:
    """
    Read the robot description from a ROS 2 parameter file.

    :param path: The YAML file; the package's ``config/robot.yaml`` when None.  Any node
        section (``/**``, ``controller``, ...) holding ``ros__parameters.robot``
        is accepted; the first one found wins.

    :return: The validated description.

    :raises FileNotFoundError: when the file does not exist.
    :raises ValueError: when it holds no robot section or an invalid value.
    """
    path = Path(path) if path is not None else default_robot_yaml()
    with open(path, encoding='utf-8') as stream:
        document = yaml.safe_load(stream) or {}
    if not isinstance(document, dict):
        raise ValueError(f'{path}: expected a mapping at the top level')
    for section in document.values():
        if isinstance(section, dict):
            params = section.get('ros__parameters')
            if isinstance(params, dict) and isinstance(params.get(PARAM_PREFIX), dict):
                try:
                    return RobotDescription.from_mapping(params[PARAM_PREFIX])
                except TypeError as exc:  # pragma: no cover - from_mapping checks keys
                    raise ValueError(f'{path}: {exc}') from exc
    raise ValueError(f'{path}: no "<node>: ros__parameters: {PARAM_PREFIX}:" section')


@dataclasses.dataclass(frozen=True)
class JointNames:
    """
    Every name of an N-module robot's joints, links and sensors, spelled once.

    Lists are in module order; wheels module by module, wheel 1 first (the order of the
    kinematics core).  ``joint_states`` is the order the sim publishes them in.
    """

    num_modules: int

    @staticmethod
    def module(n: int) -> str:
        """Return the prefix of module n (1-based): ``asoc_<n>``."""
        return f'asoc_{n}'

    def _each(self, suffix: str) -> list[str]:
        return [f'{self.module(n)}_{suffix}' for n in range(1, self.num_modules + 1)]

    @property
    def wheel(self) -> list[str]:
        return [f'{self.module(n)}_wheel_{m}' for n in range(1, self.num_modules + 1)
                for m in (1, 2)]

    @property
    def alpha(self) -> list[str]:
        return self._each('alpha')

    @property
    def beta(self) -> list[str]:
        return self._each('beta')

    @property
    def suspension(self) -> list[str]:
        return self._each('suspension')

    @property
    def axle(self) -> list[str]:
        """Axle bodies, sites and frames (the axle force sensor's frame)."""
        return self._each('axle')

    @property
    def joint_states(self) -> list[str]:
        """Return the joints the controller reads: wheels, then alpha, then beta."""
        return self.wheel + self.alpha + self.beta

    def state_joints(self, suspension: bool) -> list[str]:
        """
        Return every joint the sim (or a robot's drivers) reports on ``/joint_states``.

        :attr:`joint_states`, then the suspension travel of each module when the robot has
        a suspension, so a state publisher can place every link of the URDF.
        """
        return self.joint_states + (self.suspension if suspension else [])

    def wrench_topic(self, n: int) -> str:
        """Return module n's axle force sensor topic."""
        return f'/{self.module(n)}/axle_wrench'
