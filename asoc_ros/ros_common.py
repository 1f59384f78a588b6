"""Shared ROS plumbing for the nodes: typed, range-checked parameters, the robot
description as parameters, the labelled terrain-inclination array, and the Jazzy
``main`` pattern.  Everything that needs rclpy lives here or in the node modules; the
core modules never import it.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Optional, Sequence

import numpy as np
import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.executors import ExternalShutdownException
from rclpy._rclpy_pybind11 import RCLError
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, UInt64MultiArray

from asoc_ros.params import build, replace
from asoc_ros.params import parameters as params_of
from asoc_ros.robot_description import RobotDescription, load_robot_description
from asoc_ros.safety import check_joint_values, check_tilt, yaw_of_quaternion

# --------------------------------------------------------------------------- parameters

def declare(node: Node, name: str, default: Any, description: str,
            low: Optional[float] = None, high: Optional[float] = None,
            read_only: bool = False) -> Any:
    """Declares one typed parameter with an optional inclusive range; returns its value.

    Ranges are enforced by rcl on every later set; a value from a parameter file or an
    override outside the range makes the declaration raise, so a node never starts with
    an invalid configuration.
    """
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None or high is not None:
        if isinstance(default, bool):
            raise TypeError('a bool parameter has no range')
        if isinstance(default, int):
            descriptor.integer_range = [IntegerRange(
                from_value=int(low if low is not None else -2 ** 31),
                to_value=int(high if high is not None else 2 ** 31 - 1), step=0)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(low if low is not None else -math.inf),
                to_value=float(high if high is not None else math.inf), step=0.0)]
    return node.declare_parameter(name, default, descriptor).value


def declare_parameters(node: Node, cls, derived: Optional[dict] = None,
                       on_change: Optional[Callable[[str, Any], None]] = None):
    """Declares every parameter of the parameter dataclass ``cls`` (see
    :mod:`asoc_ros.params`) and returns the frozen instance they make.

    Runtime parameters update ``node.params`` (a new frozen instance, validated by the
    dataclass) when set, then call ``on_change(name, value)``; every other parameter is
    read-only (:func:`runtime_parameters`).

    Args:
        node: The node; its ``params`` attribute is set.
        cls: The parameter dataclass (:mod:`asoc_ros.node_parameters`).
        derived: ROS defaults computed by the node (``wheel_joints`` from the robot).
        on_change: Called after a runtime change took effect.

    Raises:
        ValueError: when the declared values make an invalid configuration.
    """
    derived = derived or {}
    values = {p.name: declare(node, p.name, derived.get(p.name, p.default), p.spec.description,
                              p.spec.low, p.spec.high, read_only=not p.spec.runtime)
              for p in params_of(cls)}
    node.params = build(cls, values)

    def apply(name):
        def handler(value):
            try:
                node.params = replace(node.params, name, value)
            except ValueError as exc:
                return str(exc)
            if on_change is not None:
                on_change(name, value)
            return None
        return handler
    specs = list(params_of(cls))
    runtime_parameters(node, {p.name: apply(p.name) for p in specs if p.spec.runtime},
                       safety=[p.name for p in specs if p.spec.safety])
    return node.params


def declare_robot(node: Node) -> RobotDescription:
    """Declares ``robot.*`` (defaults from ``config/robot.yaml``) and returns the robot.

    The parameters are read-only: every node must see the one robot it was started with.

    Raises:
        ValueError: if the resulting description is invalid (the message names the field).
    """
    defaults = load_robot_description()
    values = {p.name: declare(node, p.name, p.default, p.spec.description, read_only=True)
              for p in params_of(RobotDescription, 'robot.', defaults=defaults)}
    return RobotDescription.from_parameters(values)


def runtime_parameters(node: Node, handlers: dict[str, Callable[[Any], Optional[str]]],
                       safety: Sequence[str] = ()) -> None:
    """Makes every writable parameter of ``node`` take effect at once, or refuses it.

    Installs a set-parameters callback.  A parameter with a handler is applied by it (the
    handler returns an error string to refuse the value, None to accept).  Any other
    parameter that is not read-only is refused with a reason: a set that reports success
    but changes nothing is what this rule exists to prevent.  Changes to the ``safety``
    names (timeouts, limits) are logged at WARN, since they change when the robot stops.
    Read-only parameters are refused by rcl itself.

    Args:
        node: The node (call after declaring every parameter).
        handlers: name -> apply-and-validate function.
        safety: Names whose changes are logged at WARN.
    """
    node.runtime_parameters = frozenset(handlers)  # what tests and docs can read back

    def callback(params):
        for param in params:
            if not node.has_parameter(param.name):
                continue  # being declared: its value is checked by the declaration
            handler = handlers.get(param.name)
            if handler is None:
                if param.name == 'use_sim_time':
                    continue  # rclpy applies it itself
                return SetParametersResult(
                    successful=False,
                    reason=f'{param.name} cannot change at runtime: restart the node')
            error = handler(param.value)
            if error:
                return SetParametersResult(successful=False, reason=f'{param.name}: {error}')
            if param.name in safety:
                node.get_logger().warning(f'{param.name} set to {param.value} at runtime')
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


# --------------------------------------------------------------------------- messages

INCLINATION_LABELS = ('beta', 'gamma')


def inclination_to_msg(beta: np.ndarray, gamma: np.ndarray) -> Float64MultiArray:
    """Terrain angles as a labelled ``std_msgs/Float64MultiArray``.

    Layout: ``dim[0]`` is ``beta`` (size N: one per module), ``dim[1]`` is ``gamma``
    (size 2N: module by module, wheel 1 first).  ``data`` is beta followed by gamma,
    3N values in radians.
    """
    beta = np.asarray(beta, dtype=float).reshape(-1)
    gamma = np.asarray(gamma, dtype=float).reshape(-1)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='beta', size=beta.size, stride=beta.size + gamma.size),
                      MultiArrayDimension(label='gamma', size=gamma.size, stride=gamma.size)]
    msg.data = np.concatenate([beta, gamma]).tolist()
    return msg


def inclination_from_msg(msg: Float64MultiArray, num_modules: int,
                         max_tilt: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`inclination_to_msg`, validating layout, sizes and values.

    With ``max_tilt`` (rad), angles the robot cannot stand on are refused as a sensor
    fault (:func:`asoc_ros.safety.check_tilt`) rather than clipped and used.

    Raises:
        ValueError: naming what is wrong.
    """
    labels = tuple(d.label for d in msg.layout.dim)
    if labels != INCLINATION_LABELS:
        raise ValueError(f'terrain inclination layout labels must be {INCLINATION_LABELS}, '
                         f'got {labels}')
    sizes = tuple(d.size for d in msg.layout.dim)
    if sizes != (num_modules, 2 * num_modules) or len(msg.data) != 3 * num_modules:
        raise ValueError(f'terrain inclination must hold {num_modules} beta and '
                         f'{2 * num_modules} gamma values, got sizes {sizes} and '
                         f'{len(msg.data)} values')
    data = np.asarray(msg.data, dtype=float)
    if not np.all(np.isfinite(data)):
        raise ValueError('terrain inclination holds non-finite values')
    beta, gamma = data[:num_modules], data[num_modules:].reshape(num_modules, 2)
    if max_tilt is not None:
        check_tilt(beta, gamma, max_tilt)
    return beta, gamma


