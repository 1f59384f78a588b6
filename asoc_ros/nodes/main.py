"""The Jazzy ``main`` pattern every executable of the package uses."""

from __future__ import annotations

import contextlib
import gc
import inspect
import os
import signal
import sys
import threading
from typing import Callable, Iterator, Optional, Sequence

from asoc_ros.nodes.lean_executor import LeanExecutor
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.time_source import TimeSource

#: Seconds the node's teardown may take before the process leaves without it.
TEARDOWN_TIMEOUT_S = 5.0


def run_node(node_factory: Callable[..., Node], args: Optional[Sequence[str]] = None,
             teardown_timeout: float = TEARDOWN_TIMEOUT_S) -> int:
    """
    Jazzy ``main`` pattern: init, spin, clean shutdown on Ctrl-C, SIGTERM or external shutdown.

    A node that fails to start (an invalid parameter, say) logs one clear error and the
    process exits with status 1 instead of a traceback.  SIGINT and SIGTERM set a stop flag
    instead of rclpy's handler shutting the context down at once: the node is destroyed
    first (the sim joins its physics thread), then the context, so no thread of the node
    publishes on a context being torn down (that raced to a segfault).  Any other exception
    is a bug and is raised.  The node runs without rclpy's QoS-event handlers, as in
    bringup (:func:`drop_qos_event_handlers`), and what it built at start is frozen out of
    the garbage collector's full collections (:func:`freeze_startup_objects`).

    A teardown that takes longer than ``teardown_timeout`` seconds is logged as an error
    and the process exits with status 1 without it, as ``ros2 launch`` kills a node that
    does not stop: Fast DDS 2.14's participant teardown was seen to deadlock once
    (doc/sim.md), and a driver that never exits cannot be restarted.
    """
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:  # an unreadable --params-file, a bad --ros-args
        rclpy.logging.get_logger('asoc_ros').error(f'cannot start: {_rcl_reason(exc)}')
        return 1
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = None
    try:
        executor = LeanExecutor()
        try:
            node = node_factory()
        except (ValueError, rclpy.exceptions.ParameterException) as exc:
            rclpy.logging.get_logger('asoc_ros').error(f'cannot start: {exc}')
            return 1
        drop_qos_event_handlers(node)
        executor.add_node(node)
        warm_log_callers()
        freeze_startup_objects()
        # Wakes every 0.1 s to see the stop flag.
        executor.spin_while(lambda: not stop.is_set() and rclpy.ok(), timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    except Exception:
        if rclpy.ok():
            raise
    finally:
        with teardown_deadline(teardown_timeout):
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return 0


def warm_log_callers() -> None:
    """
    Fill the caches rclpy's logger needs to name a log call's caller, at start-up.

    rclpy names the caller of each log call with ``inspect.getframeinfo``, whose first
    call in a process looks up every loaded module's file (about 700, 6 000 ``lstat``
    calls): 50-100 ms.  A node whose first log came in a callback (the path follower's
    start) answered nothing for that long; in a process of its own the robot started 5-10
    steps behind its path (2026-12-24).  Later calls look up only new modules.
    """
    inspect.getframeinfo(sys._getframe())


def freeze_startup_objects() -> int:
    """
    Collect once, then move every object alive into the collector's permanent generation.

    What a process builds at start (modules, the MuJoCo model, rclpy's entities: about
    136 000 objects in bringup) lives as long as it does.  Left to the collector, every
    full collection walks all of it: one came in each of three real-time runs of the
    square beside a CPU-bound process, 36-83 ms in which the graph answered nothing
    (2026-12-18); frozen after start-up, none did.  The collector still collects what is
    made later.  Returns how many objects are frozen.
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


@contextlib.contextmanager
def teardown_deadline(timeout: float = TEARDOWN_TIMEOUT_S) -> Iterator[None]:
    """
    Run a teardown (nodes destroyed, context shut down) within ``timeout`` seconds.

    Past it, one error line goes to stderr and the process exits with status 1 at once:
    the state the teardown would release is the process's own, and the OS releases it.
    """
    watchdog = threading.Timer(timeout, _teardown_hung, (timeout,))
    watchdog.daemon = True
    watchdog.start()
    try:
        yield
    finally:
        watchdog.cancel()


def _teardown_hung(timeout: float) -> None:
    # rclpy's logger may be what hangs: write the line ourselves, then leave at once.
    print(f'[ERROR] [asoc_ros]: node teardown still running after {timeout:g} s '
          '(DDS participant teardown hung?): exiting without it', file=sys.stderr, flush=True)
    sys.stdout.flush()
    os._exit(1)


def _rcl_reason(exc: Exception) -> str:
    """Return the first line of an rcl error (it appends a C backtrace after it)."""
    text = str(exc).strip().splitlines()
    return text[0] if text else exc.__class__.__name__


def drop_qos_event_handlers(node: Node) -> int:
    """
    Remove rclpy's default QoS-event handlers from every publisher and subscription of a node.

    rclpy gives each one handlers that only log an incompatible QoS or type of a peer
    (which the peer logs too).  They are waitables, rebuilt into the wait set at every
    executor wake: with bringup's whole graph in one executor, about 100 of them cost 30 %
    of a lockstep step (measured: 6.6 -> 4.7 ms); the controller alone wakes in 159 us
    without its 16, 325 us with them.  Returns how many were removed.
    """
    removed = 0
    for entity in [*node.publishers, *node.subscriptions]:
        for handler in entity.event_handlers:
            node.remove_waitable(handler)
            handler.destroy()
            removed += 1
        entity.event_handlers = []  # destroy_publisher/_subscription walk this list
    return removed


def share_clock(carrier: Node, nodes: Sequence[Node]) -> Optional[TimeSource]:
    """
    Drive the clock of every node in ``nodes`` on sim time from one ``/clock`` subscription.

    Each node on ``use_sim_time`` subscribes to ``/clock`` itself; composed in one
    executor, that is one more take and callback a step per node, five in bringup, for the
    same message (shared, 7 of 10 alternated lockstep runs were faster, 2026-12-23).  Here one time
    source, subscribed through ``carrier`` (bringup's sim, whose own clock is the wall's),
    sets every such node's clock, and each node's own subscription is removed.  The clocks
    still follow the ``/clock`` topic, so nothing is shared that a node on another host
    would not get.  A node's ``use_sim_time`` still switches its own clock between sim and
    wall time.  Returns the shared time source, or None if no node is on sim time.
    """
    timed = [n for n in nodes if n.get_parameter('use_sim_time').value]
    if not timed:
        return None
    shared = TimeSource(node=carrier)
    shared.ros_time_is_active = True  # subscribes to /clock through the carrier
    for node in timed:
        # rclpy keeps a node's time source private; detach_node only drops its /clock
        # subscription (its clock and parameter callback stay).
        node._time_source.detach_node()
        shared.attach_clock(node.get_clock())
    return shared
