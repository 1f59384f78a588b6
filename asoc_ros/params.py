"""
One source for every parameter: frozen dataclasses whose fields say it all (no rclpy).

The idea of ros2_controllers' ``generate_parameter_library``, in Python: a field declared
with :func:`param` carries its ROS name, type (the field's), default, description, range,
and whether it may change at runtime.  The nodes declare their ROS parameters from these
dataclasses (:func:`asoc_ros.nodes.common.declare_parameters`), ``config/*.yaml`` is
checked against them, and the parameter tables of the README and ``doc/parameters.md``
are generated from them (``python -m asoc_ros.node_parameters --write``).  A field declared with
:func:`nested` holds another such dataclass (a core config inside a node's parameters).
"""

from __future__ import annotations

import argparse
import dataclasses
import enum
import math
import sys
from typing import Any, Callable, get_type_hints, Iterator, Mapping, Optional


@dataclasses.dataclass(frozen=True)
class Spec:
    """What a parameter is, besides its name, type and default."""

    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    runtime: bool = False   # may change while the node runs (else read-only)
    safety: bool = False    # a runtime change is logged at WARN (timeouts, limits)
    name: Optional[str] = None  # the ROS name when it is not the field's


def param(default: Any, description: str, low: Optional[float] = None,
          high: Optional[float] = None, *, runtime: bool = False, safety: bool = False,
          name: Optional[str] = None):
    """
    Return a dataclass field that is also a ROS parameter (see the module docstring).

    ``default`` may be a list (stored as a tuple, so the dataclass stays frozen).
    """
    if isinstance(default, list):
        value = tuple(default)
        return dataclasses.field(default_factory=lambda: value, metadata={
            'param': Spec(description, low, high, runtime, safety, name)})
    return dataclasses.field(default=default, metadata={
        'param': Spec(description, low, high, runtime, safety, name)})