def stamp_to_msg(seconds: float):
    """``builtin_interfaces/Time`` from float seconds."""
    from builtin_interfaces.msg import Time
    sec = int(math.floor(seconds))
    return Time(sec=sec, nanosec=min(int(round((seconds - sec) * 1e9)), 999_999_999))


# --------------------------------------------------------------------------- main


def run_node(node_factory: Callable[..., Node], args: Optional[Sequence[str]] = None) -> int:
    """Jazzy ``main`` pattern: init, spin, clean shutdown on Ctrl-C or external shutdown.

    A node that fails to start (an invalid parameter, say) logs one clear error and the
    process exits with status 1 instead of a traceback.  A callback that races the
    SIGINT/SIGTERM shutdown (publishing on the context being torn down) ends the spin
    quietly; any other exception is a bug and is raised.
    """
    try:
        rclpy.init(args=args)
    except RCLError as exc:  # an unreadable --params-file, a bad --ros-args
        rclpy.logging.get_logger('asoc_ros').error(f'cannot start: {_rcl_reason(exc)}')
        return 1
    node = None
    status = 0
    try:
        try:
            node = node_factory()
        except (ValueError, rclpy.exceptions.ParameterException) as exc:
            rclpy.logging.get_logger('asoc_ros').error(f'cannot start: {exc}')
            return 1
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def _rcl_reason(exc: Exception) -> str:
    """The first line of an rcl error (it appends a C backtrace after it)."""
    text = str(exc).strip().splitlines()
    return text[0] if text else exc.__class__.__name__


# --------------------------------------------------------------------------- input journal


