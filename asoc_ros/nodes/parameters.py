"""
Node parameters from the parameter dataclasses (:mod:`asoc_ros.node_parameters`).

Typed, range-checked declarations, the robot description as ``robot.*``, and the rule
that every writable parameter takes effect at once or is refused.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Optional, Sequence

from asoc_ros.params import build
from asoc_ros.params import parameters as params_of
from asoc_ros.params import replace
from asoc_ros.robot_description import load_robot_description, RobotDescription
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
)
from rclpy.node import Node


def declare(node: Node, name: str, default: Any, description: str,
            low: Optional[float] = None, high: Optional[float] = None,
            read_only: bool = False) -> Any:
    """
    Declare one typed parameter with an optional inclusive range; returns its value.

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
    """
    Declare every parameter of the dataclass ``cls``; return the frozen instance.

    See :mod:`asoc_ros.params` for how the dataclass states them.

    Runtime parameters update ``node.params`` (a new frozen instance, validated by the
    dataclass) when set, then call ``on_change(name, value)``; every other parameter is
    read-only (:func:`runtime_parameters`).

    :param node: The node; its ``params`` attribute is set.
    :param cls: The parameter dataclass (:mod:`asoc_ros.node_parameters`).
    :param derived: ROS defaults computed by the node (``wheel_joints`` from the robot).
    :param on_change: Called after a runtime change took effect.

    :raises ValueError: when the declared values make an invalid configuration.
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
    """
    Declare ``robot.*`` (defaults from ``config/robot.yaml``) and returns the robot.

    The parameters are read-only: every node must see the one robot it was started with.

    :raises ValueError: if the resulting description is invalid (the message names the field).
    """
    defaults = load_robot_description()
    values = {p.name: declare(node, p.name, p.default, p.spec.description, read_only=True)
              for p in params_of(RobotDescription, 'robot.', defaults=defaults)}
    return RobotDescription.from_parameters(values)


def runtime_parameters(node: Node, handlers: dict[str, Callable[[Any], Optional[str]]],
                       safety: Sequence[str] = ()) -> None:
    """
    Make every writable parameter of ``node`` take effect at once, or refuses it.

    Installs a set-parameters callback.  A parameter with a handler is applied by it (the
    handler returns an error string to refuse the value, None to accept).  Any other
    parameter that is not read-only is refused with a reason: a set that reports success
    but changes nothing is what this rule exists to prevent.  Changes to the ``safety``
    names (timeouts, limits) are logged at WARN, since they change when the robot stops.
    Read-only parameters are refused by rcl itself.

    :param node: The node (call after declaring every parameter).
    :param handlers: name -> apply-and-validate function.
    :param safety: Names whose changes are logged at WARN.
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