def nested(factory, prefix: str = ''):
    """
    Return a field holding another parameter dataclass.

    ``factory()`` makes its default; its parameters are named ``prefix + name`` ('' keeps
    them at the top level).
    """
    return dataclasses.field(default_factory=factory, metadata={'nested': prefix})


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One ROS parameter as a dataclass declares it."""

    name: str            # ROS name, dotted
    path: tuple          # field names from the top dataclass down
    default: Any         # a ROS-representable value (enum -> its value, tuple -> list)
    kind: type           # bool, int, float, str, or list
    spec: Spec


def _ros_value(value: Any) -> Any:
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, tuple):
        return list(value)
    return value


def _kind(hint) -> type:
    origin = getattr(hint, '__origin__', None)
    if origin in (tuple, list):
        return list
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return str
    return hint if hint in (bool, int, float, str) else object


def parameters(cls, prefix: str = '', path: tuple = (),
               defaults: Any = None) -> Iterator[Parameter]:
    """
    Yield every parameter of a parameter dataclass, nested ones flattened.

    In field order; defaults come from ``defaults`` (an instance) or the class's own.
    """
    hints = get_type_hints(cls, vars(sys.modules[cls.__module__]))
    defaults = cls() if defaults is None else defaults
    for field in dataclasses.fields(cls):
        if 'nested' in field.metadata:
            yield from parameters(hints[field.name], prefix + field.metadata['nested'],
                                  path + (field.name,), getattr(defaults, field.name))
            continue
        spec = field.metadata.get('param')
        if spec is None:
            continue  # a field that is not a parameter (derived, or code-only)
        yield Parameter(prefix + (spec.name or field.name), path + (field.name,),
                        _ros_value(getattr(defaults, field.name)), _kind(hints[field.name]),
                        spec)


def build(cls, values: Mapping[str, Any], prefix: str = '', base: Any = None):
    """
    Return an instance of ``cls`` from ROS-named values.

    What ``values`` lacks is taken from ``base`` (default: the class's defaults), fields that
    are no parameter too.

    :raises ValueError: when a value is invalid (the dataclass's own checks, or an enum).
    """
    hints = get_type_hints(cls, vars(sys.modules[cls.__module__]))
    base = cls() if base is None else base
    kwargs = {}
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        if 'nested' in field.metadata:
            kwargs[field.name] = build(hint, values, prefix + field.metadata['nested'],
                                       getattr(base, field.name))
            continue
        spec = field.metadata.get('param')
        name = None if spec is None else prefix + (spec.name or field.name)
        if name is None or name not in values:
            kwargs[field.name] = getattr(base, field.name)
            continue
        value = values[name]
        if isinstance(hint, type) and issubclass(hint, enum.Enum):
            try:
                value = hint(value)
            except ValueError:
                raise ValueError(f'{name} must be one of {[m.value for m in hint]}, '
                                 f'got {value!r}') from None
        elif _kind(hint) is list:
            value = tuple(value)
        elif hint is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        kwargs[field.name] = value
    return cls(**kwargs)


def replace(instance, name: str, value: Any):
    """``instance`` with the parameter ``name`` (ROS name) set to ``value``, validated."""
    if name not in {p.name for p in parameters(type(instance), defaults=instance)}:
        raise KeyError(name)
    return build(type(instance), {name: value}, base=instance)


def check_range(cls, name: str, value: float, scale: float = 1.0,
                label: Optional[str] = None) -> float:
    """
    Return ``value`` if it is in the range of the float parameter ``name`` of ``cls``.

    ``value`` is the parameter times ``scale`` (100: a parameter in m given in cm), so the
    range is stated once, in the field, wherever else a value for it comes from.

    :raises ValueError: naming ``label`` (default: ``name``), the range and the parameter.
    """
    spec = next(p.spec for p in parameters(cls) if p.name == name)
    low = -math.inf if spec.low is None else spec.low * scale
    high = math.inf if spec.high is None else spec.high * scale
    if not low <= value <= high:  # NaN too
        raise ValueError(f'{label or name} must be in [{low:g}, {high:g}] (the parameter '
                         f'{name}), got {value!r}')
    return value


def option_type(cls, name: str, scale: float = 1.0) -> Callable[[str], float]:
    """
    Return an argparse ``type`` for an option that sets the float parameter ``name`` of ``cls``.

    As :func:`check_range`: a command line refuses what the node would refuse.
    """
    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
        try:
            return check_range(cls, name, value, scale, label='the value')
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return convert


# --------------------------------------------------------------------------- docs


def _range(spec: Spec) -> str:
    if spec.low is None and spec.high is None:
        return ''
    low = '−∞' if spec.low is None or spec.low == -math.inf else f'{spec.low:g}'
    high = '∞' if spec.high is None or spec.high == math.inf else f'{spec.high:g}'
    return f'[{low}, {high}]'


def table(cls, prefix: str = '') -> str:
    """Return a markdown table of a parameter dataclass: name, default, range, runtime, what."""
    rows = ['| parameter | default | range | runtime | description |', '|---|---|---|---|---|']
    for p in parameters(cls, prefix):
        default = p.default if not isinstance(p.default, str) else f"'{p.default}'"
        runtime = 'yes (WARN)' if p.spec.safety and p.spec.runtime else \
            'yes' if p.spec.runtime else 'read-only'
        rows.append(f'| `{p.name}` | `{default}` | {_range(p.spec)} | {runtime} | '
                    f'{p.spec.description} |')
    return '\n'.join(rows)


def yaml_text(node: str, cls, prefix: str = '', header: str = '') -> str:
    """
    Return a ROS parameter file holding every default of ``cls`` under ``node``.

    ``/**`` as the node applies it to every node; one comment per parameter from its
    description.
    """
    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    lines += [f'{node}:', '  ros__parameters:']
    opened: list[str] = []
    for p in parameters(cls, prefix):
        *parents, leaf = p.name.split('.')
        common = 0
        while common < min(len(parents), len(opened)) and parents[common] == opened[common]:
            common += 1
        opened = opened[:common]
        for part in parents[common:]:
            lines.append('    ' + '  ' * len(opened) + f'{part}:')
            opened.append(part)
        value = p.default
        text = ('true' if value else 'false') if isinstance(value, bool) else \
            f"'{value}'" if isinstance(value, str) else \
            '[' + ', '.join(f"'{v}'" if isinstance(v, str) else repr(v) for v in value) + ']' \
            if isinstance(value, list) else repr(value)
        if value == []:  # rcl cannot type an empty list: the node derives it
            lines.append('    ' + '  ' * len(opened) + f'# {leaf}: [...]  # {p.spec.description}')
            continue
        lines.append('    ' + '  ' * len(opened) + f'{leaf}: {text}  # {p.spec.description}')
    return '\n'.join(lines) + '\n'
