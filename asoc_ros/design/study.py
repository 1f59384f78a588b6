"""
Which points a design study runs, what each one is, and its key (no rclpy).

A study is a base robot (``config/robot.yaml``, or another file of its kind), base trial
settings, and axes to vary: a grid (every combination) and optionally a random sample
(``count`` points drawn uniformly from ranges), crossed with each other.  An axis is a
robot description field (``num_modules``, ``l_offset``, ``wheel_radius``,
``suspension_stiffness``, ...), ``l_split_over_l_offset`` (the ratio that alone sets
isotropy: it sets ``l_split`` from the point's ``l_offset``, or with ``ratio_holds:
l_split`` the ``l_offset`` from its ``l_split``), or a :class:`TrialSettings` field.
Every point's robot passes :class:`~asoc_ros.robot_description.RobotDescription`
validation when the study is built, before any trial starts.

A point's key hashes its resolved parameters (the whole robot, the whole trial) with
the code version, so a store (:mod:`.store`) can tell what is already done.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import itertools
import json
import math
import os
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

from asoc_ros.closed_loop import TrialConfig
from asoc_ros.code_version import code_version
from asoc_ros.params import check_range
from asoc_ros.path import square
from asoc_ros.planning import PlannerConfig
from asoc_ros.robot_description import load_robot_description, RobotDescription
from asoc_ros.sim.model import SimConfig
from asoc_ros.sim.noise import FixConfig
import numpy as np
import yaml

#: The axis that sets ``l_split = ratio * l_offset``.
RATIO = 'l_split_over_l_offset'
_SQUARE = inspect.signature(square).parameters


@dataclasses.dataclass(frozen=True)
class TrialSettings:
    """
    Everything of one closed-loop trial that is not the robot.

    Defaults are those of the ROS graph and ``experiments`` (read from their dataclasses).

    :ivar sigma_cm: Terrain roughness, cm.
    :ivar seed: Terrain, sensor noise and position fix seed.
    :ivar planner_acceleration: The planned follower's acceleration limit, m/s^2 (0: paper's).
    :ivar planner_gain: The planned follower's position gain, 1/s.
    :ivar torque_limit: Wheel drive torque limit, N m.
    :ivar friction: Wheel-terrain Coulomb friction.
    :ivar side_m: Side of the square path, m.
    :ivar speed: Path speed, m/s.
    :ivar terrain: Controller and odometry use the terrain angles (Table IV's knowledge).
    :ivar absolute_position: 0.5 Hz position fixes fused (Table IV's absolute position).
    :ivar fix_noise: Std of each fix's x and y, m (the sim's ``fix_position_noise``; 0:
        exact, as the paper's updates): which receiver a robot needs.
    :ivar imu_yaw: Odometry yaw rate from the IMU (False: the paper's wheels-only dead
        reckoning).
    """

    sigma_cm: float = 0.0
    seed: int = 0
    planner_acceleration: float = PlannerConfig().acceleration
    planner_gain: float = PlannerConfig().position_gain
    torque_limit: float = SimConfig().torque_limit
    friction: float = SimConfig().friction
    side_m: float = _SQUARE['side'].default
    speed: float = _SQUARE['speed'].default
    terrain: bool = TrialConfig.terrain
    absolute_position: bool = TrialConfig.absolute_position
    fix_noise: float = TrialConfig.fix_noise
    imu_yaw: bool = TrialConfig.imu_yaw

    def __post_init__(self) -> None:
        for name in ('terrain', 'absolute_position', 'imu_yaw'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'{name} must be true or false, got {getattr(self, name)!r}')
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f'seed must be an integer >= 0, got {self.seed!r}')
        for name in ('sigma_cm', 'planner_acceleration', 'planner_gain', 'torque_limit',
                     'friction', 'side_m', 'speed', 'fix_noise'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ValueError(f'{name} must be a finite number, got {value!r}')
            object.__setattr__(self, name, float(value))
        if self.sigma_cm < 0 or self.side_m <= 0 or self.speed <= 0:
            raise ValueError('sigma_cm must be >= 0, side_m and speed > 0')
        check_range(FixConfig, 'fix_position_noise', self.fix_noise, label='fix_noise')
        PlannerConfig(self.planner_acceleration, position_gain=self.planner_gain)
        self.sim_config()  # its own range checks

    def sim_config(self) -> SimConfig:
        """Return the physics settings of this trial."""
        return dataclasses.replace(SimConfig(), torque_limit=self.torque_limit,
                                   friction=self.friction)


ROBOT_AXES = frozenset(f.name for f in dataclasses.fields(RobotDescription))
TRIAL_AXES = frozenset(f.name for f in dataclasses.fields(TrialSettings))
AXES = ROBOT_AXES | TRIAL_AXES | {RATIO}
_INTEGER_AXES = frozenset({'num_modules', 'seed'})


@dataclasses.dataclass(frozen=True)
class DesignPoint:
    """One point of a study: the full robot and trial, and the axis values that made it."""

    robot: RobotDescription
    trial: TrialSettings
    axes: tuple[tuple[str, Any], ...]
    version: str

    @property
    def key(self) -> str:
        """Return a hash of every parameter and the code version (the store's key)."""
        text = json.dumps(self.payload(with_key=False), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def payload(self, with_key: bool = True) -> dict:
        """Return the point as plain data, for a worker process or a Ray task."""
        out = {'robot': dataclasses.asdict(self.robot),
               'trial': dataclasses.asdict(self.trial), 'version': self.version}
        if with_key:
            out['key'] = self.key
        return out

    def describe(self) -> str:
        """Return the varied axes, for messages."""
        return ', '.join(f'{k}={v}' for k, v in self.axes) or 'the base point'


@dataclasses.dataclass(frozen=True)
class RandomSample:
    """``count`` points uniform in ``ranges`` (integers for integer axes), from ``seed``."""

    count: int
    ranges: tuple[tuple[str, float, float], ...]
    seed: int = 0

    def draw(self) -> list[dict]:
        """Return the sampled axis values."""
        rng = np.random.default_rng(self.seed)
        rows = [{} for _ in range(self.count)]
        for name, low, high in self.ranges:
            if name in _INTEGER_AXES:
                values = rng.integers(int(low), int(high) + 1, self.count).tolist()
            else:
                values = rng.uniform(low, high, self.count).round(6).tolist()
            for row, value in zip(rows, values):
                row[name] = value
        return rows


@dataclasses.dataclass(frozen=True)
class Study:
    """A base robot and trial, and the axes to vary (module docstring)."""

    name: str
    robot: RobotDescription = dataclasses.field(default_factory=load_robot_description)
    trial: TrialSettings = TrialSettings()
    grid: tuple[tuple[str, tuple], ...] = ()
    sample: Optional[RandomSample] = None
    ratio_holds: str = 'l_offset'

    def __post_init__(self) -> None:
        if self.ratio_holds not in ('l_offset', 'l_split'):
            raise ValueError(f"ratio_holds must be 'l_offset' or 'l_split', "
                             f'got {self.ratio_holds!r}')
        names = [name for name, _ in self.grid]
        names += [name for name, _, _ in (self.sample.ranges if self.sample else ())]
        unknown = sorted(set(names) - AXES)
        if unknown:
            raise ValueError(f'unknown axis {", ".join(unknown)}; axes are robot fields, '
                             f'trial settings and {RATIO}: {", ".join(sorted(AXES))}')
        duplicated = sorted({n for n in names if names.count(n) > 1})
        if duplicated:
            raise ValueError(f'axis {", ".join(duplicated)} given more than once')
        if RATIO in names and ('l_split' if self.ratio_holds == 'l_offset'
                               else 'l_offset') in names:
            raise ValueError(f'{RATIO} sets the other of l_split and l_offset: give it or '
                             'them, not both')
        for name, values in self.grid:
            if not values:
                raise ValueError(f'axis {name} has no values')
        if self.sample is not None and self.sample.count < 1:
            raise ValueError('random: count must be >= 1')

    def points(self) -> list[DesignPoint]:
        """
        Return every point, validated: grid combinations x random draws.

        :raises ValueError: naming the first invalid point and why.
        """
        names = [name for name, _ in self.grid]
        combos = [dict(zip(names, values))
                  for values in itertools.product(*(v for _, v in self.grid))]
        draws = self.sample.draw() if self.sample is not None else [{}]
        version = code_version()
        points = []
        for draw in draws:
            for combo in combos:
                axes = {**draw, **combo}
                try:
                    points.append(self._point(axes, version))
                except (TypeError, ValueError) as exc:
                    described = ', '.join(f'{k}={v}' for k, v in axes.items())
                    raise ValueError(f'study {self.name!r}: point {len(points) + 1} '
                                     f'({described}): {exc}') from None
        return points

    def _point(self, axes: Mapping[str, Any], version: str) -> DesignPoint:
        robot = {k: v for k, v in axes.items() if k in ROBOT_AXES}
        robot = RobotDescription.from_mapping({**dataclasses.asdict(self.robot), **robot})
        if RATIO in axes and self.ratio_holds == 'l_offset':
            robot = dataclasses.replace(robot, l_split=float(axes[RATIO]) * robot.l_offset)
        elif RATIO in axes:
            robot = dataclasses.replace(robot, l_offset=robot.l_split / float(axes[RATIO]))
        trial = dataclasses.replace(self.trial, **{k: v for k, v in axes.items()
                                                   if k in TRIAL_AXES})
        return DesignPoint(robot, trial, tuple(axes.items()), version)


def parse_list(text: str, kind=float) -> tuple:
    """Return the values of a comma-separated flag (``1.5,2,2.5``)."""
    try:
        return tuple(kind(v) for v in text.split(',') if v.strip())
    except ValueError:
        raise ValueError(f'expected comma-separated {kind.__name__}s, got {text!r}') from None


_STUDY_KEYS = {'name', 'robot', 'trial', 'grid', 'seeds', 'random', 'ratio_holds'}


def load_study(path: str | os.PathLike) -> Study:
    """
    Read a study from YAML.

    ``name``; ``robot``: a robot YAML path (relative to the study file) or a mapping
    of robot fields over ``config/robot.yaml``; ``trial``: trial settings; ``grid``:
    axis -> list of values; ``seeds``: K (a ``seed`` axis 0 .. K-1); ``random``:
    ``{count, seed, ranges: {axis: [low, high]}}``; ``ratio_holds``: ``l_offset``
    (default) or ``l_split``, the one the ratio axis keeps.

    :raises ValueError: on an unknown key, axis or invalid value.
    """
    path = Path(path)
    with open(path, encoding='utf-8') as stream:
        doc = yaml.safe_load(stream) or {}
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: expected a mapping')
    unknown = sorted(set(doc) - _STUDY_KEYS)
    if unknown:
        raise ValueError(f'{path}: unknown key(s) {", ".join(unknown)}; '
                         f'expected {", ".join(sorted(_STUDY_KEYS))}')
    robot = doc.get('robot')
    if isinstance(robot, str):
        robot = load_robot_description(path.parent / robot)
    elif isinstance(robot, dict):
        robot = RobotDescription.from_mapping(
            {**dataclasses.asdict(load_robot_description()), **robot})
    elif robot is None:
        robot = load_robot_description()
    else:
        raise ValueError(f'{path}: robot must be a file name or a mapping')
    grid = [(str(k), tuple(v if isinstance(v, list) else [v]))
            for k, v in (doc.get('grid') or {}).items()]
    if doc.get('seeds') is not None:
        grid.append(('seed', tuple(range(int(doc['seeds'])))))
    sample = None
    if doc.get('random') is not None:
        spec = doc['random']
        ranges = tuple((str(k), float(v[0]), float(v[1]))
                       for k, v in (spec.get('ranges') or {}).items())
        sample = RandomSample(int(spec.get('count', 0)), ranges, int(spec.get('seed', 0)))
    try:
        trial = TrialSettings(**(doc.get('trial') or {}))
    except TypeError as exc:
        raise ValueError(f'{path}: trial: {exc}') from None
    return Study(str(doc.get('name', path.stem)), robot, trial, tuple(grid), sample,
                 str(doc.get('ratio_holds', 'l_offset')))


def flag_study(name: str, ratios: Sequence[float] = (), modules: Sequence[int] = (),
               sigmas_cm: Sequence[float] = (), seeds: int = 1,
               trial: TrialSettings = TrialSettings(),
               robot: Optional[RobotDescription] = None,
               ratio_holds: str = 'l_offset') -> Study:
    """Return the common study the ``design`` flags describe."""
    grid = [(RATIO, tuple(ratios)), ('num_modules', tuple(modules)),
            ('sigma_cm', tuple(sigmas_cm)), ('seed', tuple(range(seeds)))]
    return Study(name, robot or load_robot_description(), trial,
                 tuple((k, v) for k, v in grid if v), ratio_holds=ratio_holds)
