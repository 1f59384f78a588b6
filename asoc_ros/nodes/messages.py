"""
Messages in and out of the nodes.

The labelled terrain-inclination array, stamps, joint states picked by name, checked
quaternions, and logging bad input instead of dying.
"""

from __future__ import annotations

import sys
from typing import Callable, Hashable, Optional

from asoc_ros.log_throttle import Throttle, with_count
from asoc_ros.robot_description import JointNames
from asoc_ros.safety import check_joint_values, check_tilt, yaw_of_quaternion
from asoc_ros.wire import stamp_parts, stamp_seconds
from geometry_msgs.msg import TransformStamped
import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

# --------------------------------------------------------------------------- messages

INCLINATION_LABELS = ('beta', 'gamma')


def inclination_to_msg(beta: np.ndarray, gamma: np.ndarray, msg=None,
                       dimension=MultiArrayDimension) -> Float64MultiArray:
    """
    Terrain angles as a labelled ``std_msgs/Float64MultiArray``.

    Layout: ``dim[0]`` is ``beta`` (size N: one per module), ``dim[1]`` is ``gamma``
    (size 2N: module by module, wheel 1 first).  ``data`` is beta followed by gamma,
    3N values in radians.

    What the message is for: gamma, the wheel-terrain contact angle, which no joint
    measures.  Its beta is the axle roll the estimate was made with (for logs and
    plots); the controller and the odometry take beta from ``/joint_states``, the axle
    roll encoder itself, which is fresher and never estimated.

    ``msg`` and ``dimension``: a view to fill and the view type of its dimensions
    (:func:`asoc_ros.cdr_write.blank`, for publishing bytes) instead of the message.
    """
    beta = np.asarray(beta, dtype=float).reshape(-1)
    gamma = np.asarray(gamma, dtype=float).reshape(-1)
    msg = Float64MultiArray() if msg is None else msg
    msg.layout.dim = [
        dimension(label='beta', size=beta.size, stride=beta.size + gamma.size),
        dimension(label='gamma', size=gamma.size, stride=gamma.size)]
    msg.data = np.concatenate([beta, gamma]).tolist()
    return msg


