"""The Jazzy ``main`` pattern every executable of the package uses."""

from __future__ import annotations

from typing import Callable, Optional, Sequence

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def run_node(node_factory: Callable[..., Node], args: Optional[Sequence[str]] = None) -> int:
    """
    Jazzy ``main`` pattern: init, spin, clean shutdown on Ctrl-C or external shutdown.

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
    """Return the first line of an rcl error (it appends a C backtrace after it)."""
    text = str(exc).strip().splitlines()
    return text[0] if text else exc.__class__.__name__