class InputJournal:
    """Says, on ``~/input_journal``, which input messages a node had taken when it ran.

    Replay as regression (:mod:`asoc_ros.bag.regression`) has to feed a node its inputs in
    the order the node took them.  A recorder in another process sees the same samples
    but not that order (two topics arriving together are taken in the executor's order,
    not the wire's).  So the node tells: after every callback of its *trigger* topic (the
    one that makes it compute), it publishes a ``std_msgs/UInt64MultiArray`` whose
    dimensions are labelled ``trigger:<topic>`` or ``input:<topic>`` and whose data are the
    DDS publication sequence numbers of the last message taken on each.  The recorder
    stores the same numbers in the MCAP ``sequence`` field, so an offline replay can give
    the node exactly those messages in that order.  Costs one small message per trigger.

    Args:
        node: The node.
        enabled: Publish the journal (parameter ``publish_input_journal``); when False the
            subscriptions are plain ones.
    """

    TOPIC = '~/input_journal'

    def __init__(self, node: Node, enabled: bool) -> None:
        self.node = node
        self.enabled = enabled
        self._labels: list[str] = []
        self._seq: list[int] = []
        self._pub = node.create_publisher(UInt64MultiArray, self.TOPIC, QoSProfile(depth=100)) \
            if enabled else None

    def subscribe(self, msg_type, topic: str, callback: Callable, qos, trigger: bool = False):
        """``node.create_subscription`` that keeps the journal (``trigger``: this topic's
        callbacks are the node's computations)."""
        if not self.enabled:
            return self.node.create_subscription(msg_type, topic, callback, qos)
        slot = len(self._seq)
        name = self.node.resolve_topic_name(topic)
        self._labels.append(f'{"trigger" if trigger else "input"}:{name}')
        self._seq.append(0)

        def journaled(msg, info) -> None:
            seq = info.get('publication_sequence_number')
            self._seq[slot] = seq if seq is not None else 0
            callback(msg)
            if trigger:
                self._publish()

        return self.node.create_subscription(msg_type, topic, journaled, qos)

    def _publish(self) -> None:
        msg = UInt64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=label, size=1, stride=1)
                          for label in self._labels]
        msg.data = self._seq
        self._pub.publish(msg)


def parse_journal(msg) -> tuple[tuple[str, int], list[tuple[str, int]]]:
    """An ``~/input_journal`` message as ``((trigger topic, seq), [(input topic, seq)...])``.

    Raises:
        ValueError: when no dimension is labelled ``trigger:``.
    """
    trigger, inputs = None, []
    for dim, seq in zip(msg.layout.dim, msg.data):
        kind, topic = dim.label.split(':', 1)
        if kind == 'trigger':
            trigger = (topic, int(seq))
        else:
            inputs.append((topic, int(seq)))
    if trigger is None:
        raise ValueError('an input journal entry without a trigger topic')
    return trigger, inputs


# --------------------------------------------------------------------------- joint states


class JointStateView:
    """Picks the ASOC joints out of ``sensor_msgs/JointState`` messages by name.

    Args:
        num_modules: N.

    ``update(msg)`` validates and stores; every array is in module order, wheels
    ``asoc_<n>_wheel_1`` then ``_2``, the order the kinematics core uses.
    """

    def __init__(self, num_modules: int) -> None:
        self.alpha_names = [f'asoc_{n}_alpha' for n in range(1, num_modules + 1)]
        self.beta_names = [f'asoc_{n}_beta' for n in range(1, num_modules + 1)]
        self.wheel_names = wheel_joint_names(num_modules)
        self.alpha = self.beta = self.wheel_velocity = self.wheel_effort = None
        self.stamp: Optional[float] = None

    def update(self, msg, stamp: float) -> None:
        """Stores the joints of one message.

        Raises:
            ValueError: when a joint is missing or a value is not finite (nothing stored).
        """
        index = {name: i for i, name in enumerate(msg.name)}
        missing = [n for n in self.alpha_names + self.beta_names + self.wheel_names
                   if n not in index]
        if missing:
            raise ValueError(f'joint_states lacks {missing[:4]}{"..." if len(missing) > 4 else ""}')
        if len(msg.position) != len(msg.name) or len(msg.velocity) != len(msg.name):
            raise ValueError('joint_states position/velocity length differs from name')
        pos, vel = np.asarray(msg.position), np.asarray(msg.velocity)
        eff = np.asarray(msg.effort) if len(msg.effort) == len(msg.name) else np.zeros(len(msg.name))
        a = pos[[index[n] for n in self.alpha_names]]
        b = pos[[index[n] for n in self.beta_names]]
        wi = [index[n] for n in self.wheel_names]
        wv, we = vel[wi], eff[wi]
        check_joint_values(alpha=a, beta=b, wheel_velocity=wv, wheel_effort=we)
        self.alpha, self.beta, self.wheel_velocity, self.wheel_effort = a, b, wv, we
        self.stamp = stamp


def wheel_joint_names(num_modules: int) -> list[str]:
    """Canonical wheel joint names, module by module, wheel 1 first."""
    return [f'asoc_{n}_wheel_{m}' for n in range(1, num_modules + 1) for m in (1, 2)]


def checked(node: Node, what: str, fn: Callable, *args):
    """Runs ``fn(*args)``; a ValueError (bad input) is logged, throttled, as
    ``ignored <what>: <reason>`` and gives None, so a callback never dies on input."""
    try:
        result = fn(*args)
    except ValueError as exc:
        node.get_logger().error(f'ignored {what}: {exc}', throttle_duration_sec=5.0)
        return None
    return True if result is None else result


def time_of(stamp) -> float:
    """Float seconds of a ``builtin_interfaces/Time``."""
    return stamp.sec + stamp.nanosec * 1e-9


def yaw_from_quaternion(q) -> float:
    """Yaw of a geometry_msgs Quaternion, checked and normalised.

    Raises:
        ValueError: for a zero, non-finite or clearly non-unit quaternion.
    """
    return yaw_of_quaternion(q.w, q.x, q.y, q.z)