def inclination_from_msg(msg: Float64MultiArray, num_modules: int,
                         max_tilt: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
    """
    Inverse of :func:`inclination_to_msg`, validating layout, sizes and values.

    With ``max_tilt`` (rad), angles the robot cannot stand on are refused as a sensor
    fault (:func:`asoc_ros.safety.check_tilt`) rather than clipped and used.

    :raises ValueError: naming what is wrong.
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
    sec, nanosec = stamp_parts(seconds)
    return Time(sec=sec, nanosec=nanosec)


class JointStateView:
    """
    Picks the ASOC joints out of ``sensor_msgs/JointState`` messages by name.

    :param num_modules: N.

    ``update(msg)`` validates and stores; every array is in module order, wheels
    ``asoc_<n>_wheel_1`` then ``_2``, the order the kinematics core uses.
    """

    def __init__(self, num_modules: int) -> None:
        names = JointNames(num_modules)
        self.alpha_names, self.beta_names = names.alpha, names.beta
        self.wheel_names = wheel_joint_names(num_modules)
        self.alpha = self.beta = self.wheel_velocity = self.wheel_effort = None
        self.alpha_rate = self.beta_rate = None
        self.stamp: Optional[float] = None
        self._names: Optional[list] = None  # the names the indices below were found for
        self._indices = ()

    def _find(self, names) -> tuple:
        index = {name: i for i, name in enumerate(names)}
        missing = [n for n in self.alpha_names + self.beta_names + self.wheel_names
                   if n not in index]
        if missing:
            more = '...' if len(missing) > 4 else ''
            raise ValueError(f'joint_states lacks {missing[:4]}{more}')
        return tuple(np.array([index[n] for n in group], dtype=np.intp)
                     for group in (self.alpha_names, self.beta_names, self.wheel_names))

    def update(self, msg, stamp: float) -> None:
        """
        Store the joints of one message.

        :raises ValueError: when a joint is missing or a value is not finite (nothing stored).
        """
        names = msg.name
        if names != self._names:  # a driver sends the same names every time: found once
            self._indices = self._find(names)
            self._names = list(names)
        n = len(names)
        if len(msg.position) != n or len(msg.velocity) != n:
            raise ValueError('joint_states position/velocity length differs from name')
        pos, vel = np.asarray(msg.position, dtype=float), np.asarray(msg.velocity, dtype=float)
        eff = np.asarray(msg.effort, dtype=float) if len(msg.effort) == n else np.zeros(n)
        ia, ib, iw = self._indices
        a, b, wv, we = pos[ia], pos[ib], vel[iw], eff[iw]
        check_joint_values(alpha=a, beta=b, wheel_velocity=wv, wheel_effort=we)
        self.alpha, self.beta, self.wheel_velocity, self.wheel_effort = a, b, wv, we
        # The casters' and axles' rates, None where a driver does not measure them (NaN):
        # the odometry then takes the axles' motion from the wheels alone (eq 7).
        ar, br = vel[ia], vel[ib]
        finite = np.isfinite(ar).all() and np.isfinite(br).all()
        self.alpha_rate, self.beta_rate = (ar, br) if finite else (None, None)
        self.stamp = stamp


def wheel_joint_names(num_modules: int) -> list[str]:
    """Canonical wheel joint names, module by module, wheel 1 first."""
    return JointNames(num_modules).wheel


#: robot_state_publisher's and tf2_ros's QoS for latched topics (a late joiner gets them).
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def throttled(node: Node, severity: str, text: str, period: float,
              key: Optional[Hashable] = None) -> None:
    """
    Log ``text`` at ``severity`` at most once per ``period`` s (steady clock).

    rclpy's own ``throttle_duration_sec`` costs about 0.25 ms per call, suppressed or not
    (see :mod:`asoc_ros.log_throttle`).  ``key`` tells apart messages from one line; by
    default the calling line is the key, as in rclpy.
    """
    if key is None:
        caller = sys._getframe(1)
        key = (caller.f_code, caller.f_lineno)
    throttle = getattr(node, '_asoc_log_throttle', None)
    if throttle is None:
        throttle = Throttle()
        node._asoc_log_throttle = throttle
    suppressed = throttle.admit(key, period)
    if suppressed is not None:
        getattr(node.get_logger(), severity)(with_count(text, suppressed))


def checked(node: Node, what: str, fn: Callable, *args):
    """
    Run ``fn(*args)``, logging bad input instead of raising.

    A ValueError is logged, throttled per ``what``, as ``ignored <what>: <reason>`` and
    gives None, so a callback never dies on input.
    """
    try:
        result = fn(*args)
    except ValueError as exc:
        throttled(node, 'error', f'ignored {what}: {exc}', 5.0, key=('ignored', what))
        return None
    return True if result is None else result


#: ``layout.dim[0].label`` of the zero wheel commands the controller's watchdog sends.
WATCHDOG_LABEL = 'watchdog'


def is_watchdog(msg) -> bool:
    """Return True for a wheel command sent by the watchdog rather than by an update."""
    return bool(msg.layout.dim) and msg.layout.dim[0].label == WATCHDOG_LABEL


def time_of(stamp) -> float:
    """Float seconds of a ``builtin_interfaces/Time``."""
    return stamp_seconds(stamp.sec, stamp.nanosec)


def yaw_from_quaternion(q) -> float:
    """
    Yaw of a geometry_msgs Quaternion, checked and normalised.

    :raises ValueError: for a zero, non-finite or clearly non-unit quaternion.
    """
    return yaw_of_quaternion(q.w, q.x, q.y, q.z)


def transform_message(parent: str, child: str, xyz, q, stamp) -> TransformStamped:
    """Return one TransformStamped (``q`` w-x-y-z) from ``parent`` to ``child``."""
    msg = TransformStamped()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, parent, child
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = (float(v) for v in xyz)
    r.w, r.x, r.y, r.z = (float(v) for v in q)
    return msg
